"""One hover candidate of the ``joint`` scheme (:mod:`tpc.schemes.joint`, which runs the candidates
in worker processes, prunes them and picks the best): what each of its two phases computes.

- phase 1, :func:`candidate_steps`: the fewest flying slots m (step 2) and the first flight SCA
  loop, the hover slot free and weighted by :func:`hover_block_weights`, assembled and checked;
  its state at the pruning point is a :class:`FlightState`;
- phase 2, :func:`finish_steps`: the silent-link detour rounds (:func:`tpc.algorithms.silent.best_detour`
  for each silent UAV, on worker processes when there are several), the assembly (Lemmas 1-2),
  the exact check and the refinement over the half horizon (:func:`half_horizon_weights`), kept
  when better; its result is a :class:`CandidateResult`.

Both records are picklable: they cross process boundaries.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.algorithms.assembly import assemble, assemble_at_p_max, mirror_half
from tpc.algorithms.power import allocate_power
from tpc.schemes.flight import flight_sca
from tpc.algorithms.slots import fewest_slots, leg_block, swapped_vertical
from tpc.model.block import Block
from tpc.model.checker import check, require_feasible
from tpc.model.observe import Observer
from tpc.run.pool import TaskRunner
from tpc.core.records import Detour, HoverPoints, JointFlightInfo, LoopResult, RefineInfo, StageReport
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings


def hover_block_weights(scenario: Scenario, m: int) -> np.ndarray:
    """[m] objective weights of slots 1..m of the out leg: 1 per flight slot, (N + 2 - 2m)/2 for
    the hover slot m (half of the hover slots; the other half of the objective is the mirror)."""
    w = np.ones(m)
    w[-1] = (scenario.slots + 2 - 2 * m) / 2.0
    return w


def half_horizon_weights(scenario: Scenario) -> np.ndarray:
    """[c] weights of slots 1..c = ceil(N/2) under Lemma 1: 1 each, 1/2 for the middle slot of
    an odd N (it is not mirrored)."""
    c = scenario.half_slots
    w = np.ones(c)
    if scenario.slots % 2 == 1:
        w[-1] = 0.5
    return w


@dataclasses.dataclass
class CandidateResult:
    """What one hover candidate gave (picklable: it crosses process boundaries)."""

    index: int
    label: str
    ok: bool
    error: str
    q: np.ndarray | None = None  # [3, K, N+2]
    p: np.ndarray | None = None  # [K, N+2]
    sbar_bps_hz: float = -np.inf
    m: int = 0
    m_l: int = 0
    stages: dict[str, StageReport] = dataclasses.field(default_factory=dict)
    start_q: np.ndarray | None = None
    start_p: np.ndarray | None = None
    initial_q: np.ndarray | None = None
    initial_p: np.ndarray | None = None
    initial_sbar: float = float("nan")
    start_sbar: float = float("nan")
    refined: bool = False
    events: list = dataclasses.field(default_factory=list)
    exception: Exception | None = None  # why the candidate failed (re-raised when all fail)
    #: S-bar (exact checker) of the assembly after the first flight loop: the pruning point
    flight_sbar: float = -np.inf
    #: S-bar of the fly-hover-fly assembly after the detour rounds, before the refinement
    assembled_sbar: float = -np.inf
    #: why the candidate was not finished ("" when it was): :func:`tpc.schemes.joint.prune_candidates`
    pruned: str = ""
    #: seconds of its fewest-slots search, first flight loop, detour rounds and refinement
    times_s: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class FlightState:
    """One hover candidate at the pruning point (after its first flight loop; picklable): what
    :func:`finish_steps` needs to run the detour rounds and the refinement."""

    index: int
    label: str
    m: int
    m_l: int
    stages: dict[str, StageReport]
    start_q: np.ndarray  # [3, K, N+2]
    start_p: np.ndarray  # [K, N+2]
    initial_q: np.ndarray
    initial_p: np.ndarray
    initial_sbar: float
    start_sbar: float
    q: np.ndarray  # [3, K, N+2] the assembly after the first flight loop
    p: np.ndarray  # [K, N+2]
    sbar_bps_hz: float  # its S-bar (exact checker), -inf when it fails the checker
    flight_s: float  # time of the flight stage so far
    loops: list[LoopResult]
    block: Block | None = None  # the one-leg flight block (V_A = V_D, m > 1): detour rounds to run
    res: LoopResult | None = None  # its last loop
    hover_slot_free: bool = False
    times_s: dict[str, float] = dataclasses.field(default_factory=dict)
    events: list = dataclasses.field(default_factory=list)
    seq: int = 0  # events sent live so far


def candidate_steps(scenario: Scenario, settings: Settings, hp: HoverPoints, index: int,
                     obs: Observer) -> FlightState:
    """Phase 1 of one hover candidate: the fewest flying slots m (step 2) and the first flight
    SCA loop (both legs when V_A != V_D), assembled and checked: the pruning point."""
    tag = f"candidate-{index + 1}"
    slots = fewest_slots(scenario, hp.q_h, settings, obs, stage_prefix=f"{tag}/")
    m, m_l, out, back = slots.m, slots.m_l, slots.out, slots.back
    stages: dict[str, StageReport] = {"fewest_slots": slots.report}
    init_q, init_p = assemble_at_p_max(scenario, hp.q_h, m, out.layered_q, None if back is None else back.layered_q)
    start_q, start_p = assemble_at_p_max(scenario, hp.q_h, m, out.q, None if back is None else back.q)
    init_check = check(scenario, init_q, init_p, tol=settings.check_tol)
    start_check = check(scenario, start_q, start_p, tol=settings.check_tol)
    require_feasible(start_check, f"{tag} init")
    K = scenario.K
    t0 = time.perf_counter()
    loops: list[LoopResult] = []
    block = res = None
    if m == 1:
        q, p = start_q, start_p
    elif back is None:  # V_A = V_D: one leg, the hover slot m free
        block = Block(scenario=scenario, M=m, left=scenario.uav_start_m.T.copy(), right=None,
                      weights=hover_block_weights(scenario, m))
        q0 = np.concatenate([out.q, hp.q_h[:, :, None]], axis=2)
        p0 = np.concatenate([np.full((K, m - 1), scenario.p_max_w), hp.p_h[:, None]], axis=1)
        res = flight_sca(block, q0, p0, settings, stage=f"{tag}/flight", tol=settings.sca_tol,
                         max_iter=settings.sca_max_iter, observer=obs, polish=True, power_pass=True)
        loops.append(res)
        q, p = assemble(scenario, res.q[:, :, :m - 1], res.p[:, :m - 1], res.q[:, :, m - 1], res.p[:, m - 1], m)
    else:  # V_A != V_D: both legs must meet at the same hover point, which stays fixed
        legs = {}
        for name, sc, leg in (("flight", scenario, out), ("flight-back", swapped_vertical(scenario), back)):
            res = flight_sca(leg_block(sc, hp.q_h, m), leg.q, np.full((K, m - 1), scenario.p_max_w), settings,
                             stage=f"{tag}/{name}", tol=settings.sca_tol, max_iter=settings.sca_max_iter,
                             observer=obs, polish=True, power_pass=True)
            loops.append(res)
            legs[name] = res
        res = None
        p_h = allocate_power(scenario, hp.q_h[:, :, None], hp.p_h[:, None])[:, 0]
        q, p = assemble(scenario, legs["flight"].q, legs["flight"].p, hp.q_h, p_h, m,
                        legs["flight-back"].q, legs["flight-back"].p)
    report = check(scenario, q, p, tol=settings.check_tol)
    times = {"fewest_slots": slots.report.wall_time_s, "first_flight": time.perf_counter() - t0}
    return FlightState(index, hp.label, m, m_l, stages, start_q, start_p, init_q, init_p,
                       init_check.average_sum_rate_bps_hz, start_check.average_sum_rate_bps_hz, q, p,
                       report.average_sum_rate_bps_hz if report.ok else -np.inf, time.perf_counter() - t0,
                       loops, block, res, hover_slot_free=back is None, times_s=times)


def finish_steps(scenario: Scenario, settings: Settings, st: FlightState, obs: Observer) -> CandidateResult:
    """Phase 2 of one hover candidate: the silent-link detour rounds (one leg), the assembly
    (Lemmas 1-2), exact check, and the refinement over the (half) horizon, kept when better."""
    tag = f"candidate-{st.index + 1}"
    t0 = time.perf_counter()
    loops, detours = list(st.loops), []
    q, p, m = st.q, st.p, st.m
    if st.block is not None:
        res, detours, extra_loops = _detour_rounds(st.block, st.res, settings, obs, tag)
        loops.extend(extra_loops)
        if extra_loops:  # else the first loop's assembly, as it is
            q, p = assemble(scenario, res.q[:, :, :m - 1], res.p[:, :m - 1], res.q[:, :, m - 1], res.p[:, m - 1], m)
    report = check(scenario, q, p, tol=settings.check_tol)
    require_feasible(report, f"{tag} assembly")
    assembled_sbar = report.average_sum_rate_bps_hz
    times = {**st.times_s, "detours": time.perf_counter() - t0}
    stages = dict(st.stages)
    stages["flight_sca"] = StageReport("flight_sca", ",".join(lp.outcome.value for lp in loops) or "skipped",
                                       st.flight_s + time.perf_counter() - t0, loops,
                                       JointFlightInfo(reason="; ".join(lp.reason for lp in loops),
                                                       hover_slot_free=st.hover_slot_free,
                                                       detours=detours if st.hover_slot_free else []))
    refined = False
    if settings.joint_refine:
        t0 = time.perf_counter()
        N = scenario.slots
        if scenario.symmetric:
            c = scenario.half_slots
            block = Block(scenario=scenario, M=c, left=scenario.uav_start_m.T.copy(), right=None,
                          weights=half_horizon_weights(scenario))
            res = flight_sca(block, q[:, :, 1:c + 1], p[:, 1:c + 1], settings, stage=f"{tag}/refine",
                             tol=settings.sca_tol, max_iter=settings.sca_max_iter, observer=obs, polish=True,
                             power_pass=True)
            q2, p2 = mirror_half(scenario, res.q, res.p)
        else:
            start = scenario.uav_start_m.T.copy()
            block = Block(scenario=scenario, M=N, left=start, right=start)
            res = flight_sca(block, q[:, :, 1:N + 1], p[:, 1:N + 1], settings, stage=f"{tag}/refine",
                             tol=settings.sca_tol, max_iter=settings.sca_max_iter, observer=obs, polish=True,
                             power_pass=True)
            q2, p2 = q.copy(), np.zeros_like(p)
            q2[:, :, 1:N + 1], p2[:, 1:N + 1] = res.q, res.p
        rep2 = check(scenario, q2, p2, tol=settings.check_tol)
        refined = bool(rep2.ok and rep2.average_sum_rate_bps_hz > report.average_sum_rate_bps_hz)
        if refined:
            q, p, report = q2, p2, rep2
        stages["refine"] = StageReport("refine", res.outcome.value, time.perf_counter() - t0, [res],
                                       RefineInfo(reason=res.reason, kept=refined))
        times["refine"] = stages["refine"].wall_time_s
    return CandidateResult(st.index, st.label, True, "", q, p, report.average_sum_rate_bps_hz, st.m, st.m_l, stages,
                           st.start_q, st.start_p, st.initial_q, st.initial_p, st.initial_sbar, st.start_sbar,
                           refined, flight_sbar=st.sbar_bps_hz, assembled_sbar=assembled_sbar,
                           times_s=times)


@dataclasses.dataclass(frozen=True)
class DetourTask:
    """One silent UAV's detour search from the iterate (q [3, K, M] m, p [K, M] W) of objective
    ``current``."""

    block: Block
    q: np.ndarray
    p: np.ndarray
    uav: int
    current: float


def _detour_task(task: DetourTask):
    """One silent UAV's best detour (:func:`tpc.algorithms.silent.best_detour`)."""
    from tpc.algorithms.silent import best_detour

    return best_detour(task.block, task.q, task.p, task.uav, task.current)


def _detour_runner(settings: Settings, recording: bool, n: int) -> TaskRunner:
    """Where the silent UAVs' detour searches run: ``parallel_workers`` local processes (or the
    dask cluster at ``parallel_scheduler``) for more than one search, else this process."""
    if n < 2:
        return TaskRunner()
    return TaskRunner(settings.parallel_workers, settings.parallel_scheduler, setting="parallel_scheduler",
                      preload=("tpc.schemes.joint",), recording=recording, tasks=n)


def _detour_rounds(block: Block, res: LoopResult, settings: Settings, obs: Observer,
                   tag: str) -> tuple[LoopResult, list[Detour], list[LoopResult]]:
    """While a UAV silent at the hover slot has a detour that raises the objective
    (:mod:`tpc.algorithms.silent`), take the best one and run the flight SCA again from there,
    for at most ``settings.detour_rounds`` rounds; a round whose SCA does not end above the
    iterate it started from ends the search. Returns the last loop, what was taken and the
    loops run."""
    from tpc.algorithms.sca import block_objective

    taken: list[Detour] = []
    loops: list[LoopResult] = []
    sc = block.scenario
    for _ in range(settings.detour_rounds):
        f = block_objective(block, res.q, res.p)
        silent = np.flatnonzero(res.p[:, -1] < 1e-3 * sc.p_max_w)
        found = None
        # each silent UAV's search is independent: on the parallel mode's workers when there are
        # several (the same detours in the same order as one after the other)
        with _detour_runner(settings, recording=type(obs) is not Observer, n=silent.size) as runner:
            found_each = runner.map(_detour_task, [DetourTask(block, res.q, res.p, int(k), f) for k in silent])
        for d in found_each:
            if d is not None and d.objective > f * (1.0 + settings.sca_tol) and (
                    found is None or d.objective > found.objective):
                found = d
        if found is None:
            break
        nxt = flight_sca(block, found.q, found.p, settings, stage=f"{tag}/flight-detour-uav{found.uav + 1}",
                       tol=settings.sca_tol, max_iter=settings.sca_max_iter, observer=obs, polish=True,
                       power_pass=True)
        loops.append(nxt)
        f_new = block_objective(block, nxt.q, nxt.p)
        taken.append(Detour(uav=found.uav + 1, depart_slot=found.depart_slot + 1,
                            objective_before_bps_hz=2 * f / sc.slots, detour_bps_hz=2 * found.objective / sc.slots,
                            after_sca_bps_hz=2 * f_new / sc.slots))
        if f_new <= f:
            break
        res = nxt
    return res, taken, loops
