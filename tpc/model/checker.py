"""The exact constraint checker (model §2 and §7): every trajectory is verified in SI units here.

A full-horizon trajectory has ``q`` of shape (3, K, N+2) in metres and ``p`` of shape (K, N+2) in
watts; slots 0 and N+1 are the fixed start = end (model §2), slots 1..N are decisions. The checker
reports, per constraint, the worst RELATIVE violation (<= 0 means satisfied; the same scaling as
:func:`tpc.model.rates.residuals`), where it happens, and a continuous-time clearance: the smallest
distance between two UAVs at any instant when each flies straight between consecutive slots.
With ``slot_s`` within the eq. (6.2) bound, slot-wise feasibility implies a clearance of at least
(sqrt(3)/2) d_min (model §7), and the checker enforces that too.

Messages number UAVs 1..K, as every figure, recording and document does (UAV k is ``q[:, k-1]``);
slots are numbered as the arrays hold them (0 = start, 1..N decisions, N+1 = end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tpc.model import rates as model
from tpc.core.errors import CheckFailedError, InputError
from tpc.model.scenario import Scenario

#: Order of the slot-wise verdict items (keys of :attr:`CheckReport.residuals`).
RESIDUAL_KEYS = ("altitude", "speed_level", "speed_vertical", "separation", "power", "endpoints")
#: Name of the continuous-time verdict item in :meth:`CheckReport.failures`.
CLEARANCE_KEY = "continuous_clearance"
#: Relative slack with which ``slot_s`` counts as within the (6.2) bound (as in tpc.model.scenario).
_BOUND_SLACK = 1e-9


def segment_clearance_m(r0: np.ndarray, r1: np.ndarray) -> np.ndarray:
    """Smallest |r(s)| over s in [0, 1] on the straight segment r(s) = r0 + s (r1 - r0).

    r0, r1: relative positions with the 3 coordinates on axis 0, shape [3, ...] (e.g. [3] for one
    segment, [3, M] for M segments); returns shape [...]. Closed form: the minimum is at
    s* = clip(-r0.dr / |dr|^2, 0, 1) with dr = r1 - r0 (s* = 0 when dr = 0).
    """
    r0 = np.asarray(r0, dtype=float)
    r1 = np.asarray(r1, dtype=float)
    return np.linalg.norm(r0 + _closest_s(r0, r1) * (r1 - r0), axis=0)


def _closest_s(r0: np.ndarray, r1: np.ndarray) -> np.ndarray:
    """s* of :func:`segment_clearance_m`, shape [...]."""
    dr = r1 - r0
    dd = np.einsum("i...,i...->...", dr, dr)
    num = -np.einsum("i...,i...->...", r0, dr)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(dd > 0.0, num / np.where(dd > 0.0, dd, 1.0), 0.0)
    return np.clip(s, 0.0, 1.0)


@dataclass(frozen=True)
class CheckReport:
    """The checker's verdict on one full-horizon trajectory (see :func:`check`).

    ``residuals`` holds the worst relative violation per constraint (<= 0 means fine; -inf when the
    constraint is vacuous, e.g. separation with K = 1). ``locations`` says in words where each
    worst value occurs. Rates are in bit/s/Hz over the decision slots 1..N.
    """

    ok: bool
    tol: float
    residuals: dict[str, float]
    worst_violation: float
    min_separation_m: float
    continuous_clearance_m: float
    continuous_clearance_required_m: float
    sum_rate_bps_hz: np.ndarray  # [N]
    average_sum_rate_bps_hz: float
    rates_bps_hz: np.ndarray  # [K, N]
    locations: dict[str, str] = field(default_factory=dict)
    #: notes on the checked file that do not change the verdict (check_file: a result recorded
    #: for another scenario)
    warnings: tuple[str, ...] = ()

    def clearance_ok(self) -> bool:
        """The continuous-time clearance meets its requirement (within the relative tol)."""
        return self.continuous_clearance_m >= self.continuous_clearance_required_m * (1.0 - self.tol)

    def failed_items(self) -> list[str]:
        """Names of the failed verdict items, in :data:`RESIDUAL_KEYS` order, then clearance."""
        out = [key for key in RESIDUAL_KEYS if not self.residuals[key] <= self.tol]
        if not self.clearance_ok():
            out.append(CLEARANCE_KEY)
        return out

    def failures(self) -> list[str]:
        """One line per failed item: constraint, worst value, and where (UAV, slot)."""
        lines = []
        for key in self.failed_items():
            where = self.locations.get(key, "")
            if key == CLEARANCE_KEY:
                head = (f"{key}: {self.continuous_clearance_m:.6g} m < required "
                        f"{self.continuous_clearance_required_m:.6g} m")
            else:
                head = f"{key}: worst relative violation {self.residuals[key]:.3g} > tol {self.tol:g}"
            lines.append(f"{head} ({where})" if where else head)
        return lines

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable summary; non-finite numbers (vacuous constraints, NaN rates from
        invalid powers) become ``None``."""
        return {
            "ok": bool(self.ok),
            "tol": float(self.tol),
            "residuals": {k: _json_float(v) for k, v in self.residuals.items()},
            "worst_violation": _json_float(self.worst_violation),
            "min_separation_m": _json_float(self.min_separation_m),
            "continuous_clearance_m": _json_float(self.continuous_clearance_m),
            "continuous_clearance_required_m": _json_float(self.continuous_clearance_required_m),
            "average_sum_rate_bps_hz": _json_float(self.average_sum_rate_bps_hz),
            "sum_rate_bps_hz": [_json_float(v) for v in np.asarray(self.sum_rate_bps_hz).tolist()],
            "failures": self.failures(),
            "locations": dict(self.locations),
        }

    def format_table(self) -> str:
        """Human-readable table: one line per constraint (name, worst residual, verdict). The slot-wise
        constraints' column is the worst residual relative to the constraint's own scale (<= 0:
        met; a failure is above the tolerance); the continuous-time clearance, a distance, is
        labelled in metres on its own line."""
        rows = [f"{'constraint':<22} {'worst residual [relative]':>26}  verdict"]
        for key in RESIDUAL_KEYS:
            value = self.residuals[key]
            verdict = "ok" if value <= self.tol else "FAIL"
            text = "vacuous" if value == -math.inf else f"{value:.3e}"
            rows.append(f"{key:<22} {text:>26}  {verdict}")
        clear = "inf" if math.isinf(self.continuous_clearance_m) else f"{self.continuous_clearance_m:.4f}"
        rows.append(f"{CLEARANCE_KEY:<22} {'closest pass [m] ' + clear:>26}  {'ok' if self.clearance_ok() else 'FAIL'}"
                    f" (required >= {self.continuous_clearance_required_m:.4f} m)")
        rows.append(f"tolerance {self.tol:g} (relative); min separation "
                    f"{self.min_separation_m:.4f} m; average sum rate "
                    f"{self.average_sum_rate_bps_hz:.6f} bit/s/Hz; verdict "
                    f"{'FEASIBLE' if self.ok else 'INFEASIBLE'}")
        return "\n".join(rows)


def _json_float(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


#: Largest coordinate magnitude (m) a checked trajectory may have: squared distances of larger
#: ones overflow, and an overflowed clearance would read "inf, ok".
MAX_COORDINATE_M = 1e100


def validate_trajectory(scenario: Scenario, q: Any, p_w: Any) -> tuple[np.ndarray, np.ndarray]:
    """Float copies of ``q`` [3, K, N+2] and ``p_w`` [K, N+2]; :class:`InputError` (one line
    naming the array, the expected and the actual shape) on a wrong shape, a non-numeric dtype,
    NaN/inf, or coordinates beyond :data:`MAX_COORDINATE_M`."""
    K, N = scenario.K, scenario.N
    q = _as_array("q", q, (3, K, N + 2), f"(3, K, N+2) with K={K}, N={N}")
    big = float(np.max(np.abs(q)))
    if big > MAX_COORDINATE_M:
        raise InputError(f"array 'q' has a coordinate of {big:.3g} m, beyond {MAX_COORDINATE_M:g} m: squared "
                         "distances would overflow; this is not a trajectory in metres")
    return q, _as_array("p", p_w, (K, N + 2), f"(K, N+2) with K={K}, N={N}")


def _as_array(name: str, value: Any, shape: tuple[int, ...], symbolic: str) -> np.ndarray:
    expected = f"array '{name}' must be a finite real array of shape {shape} = {symbolic}"
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged nested lists and the like
        raise InputError(f"{expected}; got an object NumPy cannot read as an array "
                         f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer)
                                 or np.issubdtype(arr.dtype, np.floating)):
        raise InputError(f"{expected}; got dtype {arr.dtype} with shape {arr.shape} (non-numeric)")
    if arr.shape != shape:
        raise InputError(f"{expected}; got shape {arr.shape}")
    arr = arr.astype(float)  # a copy: the caller's array is never touched
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{expected}; got shape {arr.shape} with {int(bad.sum())} NaN/inf "
                         f"value(s), first at index {idx}")
    return arr


def check(scenario: Scenario, q: np.ndarray, p_w: np.ndarray, *, tol: float = 1e-6) -> CheckReport:
    """Check a full-horizon trajectory against constraints (1)-(4), the fixed endpoints and the
    continuous-time clearance (model §2, §7); compute its rates (model §3).

    Parameters
    ----------
    scenario : Scenario
    q : numpy.ndarray
        [3, K, N+2] positions, metres (slots 0 and N+1 are the fixed endpoints).
    p_w : numpy.ndarray
        [K, N+2] transmit powers, watts (the power at slots 0 and N+1 is not checked: those slots
        are not decisions).
    tol : float
        Relative tolerance, as the residuals are.

    Returns
    -------
    CheckReport
        ``ok``, the worst relative violation per constraint and overall, where it occurs, the
        rates per UAV and slot and their average sum (S-bar).

    Raises
    ------
    InputError
        When ``tol`` is not a finite number >= 0, or q / p_w have the wrong shape or are not
        finite (one line naming the array).
    """
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)) \
            or not 0.0 <= tol < math.inf:
        raise InputError(f"checker tolerance 'tol' = {tol!r}: must be a finite number >= 0")
    tol = float(tol)
    q, p_w = validate_trajectory(scenario, q, p_w)
    K, N = scenario.K, scenario.N
    decision = slice(1, N + 1)

    res = model.residuals(scenario, q, p_w, free_slots=decision).as_dict()
    starts = scenario.uav_start_m.T  # [3, K]
    gap0 = np.linalg.norm(q[:, :, 0] - starts, axis=0)  # [K]
    gap1 = np.linalg.norm(q[:, :, N + 1] - starts, axis=0)  # [K]
    res["endpoints"] = float(max(gap0.max(), gap1.max())) / scenario.d_min_m
    residuals = {key: float(res[key]) for key in RESIDUAL_KEYS}
    worst = max(residuals.values())

    locations = _locations(scenario, q, p_w, gap0, gap1)
    min_sep, clearance = math.inf, math.inf
    if K > 1:
        for j, k in zip(*np.triu_indices(K, 1)):
            r = q[:, k, :] - q[:, j, :]  # [3, N+2]
            dist = np.linalg.norm(r[:, decision], axis=0)  # [N]
            n = int(np.argmin(dist))
            if dist[n] < min_sep:
                min_sep = float(dist[n])
                locations["separation"] = (f"UAVs {j + 1} and {k + 1} at slot {n + 1}: {min_sep:.6g} m "
                                           f"apart, d_min = {scenario.d_min_m:g} m")
            s = _closest_s(r[:, :-1], r[:, 1:])  # [N+1], segment t -> t+1
            seg = np.linalg.norm(r[:, :-1] + s * (r[:, 1:] - r[:, :-1]), axis=0)
            t = int(np.argmin(seg))
            if seg[t] < clearance:
                clearance = float(seg[t])
                locations[CLEARANCE_KEY] = (f"UAVs {j + 1} and {k + 1} between slots {t} and {t + 1} at "
                                            f"fraction {float(s[t]):.3f} of the step")
    within_bound = scenario.slot_s <= scenario.slot_bound_s * (1.0 + _BOUND_SLACK)
    required = (math.sqrt(3.0) / 2.0) * scenario.d_min_m if within_bound else 0.0

    with np.errstate(divide="ignore", invalid="ignore"):  # negative powers give NaN rates
        rates = model.rates_bps_hz(scenario, q[:, :, decision], p_w[:, decision])  # [K, N]
    sum_rate = rates.sum(axis=0)  # [N]
    ok = bool(worst <= tol and clearance >= required * (1.0 - tol))
    return CheckReport(
        ok=ok,
        tol=tol,
        residuals=residuals,
        worst_violation=float(worst),
        min_separation_m=min_sep,
        continuous_clearance_m=clearance,
        continuous_clearance_required_m=required,
        sum_rate_bps_hz=sum_rate,
        average_sum_rate_bps_hz=float(sum_rate.mean()),
        rates_bps_hz=rates,
        locations=locations,
    )


def _locations(scenario: Scenario, q: np.ndarray, p_w: np.ndarray, gap0: np.ndarray,
               gap1: np.ndarray) -> dict[str, str]:
    """Where the worst value of each slot-wise constraint occurs, in words (for failures())."""
    N = scenario.N
    out: dict[str, str] = {}
    z = q[2, :, 1:N + 1]  # [K, N]
    alt = np.maximum(scenario.h_min_m - z, z - scenario.h_max_m)
    k, n = np.unravel_index(int(np.argmax(alt)), alt.shape)
    out["altitude"] = (f"UAV {k + 1} at slot {n + 1}: z = {z[k, n]:.6g} m, band "
                       f"[{scenario.h_min_m:g}, {scenario.h_max_m:g}] m")
    step_l = scenario.v_level_mps * scenario.slot_s
    dxy = np.linalg.norm(np.diff(q[0:2], axis=2), axis=0)  # [K, N+1]
    k, t = np.unravel_index(int(np.argmax(dxy)), dxy.shape)
    out["speed_level"] = (f"UAV {k + 1} from slot {t} to {t + 1}: level step {dxy[k, t]:.6g} m, "
                          f"limit {step_l:.6g} m")
    up = scenario.v_ascend_mps * scenario.slot_s
    down = scenario.v_descend_mps * scenario.slot_s
    dz = np.diff(q[2], axis=1)  # [K, N+1]
    vert = np.maximum(dz - up, -dz - down) / max(min(up, down), 1e-300)  # only its argmax is used
    k, t = np.unravel_index(int(np.argmax(vert)), vert.shape)
    kind, limit = ("ascent", up) if dz[k, t] > 0 else ("descent", down)
    out["speed_vertical"] = (f"UAV {k + 1} from slot {t} to {t + 1}: {kind} of {abs(dz[k, t]):.6g} m, "
                             f"limit {limit:.6g} m")
    pf = p_w[:, 1:N + 1]  # [K, N]
    pw = np.maximum(pf - scenario.p_max_w, -pf)
    k, n = np.unravel_index(int(np.argmax(pw)), pw.shape)
    out["power"] = (f"UAV {k + 1} at slot {n + 1}: p = {pf[k, n]:.6g} W, range "
                    f"[0, {scenario.p_max_w:g}] W")
    if gap0.max() >= gap1.max():
        k, slot, gap = int(np.argmax(gap0)), 0, float(gap0.max())
    else:
        k, slot, gap = int(np.argmax(gap1)), N + 1, float(gap1.max())
    out["endpoints"] = f"UAV {k + 1} at slot {slot} is {gap:.6g} m from its start"
    return out


#: A UAV whose average rate is below this (bit/s/Hz) counts as silent in summaries and notes.
SILENT_RATE_BPS_HZ = 1e-3


@dataclass(frozen=True)
class ObjectiveReport:
    """An objective (model §10) evaluated exactly on a checked trajectory: every UAV's average
    rate over the N decision slots, the objective's value, each minimum rate's shortfall and the
    silent UAVs (average rate below :data:`SILENT_RATE_BPS_HZ`; numbered 1..K)."""

    objective: Any  # tpc.model.objective.Objective
    average_rates_bps_hz: np.ndarray  # [K]
    value: float
    shortfall_bps_hz: np.ndarray  # [K]
    silent_uavs: tuple[int, ...]

    @property
    def rates_met(self) -> bool:
        """Every minimum rate holds exactly."""
        return not self.shortfall_bps_hz.any()

    def shortfall_text(self) -> str:
        """'UAV 2 reaches 1.2 of 2 bit/s/Hz (short 0.8)' for each UAV short of its minimum."""
        r = self.objective.min_rates(self.average_rates_bps_hz.size)
        return "; ".join(f"UAV {k + 1} reaches {self.average_rates_bps_hz[k]:.4g} of {r[k]:.4g} bit/s/Hz "
                         f"(short {self.shortfall_bps_hz[k]:.4g})" for k in np.flatnonzero(self.shortfall_bps_hz))

    def to_dict(self) -> dict[str, Any]:
        """The summary.json entry."""
        return {**self.objective.to_dict(), "name": self.objective.name,
                "value": _json_float(self.value),
                "average_rates_bps_hz": [float(v) for v in self.average_rates_bps_hz],
                "min_average_rate_bps_hz": float(np.min(self.average_rates_bps_hz)),
                "silent_uavs": list(self.silent_uavs), "rates_met": self.rates_met,
                "shortfall_bps_hz": [float(v) for v in self.shortfall_bps_hz]}


def evaluate_objective(report: CheckReport, objective: Any) -> ObjectiveReport:
    """``objective`` (a :class:`tpc.model.objective.Objective`) and its minimum rates on the rates the
    checker computed in SI units (``report.rates_bps_hz``), independent of any solver."""
    avg = report.rates_bps_hz.mean(axis=1)
    return ObjectiveReport(objective, avg, objective.value(avg), objective.shortfall(avg),
                           tuple(int(k) + 1 for k in np.flatnonzero(avg < SILENT_RATE_BPS_HZ)))


def require_feasible(report: CheckReport, stage: str) -> None:
    """Raise :class:`CheckFailedError` (one line naming the stage and the first failure) unless
    ``report.ok``."""
    if report.ok:
        return
    failures = report.failures()
    first = failures[0] if failures else f"worst violation {report.worst_violation:.3g}"
    more = f" (+{len(failures) - 1} more)" if len(failures) > 1 else ""
    raise CheckFailedError(f"{stage}: trajectory fails the exact checker at tol {report.tol:g}: "
                           f"{first}{more}")
