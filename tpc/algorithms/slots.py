"""Step 2: the fewest flying slots m (seed eq. 12, model §6).

m_L in closed form (:func:`lower_bound_m`), then the slot search (:func:`fewest_slots`): the
smallest m >= m_L whose layered path, or FPP-SCA from it, is collision-free, tried in galloping
order (:func:`candidate_order`) and then by bisection. Each leg's start is a :class:`LegStart`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.initial import layer_altitudes_m, layered_path
from tpc.algorithms.sca import block_worst_residual, fpp_sca
from tpc.model.block import Block
from tpc.core.errors import InfeasibleScenarioError
from tpc.model.observe import Observer
from tpc.core.records import BlockingPair, LegSource, LoopOutcome, LoopResult, SlotAttempt, SlotSearchInfo, StageReport
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings


def slots_needed(scenario: Scenario, q_h: np.ndarray) -> np.ndarray:
    """[K] m_k: the fewest steps in which UAV k can go from its start to q_h [3, K] ignoring (3),
    max(ceil(|dxy|/(V_L T_s)), ceil(dz+/(V_A T_s)), ceil(dz-/(V_D T_s))), at least 1. When
    V_A != V_D the return leg (same length, reversed) must fit too, so both directions count."""
    start = scenario.uav_start_m.T
    dxy = np.linalg.norm(q_h[0:2] - start[0:2], axis=0)
    dz = q_h[2] - start[2]
    ts = scenario.slot_s
    up = np.maximum(dz, 0.0)
    down = np.maximum(-dz, 0.0)

    def ceil(x: np.ndarray) -> np.ndarray:
        # tolerate round-off of points placed exactly on a reach boundary
        return np.ceil(x - 1e-7)

    terms = [ceil(dxy / (scenario.v_level_mps * ts)), np.ones_like(dxy)]
    if not scenario.level_flight:  # level flight: dz = 0 (and V_A or V_D may be 0)
        terms += [
            ceil(up / (scenario.v_ascend_mps * ts)),
            ceil(down / (scenario.v_descend_mps * ts)),
            ceil(up / (scenario.v_descend_mps * ts)),  # return leg descends what the out leg climbs
            ceil(down / (scenario.v_ascend_mps * ts)),
        ]
    return np.maximum.reduce(terms).astype(int)


def lower_bound_m(scenario: Scenario, q_h: np.ndarray) -> int:
    """m_L = max_k m_k: a closed-form lower bound on m (no bisection needed for the relaxation)."""
    return int(np.max(slots_needed(scenario, q_h)))


def candidate_order(m_lo: int, m_hi: int) -> list[int]:
    """Galloping order m_L, m_L+1, m_L+3, m_L+7, ... capped at m_hi (then bisection fills in)."""
    out, gap = [], 1
    m = m_lo
    while m < m_hi:
        out.append(m)
        m = m_lo + gap
        gap = 2 * gap + 1
    out.append(m_hi)
    return sorted(set(x for x in out if m_lo <= x <= m_hi))


def swapped_vertical(scenario: Scenario) -> Scenario:
    """The scenario in which the time-reversed return leg is an out leg: V_A and V_D swapped.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    Scenario
        A copy with ``v_ascend_mps`` and ``v_descend_mps`` exchanged.
    """
    return scenario.replace(v_ascend_mps=scenario.v_descend_mps, v_descend_mps=scenario.v_ascend_mps,
                            allow_slot_above_bound=True)


def leg_block(scenario: Scenario, q_h: np.ndarray, m: int) -> Block:
    """The block of one leg: free slots 1..m-1 between the start (slot 0) and the hover point (slot m).

    Parameters
    ----------
    scenario : Scenario
    q_h : numpy.ndarray
        [3, K] hover points, metres.
    m : int
        Flying slots (the hover point is slot m).

    Returns
    -------
    Block
        M = m - 1 free slots.
    """
    return Block(scenario=scenario, M=m - 1, left=scenario.uav_start_m.T.copy(), right=q_h.copy())


@dataclasses.dataclass
class LegStart:
    """A collision-free start for one leg with m slots."""

    q: np.ndarray  # [3, K, m-1] free slots
    layered_q: np.ndarray  # [3, K, m-1] the layered path (may violate (3))
    source: LegSource
    loop: LoopResult | None


@dataclasses.dataclass
class SlotSearch:
    """What :func:`fewest_slots` found: m, m_L, the legs' starts and the stage report."""

    m: int
    m_l: int
    out: LegStart
    back: LegStart | None  # the return leg solved on its own (V_A != V_D), else None (Lemma 1)
    report: StageReport


def _leg_start(scenario: Scenario, q_h: np.ndarray, m: int, settings: Settings, observer: Observer,
               stage: str) -> tuple[LegStart | None, LoopResult | None]:
    """Layered path for m slots; if it violates (3), FPP-SCA from it. None when infeasible."""
    layers = layer_altitudes_m(scenario, q_h)
    path = layered_path(scenario, q_h, m, layers)[:, :, 1:m]
    if m == 1:
        return LegStart(path, path, LegSource.LAYERED, None), None
    block = leg_block(scenario, q_h, m)
    if scenario.K == 1 or block_worst_residual(block, path, None) <= settings.check_tol:
        return LegStart(path, path, LegSource.LAYERED, None), None
    loop = fpp_sca(block, path, settings, stage=stage, observer=observer)
    if loop.outcome is LoopOutcome.FEASIBLE:
        return LegStart(loop.q, path, LegSource.FPP_SCA, loop), loop
    return None, loop


def _blocking_pairs(loop: LoopResult | None, settings: Settings) -> list[BlockingPair]:
    if loop is None or loop.slack is None:
        return []
    K = loop.q.shape[1]
    j, k = np.triu_indices(K, 1)
    per_pair = loop.slack.sum(axis=1)
    out = []
    for i in np.argsort(-per_pair):
        if per_pair[i] > settings.fpp_slack_tol_m2 / max(1, len(per_pair)):
            slots = (np.flatnonzero(loop.slack[i] > 1e-9) + 1).tolist()
            out.append(BlockingPair(pair=[int(j[i]), int(k[i])], slack_m2=float(per_pair[i]), slots=slots[:10]))
    return out


def _sufficient_slots(scenario: Scenario, settings: Settings, try_m, c: int) -> int | None:
    """A horizon N that works: the flight with these hover points needs some m > c; N = 2m - 1
    re-optimises the hover points, so each candidate N is checked by steps 1-2 themselves."""
    m_ok = next((m for m in candidate_order(c + 1, 4 * c + 8) if try_m(m) is not None), None)
    if m_ok is None:
        return None
    n = 2 * m_ok - 1
    for _ in range(4):
        sc = scenario.replace(slots=n)
        try:
            hp, _ = find_hover_points(sc, settings, Observer())
            fewest_slots(sc, hp.q_h, settings, Observer(), suggest=False)
            return n
        except InfeasibleScenarioError:
            n = int(np.ceil(1.5 * n)) | 1
    return None


def fewest_slots(scenario: Scenario, q_h: np.ndarray, settings: Settings, observer: Observer, *,
                 suggest: bool = True, stage_prefix: str = "") -> SlotSearch:
    """Step 2 (seed eq. 12): m_L in closed form, then the smallest m >= m_L whose layered path, or
    FPP-SCA from it, is collision-free (galloping m_L, m_L+1, m_L+3, ... then bisection).

    Parameters
    ----------
    scenario : Scenario
    q_h : numpy.ndarray
        [3, K] hover points, metres.
    settings : Settings
        The FPP-SCA settings (``fpp_*``) and ``check_tol`` are used here.
    observer : Observer
        Receives every FPP-SCA iteration (stages ``fpp/m=...``, ``fpp-back/m=...``).
    stage_prefix : str
        Put before those stage names (the joint scheme's ``candidate-2/``: several candidates'
        progress and recordings stay apart).
    suggest : bool
        When no m fits, search for a horizon that does and name it in the error.

    Returns
    -------
    SlotSearch
        m, m_L, the out leg's start, the return leg's start (V_A != V_D only) and stage
        ``fewest_slots`` with a :class:`~tpc.core.records.SlotSearchInfo`.

    Raises
    ------
    InfeasibleScenarioError
        When m_L > ceil(N/2), or no m in [m_L, ceil(N/2)] gives a collision-free flight.
    """
    t0 = time.perf_counter()
    need = slots_needed(scenario, q_h)
    m_l = int(need.max())
    c = scenario.half_slots
    if m_l > c:
        n_needed = 2 * m_l - 1
        raise InfeasibleScenarioError(
            f"stage 'fewest slots': the hover points need m_L = {m_l} flying slots but at most "
            f"ceil(N/2) = {c} fit; use slots >= {n_needed}"
        )
    back_sc = None if scenario.symmetric else swapped_vertical(scenario)
    attempts: list[SlotAttempt] = []
    loops: list[LoopResult] = []
    cache: dict[int, tuple[LegStart, LegStart | None] | None] = {}

    def try_m(m: int):
        if m in cache:
            return cache[m]
        out, loop = _leg_start(scenario, q_h, m, settings, observer, f"{stage_prefix}fpp/m={m}")
        if loop is not None:
            loops.append(loop)
        back = None
        ok = out is not None
        blocking = _blocking_pairs(loop, settings) if out is None else []
        if ok and back_sc is not None:
            back, loop_b = _leg_start(back_sc, q_h, m, settings, observer, f"{stage_prefix}fpp-back/m={m}")
            if loop_b is not None:
                loops.append(loop_b)
            ok = back is not None
            if not ok:
                blocking = _blocking_pairs(loop_b, settings)
        attempts.append(SlotAttempt(m=m, feasible=ok, source=None if out is None else out.source,
                                    fpp_iterations=0 if loop is None else loop.iterations,
                                    blocking_pairs=blocking))
        cache[m] = (out, back) if ok else None
        return cache[m]

    lo_bad, found = m_l - 1, None
    for m in candidate_order(m_l, c):
        if try_m(m) is not None:
            found = m
            break
        lo_bad = m
    if found is None:
        pairs = attempts[-1].blocking_pairs if attempts else []
        remedy = "lower d_min_m, spread the starts, or lengthen the horizon (slots)"
        if suggest:
            n_ok = _sufficient_slots(scenario, settings, try_m, c)
            if n_ok is not None:
                remedy = f"slots = {n_ok} is solvable (checked), or lower d_min_m / spread the starts"
        raise InfeasibleScenarioError(
            f"stage 'fewest slots': FPP-SCA found no collision-free flight for any m in [{m_l}, {c}] "
            f"(blocking UAV pairs: {', '.join(f'{j + 1}-{k + 1}' for j, k in (p.pair for p in pairs[:3])) or 'none'}); "
            f"{remedy}"
        )
    while found - lo_bad > 1:  # bisection between the last infeasible and the first feasible m
        mid = (lo_bad + found) // 2
        if try_m(mid) is not None:
            found = mid
        else:
            lo_bad = mid
    out, back = cache[found]
    forced = [a.blocking_pairs for a in attempts if not a.feasible and a.m < found]
    pairs = sorted({tuple(p.pair) for group in forced for p in group})
    info = SlotSearchInfo(m_l=m_l, m=found, m_k=need.tolist(), attempts=sorted(attempts, key=lambda a: a.m),
                          forced_by_pairs=[list(p) for p in pairs])
    report = StageReport("fewest_slots", "found", time.perf_counter() - t0, loops, info)
    return SlotSearch(found, m_l, out, back, report)


__all__ = ["slots_needed", "lower_bound_m", "candidate_order", "swapped_vertical", "leg_block", "LegStart",
           "SlotSearch", "fewest_slots"]
