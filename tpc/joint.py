"""The default scheme, ``joint``: the fly-hover-fly pipeline with exact per-slot power, hover
points chosen jointly with the flight, hover candidates judged end to end, and a final
refinement over the whole (symmetric) horizon.

    hover candidates (step 1, several on/off patterns)
      -> for each, in parallel worker processes:
           fewest flying slots m (step 2) -> flight SCA over slots 1..m with the hover slot m
           free and weighted by its (N + 2 - 2m)/2 hover slots, a power pass before every step
           -> assembly (Lemmas 1-2) -> refinement: SCA over the half horizon 1..ceil(N/2)
           (Lemma 1) with the power pass, kept when better -> exact check
      -> the candidate with the best S-bar (ties: the earlier candidate)

Why each part (issue 11):
- positions fixed, the power problem separates over slots and is small (K variables in a box):
  :func:`tpc.algorithms.power.allocate_power` solves it nearly exactly, where the sqrt(p)
  surrogate can neither switch a link on nor off;
- the hover slot free in the flight SCA: the hover point, the hover power and a silent UAV's
  waiting place are chosen by the same objective as the flight (2 sum_{n<m} S[n] +
  (N + 2 - 2m) S_h), not by the hover rate alone; a UAV silent at the hover has no endpoint;
- several hover candidates: patterns with almost the same hover rate can differ in flight
  length, which the hover rate alone does not see;
- the refinement lets m and the hover points move (the fly-hover-fly form is not imposed).

Results do not depend on the number of worker processes: each candidate is solved by the same
deterministic code in its own process, and the choice among them is by (S-bar, index).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.algorithms.assembly import assemble, assemble_at_p_max, mirror_half
from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.power import allocate_power
from tpc.algorithms.sca import rate_sca
from tpc.algorithms.segments import flight_sca
from tpc.algorithms.slots import fewest_slots, leg_block, swapped_vertical
from tpc.block import Block
from tpc.checker import check, require_feasible
from tpc.errors import InfeasibleScenarioError, TPCError
from tpc.observe import Fanout, Observer
from tpc.parallel import LocalPool, TaskRunner, progress_sink, usable_cores
from tpc.records import (CandidateRow, CandidatesInfo, Detour, HoverPoints, JointFlightInfo, LoopResult, RefineInfo,
                         StageReport)
from tpc.scenario import Scenario
from tpc.settings import Settings, hover_candidates_for
from tpc.solution import Solution


class Recorded(Observer):
    """Buffers every observer event (picklable), to be replayed in the parent process in order
    (:meth:`tpc.observe.Observer.replay`)."""

    def __init__(self) -> None:
        self.events: list[tuple[str, tuple]] = []

    def stage_started(self, stage, info):
        self.events.append(("stage_started", (stage, info)))

    def iteration(self, stage, record, q, p):
        self.events.append(("iteration", (stage, record, np.array(q), None if p is None else np.array(p))))

    def stage_finished(self, stage, outcome, info):
        self.events.append(("stage_finished", (stage, outcome, info)))


class Forward(Observer):
    """Sends each event, numbered in order, to ``sink`` as ``(index, seq, event, args)`` as it
    happens (a hover candidate's progress; q and p are not sent)."""

    def __init__(self, sink, index: int) -> None:
        self.sink, self.index, self.seq = sink, index, 0

    def _send(self, event: str, args: tuple) -> None:
        self.sink((self.index, self.seq, event, args))
        self.seq += 1

    def stage_started(self, stage, info):
        self._send("stage_started", (stage, info))

    def iteration(self, stage, record, q, p):
        self._send("iteration", (stage, record, None, None))

    def stage_finished(self, stage, outcome, info):
        self._send("stage_finished", (stage, outcome, info))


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


def _solve_candidate(scenario: Scenario, settings: Settings, hp: HoverPoints, index: int,
                     record: bool, sink=None) -> CandidateResult:
    """Steps 2-3 and the refinement for one hover candidate; its events recorded (``record``) and,
    as they happen, sent to ``sink`` (:class:`Forward`; in a worker: the pool's progress queue)."""
    rec = Recorded() if record else Observer()
    sink = sink or progress_sink()
    obs = rec if sink is None else Fanout(rec, Forward(sink, index))
    try:
        res = _candidate_steps(scenario, settings, hp, index, obs)
    except TPCError as exc:  # this candidate failed (infeasible m, solver failure): the others may not
        res = CandidateResult(index, hp.label, False, str(exc), exception=exc)
    res.events = getattr(rec, "events", [])
    return res


def _candidate_steps(scenario: Scenario, settings: Settings, hp: HoverPoints, index: int,
                     obs: Observer) -> CandidateResult:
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
    detours: list[Detour] = []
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
        res, detours, extra_loops = _detour_rounds(block, res, settings, obs, tag)
        loops.extend(extra_loops)
        q, p = assemble(scenario, res.q[:, :, :m - 1], res.p[:, :m - 1], res.q[:, :, m - 1], res.p[:, m - 1], m)
    else:  # V_A != V_D: both legs must meet at the same hover point, which stays fixed
        legs = {}
        for name, sc, leg in (("flight", scenario, out), ("flight-back", swapped_vertical(scenario), back)):
            res = flight_sca(leg_block(sc, hp.q_h, m), leg.q, np.full((K, m - 1), scenario.p_max_w), settings,
                           stage=f"{tag}/{name}", tol=settings.sca_tol, max_iter=settings.sca_max_iter,
                           observer=obs, polish=True, power_pass=True)
            loops.append(res)
            legs[name] = res
        p_h = allocate_power(scenario, hp.q_h[:, :, None], hp.p_h[:, None])[:, 0]
        q, p = assemble(scenario, legs["flight"].q, legs["flight"].p, hp.q_h, p_h, m,
                        legs["flight-back"].q, legs["flight-back"].p)
    report = check(scenario, q, p, tol=settings.check_tol)
    require_feasible(report, f"{tag} assembly")
    stages["flight_sca"] = StageReport("flight_sca", ",".join(lp.outcome.value for lp in loops) or "skipped",
                                       time.perf_counter() - t0, loops,
                                       JointFlightInfo(reason="; ".join(lp.reason for lp in loops),
                                                       hover_slot_free=back is None,
                                                       detours=detours if back is None else []))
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
    return CandidateResult(index, hp.label, True, "", q, p, report.average_sum_rate_bps_hz, m, m_l, stages,
                           start_q, start_p, init_q, init_p, init_check.average_sum_rate_bps_hz,
                           start_check.average_sum_rate_bps_hz, refined)


def _detour_task(task: tuple):
    """One silent UAV's best detour (:func:`tpc.algorithms.silent.best_detour`)."""
    from tpc.algorithms.silent import best_detour

    block, q, p, uav, current = task
    return best_detour(block, q, p, uav, current)


def _detour_runner(settings: Settings, recording: bool, n: int) -> TaskRunner:
    """Where the silent UAVs' detour searches run: ``parallel_workers`` local processes (or the
    dask cluster at ``parallel_scheduler``) for more than one search, else this process."""
    if n < 2:
        return TaskRunner()
    return TaskRunner(settings.parallel_workers, settings.parallel_scheduler, setting="parallel_scheduler",
                      preload=("tpc.joint",), recording=recording, tasks=n)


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
            found_each = runner.map(_detour_task, [(block, res.q, res.p, int(k), f) for k in silent])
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


def _candidate_task(args) -> CandidateResult:
    return _solve_candidate(*args)


def _run_parallel(tasks: list, workers: int, record: bool = False, on_progress=None) -> list[CandidateResult]:
    """The candidates in ``workers`` local processes (:class:`tpc.parallel.LocalPool`: they leave
    Ctrl-C to this process, die on SIGTERM and with this process), results in task order, each
    candidate's events reaching ``on_progress`` as they happen. On any exception here (Ctrl-C,
    SIGTERM, a worker that died) the workers are killed at once, not waited for."""
    with LocalPool(workers, record=record, preload=("tpc.joint",), progress=on_progress is not None) as pool:
        return pool.map(_candidate_task, tasks, on_progress=on_progress)


def _workers(settings: Settings, n: int) -> int:
    """Worker processes for ``n`` candidates: ``candidate_workers``, or for 0 (auto) twice the
    usable cores (:func:`tpc.parallel.usable_cores`), at most ``n``."""
    w = settings.candidate_workers or 2 * usable_cores()
    return max(1, min(w, n))


def solve_joint(scenario: Scenario, settings: Settings, observer: Observer) -> Solution:
    """The ``joint`` scheme (module docstring). Every returned trajectory has passed the exact
    checker; with no candidate solvable the first candidate's error is raised.

    Parameters
    ----------
    scenario : Scenario
    settings : Settings
        ``hover_candidates``, ``candidate_workers``, ``detour_rounds`` and ``joint_refine`` are
        this scheme's own.
    observer : Observer
        Receives every iteration, candidate by candidate in candidate order (whatever the workers).

    Returns
    -------
    Solution
        Scheme ``joint``; stages ``hover``, the chosen candidate's ``fewest_slots``,
        ``flight_sca`` and ``refine``, and ``candidates`` (a :class:`~tpc.records.CandidatesInfo`).

    Raises
    ------
    TPCError
        The first candidate's error, when no candidate is solvable.
    """
    t_start = time.perf_counter()
    stages: dict[str, StageReport] = {}
    n_candidates = hover_candidates_for(settings, scenario.K)  # 0 (auto): by K
    hp, stages["hover"] = find_hover_points(scenario, settings, observer,
                                            extra_patterns=max(0, n_candidates - 1))
    cands = hp.candidates[:n_candidates]
    record = type(observer) is not Observer
    tasks = [(scenario, settings, c, i, record) for i, c in enumerate(cands)]
    workers = _workers(settings, len(tasks))
    t0 = time.perf_counter()
    shown = [0] * len(tasks)  # per candidate: how many of its events reached observer.live

    def live(item) -> None:
        index, seq, event, args = item
        shown[index] = seq + 1
        observer.live(event, args)

    on_progress = live if observer.shows_live else None
    if workers > 1:
        results = _run_parallel(tasks, workers, record, on_progress)
    else:
        results = [_solve_candidate(*t, sink=on_progress) for t in tasks]
    for r in results:  # replay in candidate order: the recording does not depend on the workers
        for seq, (name, args) in enumerate(r.events):
            observer.replay(name, args, shown_live=seq < shown[r.index])
    good = [r for r in results if r.ok]
    if not good:  # every candidate failed: the first one's error, with its type (exit code)
        raise results[0].exception or InfeasibleScenarioError(results[0].error)
    best = max(good, key=lambda r: (r.sbar_bps_hz, -r.index))
    report = check(scenario, best.q, best.p, tol=settings.check_tol)
    require_feasible(report, "joint")
    stages.update(best.stages)
    stages["candidates"] = StageReport("candidates", f"best {best.index + 1} of {len(results)}",
                                       time.perf_counter() - t0, [], CandidatesInfo(
        workers=workers,
        chosen=best.index + 1,
        table=[CandidateRow(candidate=r.index + 1, label=r.label, on=list(cands[r.index].on_pattern),
                            hover_sum_rate_bps_hz=cands[r.index].sum_rate_bps_hz, ok=r.ok, error=r.error,
                            m=r.m, sbar_bps_hz=r.sbar_bps_hz if r.ok else None, refined=r.refined,
                            solver_failed=not r.ok and not isinstance(r.exception, InfeasibleScenarioError))
               for r in results],
    ))
    return Solution(scenario, settings, "joint", best.q, best.p, report, stages, m=best.m, m_l=best.m_l,
                    hover=cands[best.index], initial_average_sum_rate_bps_hz=best.initial_sbar,
                    sca_start_average_sum_rate_bps_hz=best.start_sbar, refined=best.refined,
                    wall_time_s=time.perf_counter() - t_start, initial_q=best.initial_q, initial_p=best.initial_p,
                    start_q=best.start_q, start_p=best.start_p)


__all__ = ["solve_joint", "allocate_power_solution"]


def allocate_power_solution(scenario: Scenario, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The per-slot power allocation of a whole trajectory (slots 0 and N+1 stay 0).

    Parameters
    ----------
    scenario : Scenario
    q : numpy.ndarray
        [3, K, N+2] positions, metres.
    p : numpy.ndarray
        [K, N+2] powers, watts: the allocation's start.

    Returns
    -------
    numpy.ndarray
        [K, N+2] watts.
    """
    N = scenario.slots
    out = np.zeros_like(p)
    out[:, 1:N + 1] = allocate_power(scenario, q[:, :, 1:N + 1], p[:, 1:N + 1])
    return out
