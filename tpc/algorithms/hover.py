"""Step 1: the hover points (seed eq. 10, model §6), by SCA over one free slot.

The hover SCA starts at :func:`initial_hover_guess` (above each BS at h_min, pulled into reach) and,
with ``settings.hover_on_off_starts``, also from on/off power patterns; :func:`find_hover_points`
returns every distinct hover solution it met (by on/off pattern) as :class:`HoverPoints`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.model import rates as model
from tpc.algorithms.power import top_on_off
from tpc.algorithms.sca import block_worst_residual, fpp_sca, rate_sca
from tpc.model.block import Block
from tpc.model.observe import Observer
from tpc.core.records import HoverCandidateRow, HoverInfo, HoverPoints, LoopOutcome, LoopResult, StageReport
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings


#: Clarabel's tolerance in the hover stage: at most this, whatever ``solver_tol`` says. The hover
#: SCA has one free slot (a few milliseconds a step), and its answer fixes the flight's length: a
#: step solved to 1e-6 or looser loses true objective near the optimum (about 0.3 solver_tol,
#: relative, on a K = 8 layout), the loop rejects it, and the hover points stay at the first
#: guess, on the edge of what is reachable in ceil(N/2) slots, where no collision-free flight fits
#: (issue 25, item 13). The default solver_tol is this value, so the default is unchanged.
HOVER_SOLVER_TOL = 1e-8


def hover_settings(settings: Settings) -> Settings:
    """``settings`` with ``solver_tol`` at most :data:`HOVER_SOLVER_TOL` (the settings the hover
    stage solves with); the same object when it already is."""
    if settings.solver_tol <= HOVER_SOLVER_TOL:
        return settings
    return settings.replace(solver_tol=HOVER_SOLVER_TOL)


def hover_block(scenario: Scenario) -> Block:
    """The hover subproblem's block: one free slot, reachable from the start (and back) within
    c = ceil(N/2) slots.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    Block
        M = 1, both anchors at the starts, ``left_steps = right_steps = c``.
    """
    start = scenario.uav_start_m.T.copy()
    c = scenario.half_slots
    return Block(scenario=scenario, M=1, left=start, right=start, left_steps=c, right_steps=c)


def initial_hover_guess(scenario: Scenario) -> np.ndarray:
    """The hover SCA's first expansion point (model §6): above each BS at h_min, pulled into the
    set reachable in c = ceil(N/2) slots (in level flight, at the start altitude).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    numpy.ndarray
        [3, K, 1] metres.
    """
    start = scenario.uav_start_m.T
    c = scenario.half_slots
    reach_xy = scenario.v_level_mps * scenario.slot_s * c * (1.0 - 1e-6)
    reach_z = min(scenario.v_ascend_mps, scenario.v_descend_mps) * scenario.slot_s * c * (1.0 - 1e-6)
    delta = scenario.bs_m.T[0:2] - start[0:2]
    dist = np.linalg.norm(delta, axis=0)
    scale = np.minimum(1.0, reach_xy / np.where(dist > 0, dist, 1.0))
    xy = start[0:2] + delta * scale
    if scenario.level_flight:  # every UAV stays at its start altitude (Scenario.level_flight)
        z = start[2].copy()
    else:
        z = np.clip(np.full(scenario.K, scenario.h_min_m), start[2] - reach_z, start[2] + reach_z)
        z = np.clip(z, scenario.h_min_m + 2e-7 * scenario.h_max_m, scenario.h_max_m * (1 - 2e-7))
    return np.concatenate([xy, z[None]], axis=0)[:, :, None]


def find_hover_points(scenario: Scenario, settings: Settings, observer: Observer, *,
                      power_pass: bool = False, extra_patterns: int = 0) -> tuple[HoverPoints, StageReport]:
    """Step 1 (seed eq. 10): maximise the one-slot sum rate by SCA (the problem is NOT convex,
    contrary to seed §V.B), subject to (1), (4), (3) between hover points and reachability.

    Parameters
    ----------
    scenario : Scenario
    settings : Settings
        ``hover_tol``, ``hover_max_iter`` and ``hover_on_off_starts`` are used here; ``solver_tol``
        is capped at :data:`HOVER_SOLVER_TOL`.
    observer : Observer
        Receives every SCA iteration (stages ``hover``, ``hover/...``).
    power_pass : bool
        Precede each SCA step by the per-slot power allocation
        (:func:`tpc.algorithms.power.allocate_power`).
    extra_patterns : int
        Also start from this many next-best on/off patterns (candidates for the joint scheme).

    Returns
    -------
    HoverPoints
        The best hover solution; its ``candidates`` lists every distinct one found (by on/off
        pattern), best hover sum rate first.
    StageReport
        Stage ``hover`` with a :class:`~tpc.core.records.HoverInfo`.

    The SCA starts from :func:`initial_hover_guess`, separated by FPP-SCA when it violates (3),
    or from the starts themselves (always feasible) when that fails; it never raises for want of
    hover points.
    """
    t0 = time.perf_counter()
    settings = hover_settings(settings)
    block = hover_block(scenario)
    # a stationary scenario (Scenario.stationary): the hover points are the starts, powers only
    still = scenario.stationary
    q0 = block.left[:, :, None].copy() if still else initial_hover_guess(scenario)
    loops: list[LoopResult] = []
    if not still and scenario.K > 1 and block_worst_residual(block, q0, None) > settings.check_tol:
        fix = fpp_sca(block, q0, settings, stage="hover/separate", observer=observer)
        loops.append(fix)
        # the starts are always feasible hover points (validated d_min apart, in the band, and
        # reached in no time): a guess FPP-SCA cannot separate is no verdict on the scenario
        q0 = fix.q if fix.outcome is LoopOutcome.FEASIBLE else block.left[:, :, None].copy()
    p0 = np.full((scenario.K, 1), scenario.p_max_w)
    res = rate_sca(block, q0, p0, settings, stage="hover", tol=settings.hover_tol,
                   max_iter=settings.hover_max_iter, observer=observer, power_pass=power_pass,
                   fix_trajectory=still)
    loops.append(res)
    found = [("sca", res)]

    def rate_of(r: LoopResult) -> float:
        return float(model.sum_rate_bps_hz(scenario, r.q, r.p)[0])

    best, on_off = res, None
    if settings.hover_on_off_starts and scenario.K > 1:
        # the SCA keeps a link that starts on, on (and one that starts off, off): also start from
        # the best on/off power pattern at the initial guess and at the SCA's hover points (and,
        # with extra_patterns, from the next best ones: candidates for the end-to-end choice)
        for where, q_start in (("guess", q0), ("sca", res.q)):
            for rank, p_start in enumerate(top_on_off(scenario, q_start, 1 + extra_patterns)):
                if np.all(p_start > 0) or block_worst_residual(block, q_start, p_start) > settings.check_tol:
                    continue
                label = f"on-off-at-{where}" + (f"-{rank + 1}" if rank else "")
                alt = rate_sca(block, q_start, p_start, settings, stage=f"hover/{label}", tol=settings.hover_tol,
                               max_iter=settings.hover_max_iter, observer=observer, power_pass=power_pass,
                               fix_trajectory=still)
                loops.append(alt)
                found.append((label, alt))
                if rank == 0 and rate_of(alt) > rate_of(best) * (1.0 + settings.hover_tol):
                    best, on_off = alt, (p_start[:, 0] > 0).astype(int).tolist()

    def points(r: LoopResult, label: str) -> HoverPoints:
        return HoverPoints(q_h=r.q[:, :, 0], p_h=r.p[:, 0], sum_rate_bps_hz=rate_of(r),
                           sum_rate_at_p_max_bps_hz=float(model.sum_rate_bps_hz(scenario, r.q, p0)[0]), label=label)

    ranked = sorted(enumerate(found), key=lambda t: (-rate_of(t[1][1]), t[0]))
    distinct: list[HoverPoints] = []
    for _, (label, r) in ranked:
        cand = points(r, label)
        if all(cand.on_pattern != d.on_pattern for d in distinct):
            distinct.append(cand)
    best_label = next(label for label, r in found if r is best)
    hp = dataclasses.replace(points(best, best_label), candidates=[])
    hp.candidates = [hp] + [d for d in distinct if d.on_pattern != hp.on_pattern]
    info = HoverInfo(
        q_h_m=hp.q_h.T.tolist(),
        p_h_w=hp.p_h.tolist(),
        sum_rate_bps_hz=hp.sum_rate_bps_hz,
        sum_rate_at_p_max_bps_hz=hp.sum_rate_at_p_max_bps_hz,
        on_off_start=on_off,
        reason=best.reason,
        candidates=[HoverCandidateRow(c.label, list(c.on_pattern), c.sum_rate_bps_hz) for c in hp.candidates],
    )
    return hp, StageReport("hover", best.outcome.value, time.perf_counter() - t0, loops, info)


__all__ = ["HOVER_SOLVER_TOL", "HoverPoints", "hover_settings", "hover_block", "initial_hover_guess", "find_hover_points"]
