"""Globally optimal powers for a fixed trajectory (:mod:`tpc.certify`): the per-slot power
certificate of the sum and weighted objectives."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from tpc.model import channel
from tpc.certify.boxes import MAX_BOXES, slot_value_bits
from tpc.certify.search import BnBResult, best_per_instance, branch_and_bound
from tpc.core.errors import InputError
from tpc.model.objective import SUM, Objective
from tpc.model.scenario import Scenario


#: Objectives whose value is a sum over slots of one per-slot function.
SEPARABLE = ("sum", "weighted")



def separable_weights(objective: Objective, K: int) -> np.ndarray:
    """[K] per-UAV weights of a separable objective; InputError for the others."""
    if objective.kind not in SEPARABLE:
        raise InputError(f"certify: objective '{objective.kind}' is not a sum over slots; the certificate covers "
                         f"{' and '.join(SEPARABLE)}")
    if objective.min_rates_bps_hz is not None:
        raise InputError("certify: minimum rates couple the slots; the certificate covers sum and weighted "
                         "objectives without minimum rates")
    return objective.uav_weights(K)


@dataclasses.dataclass(frozen=True)
class PowerCertificate:
    """The per-slot global power optimum for a fixed trajectory (:func:`certify_powers`).

    Per-slot arrays cover the decision slots 1..N (index 0 = slot 1); values are the objective's
    per-slot weighted sum rate, bit/s/Hz.
    """

    objective: Objective
    tol: float
    relative: bool
    upper_bps_hz: np.ndarray  # [N] certified bound per slot
    best_bps_hz: np.ndarray  # [N] best value found per slot (at best_p_w)
    returned_bps_hz: np.ndarray  # [N] value of the returned powers
    best_p_w: np.ndarray  # [K, N+2] best powers found (slots 0 and N+1 as given)
    distinct_slots: int
    bnb: BnBResult

    @property
    def returned_gap_bps_hz(self) -> np.ndarray:
        """[N] bound minus the returned powers' value."""
        return self.upper_bps_hz - self.returned_bps_hz

    @property
    def within_tol(self) -> np.ndarray:
        """[N] slots where the returned powers are within the tolerance of the certified bound."""
        scale = np.maximum(np.abs(self.best_bps_hz), 1e-12) if self.relative else 1.0
        return self.returned_gap_bps_hz <= self.tol * scale + 1e-12

    def to_dict(self) -> dict[str, Any]:
        gap = self.returned_gap_bps_hz
        return {
            "objective": self.objective.to_dict(),
            "tol": self.tol,
            "tol_kind": "relative" if self.relative else "absolute bit/s/Hz per slot",
            "limited_by": self.bnb.limited_by,
            "time_s": self.bnb.time_s,
            "boxes": self.bnb.boxes,
            "rounds": self.bnb.rounds,
            "distinct_slots": self.distinct_slots,
            "objective_upper_bps_hz": float(self.upper_bps_hz.mean()),
            "objective_best_bps_hz": float(self.best_bps_hz.mean()),
            "objective_returned_bps_hz": float(self.returned_bps_hz.mean()),
            "slots_within_tol": int(self.within_tol.sum()),
            "slots": int(gap.size),
            "largest_slot_gap_bps_hz": float(gap.max()) if gap.size else 0.0,
            "largest_slot_gain_bps_hz": float((self.best_bps_hz - self.returned_bps_hz).max()) if gap.size else 0.0,
            "upper_bps_hz": self.upper_bps_hz.tolist(),
            "best_bps_hz": self.best_bps_hz.tolist(),
            "returned_bps_hz": self.returned_bps_hz.tolist(),
        }


def certify_powers(scenario: Scenario, q: np.ndarray, p: np.ndarray, objective: Objective = SUM, *,
                   tol: float = 1e-2, relative: bool = False, time_limit_s: float | None = None,
                   max_boxes: int = MAX_BOXES, start: bool = True) -> PowerCertificate:
    """The global power optimum of every decision slot of a trajectory, within ``tol``.

    Parameters
    ----------
    scenario : Scenario
    q : numpy.ndarray
        [3, K, N+2] positions, metres (fixed).
    p : numpy.ndarray
        [K, N+2] the returned powers, watts (a feasible point of every slot's problem).
    objective : Objective
        ``sum`` or ``weighted`` (:data:`SEPARABLE`), without minimum rates.
    tol, relative, time_limit_s, max_boxes
        As :func:`branch_and_bound`: absolute bit/s/Hz per slot unless ``relative``.
    start : bool
        Also start from the package's power pass (every on/off pattern plus the gradient
        polish, :func:`tpc.algorithms.power.allocate_power`; only for ``sum``), which gives the
        search a good incumbent.

    Returns
    -------
    PowerCertificate
        Slots with equal positions are solved once (``distinct_slots``).
    """
    K, N = scenario.K, scenario.N
    w = separable_weights(objective, K)
    q = np.asarray(q, dtype=float)
    p = np.clip(np.asarray(p, dtype=float), 0.0, scenario.p_max_w)
    qd = q[:, :, 1:N + 1]  # [3, K, N]
    pd = p[:, 1:N + 1]
    flat = qd.reshape(3 * K, N).T  # [N, 3K]
    uniq, first, inv = np.unique(flat, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    order = np.argsort(first, kind="stable")  # instances in slot order (deterministic either way)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    inst_of_slot = rank[inv]  # [N]
    I = order.size
    x = qd[:, :, first[order]].transpose(2, 0, 1)  # [I, 3, K]
    g_slot = channel.gains_per_w(scenario, qd).transpose(2, 0, 1)  # [N, K, K]
    returned = slot_value_bits(g_slot, pd.T.copy(), w)  # [N]
    cands = [pd]
    if start and objective.kind == "sum":
        from tpc.algorithms.power import allocate_power

        cands.append(allocate_power(scenario, qd, pd))
    inc_v = np.full(I, -np.inf)
    inc_p = np.zeros((I, K))
    for cand in cands:
        v = slot_value_bits(g_slot, cand.T.copy(), w)
        ii, rows = best_per_instance(inst_of_slot, v, I)
        better = v[rows] > inc_v[ii]
        inc_v[ii[better]] = v[rows[better]]
        inc_p[ii[better]] = cand.T[rows[better]]
    counts = np.bincount(inst_of_slot, minlength=I).astype(float)
    res = branch_and_bound(x, x, scenario.bs_m, scenario.gamma0_per_w, scenario.p_max_w, w, tol=tol,
                           relative=relative, incumbent_value=inc_v, incumbent_p=inc_p, instance_weight=counts,
                           time_limit_s=time_limit_s, max_boxes=max_boxes)
    best_v = res.lower_bps_hz[inst_of_slot]
    best_p_slots = res.powers_w[inst_of_slot].T  # [K, N]
    keep_returned = returned >= best_v  # a slot keeps its own powers unless something beats them
    best_p = p.copy()
    best_p[:, 1:N + 1] = np.where(keep_returned[None, :], pd, best_p_slots)
    return PowerCertificate(objective=objective, tol=float(tol), relative=bool(relative),
                            upper_bps_hz=res.upper_bps_hz[inst_of_slot],
                            best_bps_hz=np.maximum(best_v, returned), returned_bps_hz=returned,
                            best_p_w=best_p, distinct_slots=I, bnb=res)
