"""An upper bound on S-bar over every feasible trajectory (:mod:`tpc.certify`): reach sets, the
slots that share a bound, the search over position and power boxes."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from tpc.model import channel
from tpc.certify.boxes import MAX_BOXES, MAX_OPEN, slot_value_bits
from tpc.certify.powers import separable_weights
from tpc.certify.search import BnBResult, best_per_instance, branch_and_bound, dominance_anchors, dominance_roots
from tpc.core.errors import InputError
from tpc.model.objective import SUM, Objective
from tpc.model.scenario import Scenario


def reach_sets(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each decision slot's reach set per UAV: the disc radius [N, K] (metres, around the start,
    which is also the end) and the altitude interval zlo, zhi [N, K]: reachable in n steps from
    the start and left in N + 1 - n steps to return."""
    N, T = scenario.N, scenario.slot_s
    n = np.arange(1, N + 1, dtype=float)[:, None]  # [N, 1]
    back = N + 1 - n
    z0 = scenario.uav_start_m[None, :, 2]  # [1, K]
    radius = np.broadcast_to(scenario.v_level_mps * T * np.minimum(n, back), (N, scenario.K)).copy()
    up, down = scenario.v_ascend_mps * T, scenario.v_descend_mps * T
    zlo = np.maximum.reduce([np.full_like(radius, scenario.h_min_m), z0 - down * n, z0 - up * back])
    zhi = np.minimum.reduce([np.full_like(radius, scenario.h_max_m), z0 + up * n, z0 + down * back])
    return radius, zlo, zhi


def bound_slots(scenario: Scenario, dense: int = 12, ratio: float = 1.25) -> np.ndarray:
    """Slot indices (0-based over the decision slots) whose reach sets the bound computes:
    every slot of the first ``dense`` steps, then steps growing by ``ratio``, up to the middle
    slot (the largest reach set, the hover bound)."""
    N = scenario.N
    c = (N + 1) // 2  # the middle slot, 1-based: its reach set contains every other's
    steps, h = [], 1
    while h < c:
        steps.append(h)
        h = h + 1 if h < dense else max(h + 1, int(math.ceil(h * ratio)))
    steps.append(c)
    return np.array(sorted(set(steps))) - 1


@dataclasses.dataclass(frozen=True)
class SbarBound:
    """An upper bound on the objective's average over every feasible trajectory (:func:`sbar_upper_bound`).

    ``upper_bps_hz`` bounds the average per-slot value (S-bar for ``sum``); ``slot_upper_bps_hz``
    [N] bounds each slot's value. ``achieved_bps_hz`` is the value of the trajectory compared
    against (when given); ``gap`` = (upper - achieved) / achieved.
    """

    objective: Objective
    upper_bps_hz: float
    slot_upper_bps_hz: np.ndarray  # [N]
    relaxed_best_bps_hz: float  # average of the instances' best relaxed points (no trajectory attains it)
    achieved_bps_hz: float | None
    instances: int
    instance_slots: list[int]  # 1-based slot of each computed reach set
    instance_upper_bps_hz: np.ndarray  # [I]
    instance_best_bps_hz: np.ndarray  # [I]
    instance_count: np.ndarray  # [I] slots each instance's bound covers
    searches: int  # distinct searches (reach sets whose non-dominated boxes coincide share one)
    tol: float
    bnb: BnBResult

    @property
    def gap(self) -> float | None:
        if self.achieved_bps_hz is None or self.achieved_bps_hz <= 0:
            return None
        return (self.upper_bps_hz - self.achieved_bps_hz) / self.achieved_bps_hz

    def to_dict(self) -> dict[str, Any]:
        widest = int(np.argmax((self.instance_upper_bps_hz - self.instance_best_bps_hz) * self.instance_count))
        return {
            "objective": self.objective.to_dict(),
            "upper_bps_hz": self.upper_bps_hz,
            "achieved_bps_hz": self.achieved_bps_hz,
            "gap": self.gap,
            "relaxed_best_bps_hz": self.relaxed_best_bps_hz,
            "tol_relative": self.tol,
            "limited_by": self.bnb.limited_by,
            "time_s": self.bnb.time_s,
            "boxes": self.bnb.boxes,
            "rounds": self.bnb.rounds,
            "instances": self.instances,
            "instance_slots": list(self.instance_slots),
            "instance_upper_bps_hz": self.instance_upper_bps_hz.tolist(),
            "instance_best_bps_hz": self.instance_best_bps_hz.tolist(),
            "instance_count": self.instance_count.astype(int).tolist(),
            "instance_open_boxes": self.bnb.open_boxes.astype(int).tolist(),
            "searches": self.searches,
            "widest_instance_slot": self.instance_slots[widest],
        }


def sbar_upper_bound(scenario: Scenario, objective: Objective = SUM, *, q: np.ndarray | None = None,
                     p: np.ndarray | None = None, tol: float = 1e-2, time_limit_s: float | None = 600.0,
                     max_boxes: int = MAX_BOXES, max_open: int = MAX_OPEN, dense: int = 12,
                     ratio: float = 1.25) -> SbarBound:
    """An upper bound on the average per-slot objective over every feasible trajectory.

    Relaxation: per slot, each UAV anywhere in its reach set (:func:`reach_sets`; separation
    and the coupling between slots dropped), powers in the box; the slot's maximum is bounded by
    branch and bound over position and power boxes (module docstring) to ``tol`` relative, or
    until ``time_limit_s``. A slot takes the bound of the smallest computed reach set
    (:func:`bound_slots`) that contains its own.

    Parameters
    ----------
    scenario, objective
        The scenario; a separable objective (:data:`~tpc.certify.powers.SEPARABLE`).
    q, p : numpy.ndarray, optional
        A feasible trajectory [3, K, N+2], [K, N+2] (e.g. the result being certified): its value
        is the ``achieved`` side of the gap, and its slots start each search's best point.
    tol, time_limit_s, max_boxes, max_open
        As :func:`branch_and_bound` (``tol`` relative).
    dense, ratio
        Which reach sets are computed (:func:`bound_slots`).
    """
    K, N = scenario.K, scenario.N
    w = separable_weights(objective, K)
    radius, zlo, zhi = reach_sets(scenario)
    chosen = bound_slots(scenario, dense, ratio)  # [I] 0-based slots
    # each slot takes the first chosen reach set containing its own
    contains = ((radius[chosen][:, None, :] >= radius[None, :, :] - 1e-9)
                & (zlo[chosen][:, None, :] <= zlo[None, :, :] + 1e-9)
                & (zhi[chosen][:, None, :] >= zhi[None, :, :] - 1e-9)).all(axis=2)  # [I, N]
    if not contains.any(axis=0).all():  # cannot happen for start = end; kept as a guard
        raise InputError("certify: a slot's reach set is in no computed one (start and end differ?)")
    owner = np.argmax(contains, axis=0)  # [N]
    I = chosen.size
    start = scenario.uav_start_m.T  # [3, K]
    r = radius[chosen]  # [I, K]
    xlo = np.empty((I, 3, K))
    xhi = np.empty((I, 3, K))
    xlo[:, 0:2, :] = start[None, 0:2, :] - r[:, None, :]
    xhi[:, 0:2, :] = start[None, 0:2, :] + r[:, None, :]
    xlo[:, 2, :], xhi[:, 2, :] = zlo[chosen], zhi[chosen]
    ctr = np.broadcast_to(start[None, 0:2, :], (I, 2, K)).copy()
    inc_v = inc_p = inc_x = None
    achieved = None
    if q is not None and p is not None:
        qd, pd = np.asarray(q, float)[:, :, 1:N + 1], np.asarray(p, float)[:, 1:N + 1]
        g = channel.gains_per_w(scenario, qd).transpose(2, 0, 1)
        vals = slot_value_bits(g, pd.T.copy(), w)  # [N]
        achieved = float(vals.mean())
        inc_v = np.full(I, -np.inf)
        inc_p = np.zeros((I, K))
        inc_x = xlo.copy()
        # a slot of the trajectory lies in every reach set that contains its own
        ii, nn = np.nonzero(contains)
        ii, rows = ii, nn
        sel_i, sel = best_per_instance(ii, vals[rows], I)
        inc_v[sel_i] = vals[rows[sel]]
        inc_p[sel_i] = pd.T[rows[sel]]
        inc_x[sel_i] = qd[:, :, rows[sel]].transpose(2, 0, 1)
    # reach sets whose non-dominated boxes coincide (inside both discs) share one search: the
    # first (smallest) stands for the others, whose maximum lies in the same box
    rep = np.arange(I)
    if K > 1:
        anchor = dominance_anchors(xlo, xhi, scenario.bs_m, ctr, r)
        g_a = channel.gain_bounds(anchor, anchor, scenario.bs_m, scenario.gamma0_per_w)[0]
        rho = g_a / g_a[:, np.arange(K), np.arange(K)][:, :, None]
        rlo, rhi = dominance_roots(xlo, xhi, scenario.bs_m, scenario.gamma0_per_w, rho, ctr, r)
        far_xy = np.maximum(np.abs(rlo[:, 0:2] - ctr), np.abs(rhi[:, 0:2] - ctr))  # [I, 2, K]
        inside = ((far_xy ** 2).sum(axis=1) <= r ** 2).all(axis=1)  # [I]
        seen: dict[bytes, int] = {}
        for i in range(I):
            if not inside[i]:
                continue
            key = np.concatenate([rlo[i].ravel(), rhi[i].ravel()]).tobytes()
            rep[i] = seen.setdefault(key, i)
    owner = rep[owner]
    count = np.bincount(owner, minlength=I).astype(float)
    reps = np.unique(rep)
    pos = np.searchsorted(reps, rep)  # [I] each instance's search
    if inc_v is not None:  # a represented instance's best point is its representative's too (see above)
        best_rep = np.full(reps.size, -np.inf)
        np.maximum.at(best_rep, pos, inc_v)
        from_i = np.array([int(np.flatnonzero((pos == k) & (inc_v == best_rep[k]))[0]) for k in range(reps.size)])
        inc_v, inc_p, inc_x = best_rep, inc_p[from_i], inc_x[from_i]
    sub = branch_and_bound(xlo[reps], xhi[reps], scenario.bs_m, scenario.gamma0_per_w, scenario.p_max_w, w,
                           tol=tol, relative=True, disc_center_m=ctr[reps], disc_radius_m=r[reps],
                           incumbent_value=inc_v, incumbent_p=inc_p, incumbent_x=inc_x,
                           instance_weight=np.bincount(pos[owner], minlength=reps.size).astype(float),
                           time_limit_s=time_limit_s, max_boxes=max_boxes, max_open=max_open)
    res = dataclasses.replace(sub, upper_bps_hz=sub.upper_bps_hz[pos], lower_bps_hz=sub.lower_bps_hz[pos],
                              powers_w=sub.powers_w[pos], positions_m=sub.positions_m[pos],
                              open_boxes=np.where(rep == np.arange(I), sub.open_boxes[pos], 0))
    # a reach set inside a computed larger one has that one's bound too (the maximum is monotone)
    nested = ((r[:, None, :] <= r[None, :, :] + 1e-9) & (zlo[chosen][:, None, :] >= zlo[chosen][None, :, :] - 1e-9)
              & (zhi[chosen][:, None, :] <= zhi[chosen][None, :, :] + 1e-9)).all(axis=2)  # [i, j]: i in j
    inst_upper = np.where(nested, res.upper_bps_hz[None, :], np.inf).min(axis=1)
    res = dataclasses.replace(res, upper_bps_hz=inst_upper)
    slot_upper = res.upper_bps_hz[owner]
    return SbarBound(objective=objective, upper_bps_hz=float(slot_upper.mean()), slot_upper_bps_hz=slot_upper,
                     relaxed_best_bps_hz=float(res.lower_bps_hz[owner].mean()), achieved_bps_hz=achieved,
                     instances=I, instance_slots=[int(s) + 1 for s in chosen],
                     instance_upper_bps_hz=res.upper_bps_hz, instance_best_bps_hz=res.lower_bps_hz,
                     instance_count=count, searches=int(reps.size), tol=float(tol), bnb=res)
