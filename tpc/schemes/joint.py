"""The default scheme, ``joint``: the fly-hover-fly pipeline with exact per-slot power, hover
points chosen jointly with the flight, hover candidates judged end to end, and a final
refinement over the whole (symmetric) horizon.

    hover candidates (step 1, several on/off patterns)
      -> phase 1, for each, in parallel worker processes:
           fewest flying slots m (step 2) -> flight SCA over slots 1..m with the hover slot m
           free and weighted by its (N + 2 - 2m)/2 hover slots, a power pass before every step
           -> assembly (Lemmas 1-2), exact check
      -> pruning (candidate_prune, ``prune_candidates``): only the candidates within the
         margin of the best S-bar so far go on; bit-identical flights are finished once
      -> phase 2, for each survivor: silent-link detour rounds -> assembly -> refinement: SCA
           over the half horizon 1..ceil(N/2) (Lemma 1) with the power pass, kept when better
           -> exact check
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

What one candidate computes in each phase is :mod:`tpc.schemes.joint_candidate`; this module runs
the candidates, prunes them and picks the best.

Results do not depend on the number of worker processes: each candidate is solved by the same
deterministic code in its own process, the pruning waits for every candidate's phase 1 and
decides by (S-bar, index), and so does the choice among the finished ones.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable

import numpy as np

from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.power import allocate_power
from tpc.model.checker import check, require_feasible
from tpc.core.errors import InfeasibleScenarioError, TPCError
from tpc.model.observe import Observer
from tpc.run.cores import usable_cores
from tpc.run.pool import LocalPool
from tpc.run.worker_events import LiveReplay, sent_live, worker_observers
from tpc.core.records import CandidateRow, CandidatesInfo, HoverPoints, StageReport
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings, hover_candidates_for
from tpc.model.solution import Solution
from tpc.schemes.joint_candidate import CandidateResult, FlightState, candidate_steps, finish_steps


def _solve_flight(scenario: Scenario, settings: Settings, hp: HoverPoints, index: int,
                  record: bool, sink=None) -> FlightState | CandidateResult:
    """Phase 1 of one hover candidate (:func:`candidate_steps`); a failed candidate's
    :class:`CandidateResult` (not ok) instead."""
    rec, obs = worker_observers(index, record, sink)
    try:
        state = candidate_steps(scenario, settings, hp, index, obs)
    except TPCError as exc:  # this candidate failed (infeasible m, solver failure): the others may not
        res = CandidateResult(index, hp.label, False, str(exc), exception=exc)
        res.events = getattr(rec, "events", [])
        return res
    state.events, state.seq = getattr(rec, "events", []), sent_live(obs, 0)
    return state


def _solve_finish(scenario: Scenario, settings: Settings, state: FlightState, record: bool,
                  sink=None) -> CandidateResult:
    """Phase 2 of one hover candidate (:func:`finish_steps`), its events after phase 1's."""
    rec, obs = worker_observers(state.index, record, sink, state.seq)
    try:
        res = finish_steps(scenario, settings, state, obs)
    except TPCError as exc:
        res = CandidateResult(state.index, state.label, False, str(exc), exception=exc)
    res.events = state.events + getattr(rec, "events", [])
    return res


def _solve_candidate(scenario: Scenario, settings: Settings, hp: HoverPoints, index: int,
                     record: bool, sink=None) -> CandidateResult:
    """Steps 2-3 and the refinement for one hover candidate, both phases in a row."""
    state = _solve_flight(scenario, settings, hp, index, record, sink)
    if isinstance(state, CandidateResult):
        return state
    return _solve_finish(scenario, settings, state, record, sink)


@dataclasses.dataclass(frozen=True)
class FlightTask:
    """Phase 1 of one hover candidate as a worker process receives it (``sink``: where its events
    go live when it runs in this process; a worker sends them to :func:`progress_sink`)."""

    scenario: Scenario
    settings: Settings
    hover: HoverPoints
    index: int
    record: bool
    sink: Callable[[Any], None] | None = None


@dataclasses.dataclass(frozen=True)
class FinishTask:
    """Phase 2 of one hover candidate from its phase-1 state (``sink`` as :class:`FlightTask`)."""

    scenario: Scenario
    settings: Settings
    state: FlightState
    record: bool
    sink: Callable[[Any], None] | None = None


def _flight_task(task: FlightTask) -> FlightState | CandidateResult:
    return _solve_flight(task.scenario, task.settings, task.hover, task.index, task.record, task.sink)


def _finish_task(task: FinishTask) -> CandidateResult:
    return _solve_finish(task.scenario, task.settings, task.state, task.record, task.sink)


def _same_flight(a: FlightState, b: FlightState) -> bool:
    """Phase 2 of ``a`` and ``b`` would be the same computation: the same m, the same assembly
    and (one leg) the same last flight iterate, bit for bit."""
    if a.m != b.m or (a.block is None) != (b.block is None) or a.hover_slot_free != b.hover_slot_free:
        return False
    if not (np.array_equal(a.q, b.q) and np.array_equal(a.p, b.p)):
        return False
    return a.res is None or (np.array_equal(a.res.q, b.res.q) and np.array_equal(a.res.p, b.res.p))


def prune_candidates(flights: list, margin: float) -> dict[int, tuple[str, int | None]]:
    """Which hover candidates are not finished, decided from their states at the pruning point
    (:class:`FlightState`; failed candidates, :class:`CandidateResult`, are left out) by value
    and index only, never by finishing order.

    A candidate whose S-bar after its first flight loop is below ``(1 - margin)`` times the best
    one's is dropped (``margin = inf``: none is); of candidates whose flights coincide bit for bit
    (:func:`_same_flight`) only the first (lowest index) is finished, the others share its result.

    Returns
    -------
    dict
        candidate index -> (why, the index whose result it shares or None).
    """
    states = [f for f in flights if isinstance(f, FlightState)]
    if not states:
        return {}
    best = max(states, key=lambda f: (f.sbar_bps_hz, -f.index))
    out: dict[int, tuple[str, int | None]] = {}
    if np.isfinite(margin) and np.isfinite(best.sbar_bps_hz):
        bar = best.sbar_bps_hz - margin * abs(best.sbar_bps_hz)
        for f in states:
            if f.sbar_bps_hz < bar:
                out[f.index] = (f"pruned after its first flight loop: S-bar {f.sbar_bps_hz:.6g} below candidate "
                                f"{best.index + 1}'s {best.sbar_bps_hz:.6g} by more than candidate_prune = {margin:g}",
                                None)
    kept: list[FlightState] = []
    for f in sorted(states, key=lambda f: f.index):
        if f.index in out:
            continue
        twin = next((k for k in kept if _same_flight(k, f)), None)
        if twin is None:
            kept.append(f)
        else:
            out[f.index] = (f"same flight as candidate {twin.index + 1} after its first loop: shares its result",
                            twin.index)
    return out


def _run_candidates_in_workers(tasks: list, workers: int, record: bool, on_progress, finish) -> list[CandidateResult]:
    """The candidates in ``workers`` local processes (:class:`tpc.run.pool.LocalPool`: they leave
    Ctrl-C to this process, die on SIGTERM and with this process): phase 1 of every candidate,
    then ``finish(flights, run)`` with ``run(fn, tasks)`` mapping phase 2 on the same pool;
    results in task order, each candidate's events reaching ``on_progress`` as they happen. On any
    exception here (Ctrl-C, SIGTERM, a worker that died) the workers are killed at once, not
    waited for."""
    with LocalPool(workers, record=record, preload=("tpc.schemes.joint",), progress=on_progress is not None) as pool:
        flights = pool.map(_flight_task, tasks, on_progress=on_progress)
        return finish(flights, lambda fn, more: pool.map(fn, more, on_progress=on_progress))


def _workers(settings: Settings, n: int) -> int:
    """Worker processes for ``n`` candidates: ``candidate_workers``, or for 0 (auto) twice the
    usable cores (:func:`tpc.run.cores.usable_cores`), at most ``n``."""
    w = settings.candidate_workers or 2 * usable_cores()
    return max(1, min(w, n))


def solve_joint(scenario: Scenario, settings: Settings, observer: Observer) -> Solution:
    """The ``joint`` scheme (module docstring). Every returned trajectory has passed the exact
    checker; with no candidate solvable the first candidate's error is raised.

    Parameters
    ----------
    scenario : Scenario
    settings : Settings
        ``hover_candidates``, ``candidate_workers``, ``candidate_prune``, ``detour_rounds`` and
        ``joint_refine`` are this scheme's own.
    observer : Observer
        Receives every iteration, candidate by candidate in candidate order (whatever the workers).

    Returns
    -------
    Solution
        Scheme ``joint``; stages ``hover``, the chosen candidate's ``fewest_slots``,
        ``flight_sca`` and ``refine``, and ``candidates`` (a :class:`~tpc.core.records.CandidatesInfo`).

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
    tasks = [FlightTask(scenario, settings, c, i, record) for i, c in enumerate(cands)]
    workers = _workers(settings, len(tasks))
    t0 = time.perf_counter()
    shown = LiveReplay(observer, len(tasks))
    on_progress = shown.on_progress
    pruned: dict[int, tuple[str, int | None]] = {}

    def finish(flights: list, run) -> list[CandidateResult]:
        """Phase 2 of the candidates the rule keeps (``run(fn, tasks)``); the others' results."""
        pruned.update(prune_candidates(flights, settings.candidate_prune))
        todo = [f for f in flights if isinstance(f, FlightState) and f.index not in pruned]
        done = dict(zip([f.index for f in todo], run(_finish_task, [FinishTask(scenario, settings, f, record) for f in todo])))
        if not any(r.ok for r in done.values()):  # every finished one failed: the dropped ones after all
            late = [f for f in flights if isinstance(f, FlightState) and pruned.get(f.index, ("", 0))[1] is None]
            for f in late:
                del pruned[f.index]
            done.update(zip([f.index for f in late], run(_finish_task, [FinishTask(scenario, settings, f, record) for f in late])))
        out = []
        for f in flights:
            if not isinstance(f, FlightState):
                out.append(f)
            elif f.index in done:
                out.append(done[f.index])
            else:  # not finished: its phase-1 events, no trajectory
                out.append(CandidateResult(f.index, f.label, False, "", m=f.m, m_l=f.m_l, events=f.events,
                                           flight_sbar=f.sbar_bps_hz, pruned=pruned[f.index][0],
                                           times_s=f.times_s))
        return out

    if workers > 1:
        results = _run_candidates_in_workers(tasks, workers, record, on_progress, finish)
    else:
        results = finish([_flight_task(dataclasses.replace(t, sink=on_progress)) for t in tasks],
                         lambda fn, more: [fn(dataclasses.replace(x, sink=on_progress)) for x in more])
    for r in results:  # replay in candidate order: the recording does not depend on the workers
        shown.replay(r.index, r.events)
    good = [r for r in results if r.ok]
    if not good:  # every candidate failed: the first one's error, with its type (exit code)
        first = next((r for r in results if r.exception is not None), results[0])
        raise first.exception or InfeasibleScenarioError(first.error)
    best = max(good, key=lambda r: (r.sbar_bps_hz, -r.index))
    report = check(scenario, best.q, best.p, tol=settings.check_tol)
    require_feasible(report, "joint")
    stages.update(best.stages)
    dropped = sum(bool(r.pruned) for r in results)
    stages["candidates"] = StageReport("candidates", f"best {best.index + 1} of {len(results)}"
                                       + (f", {dropped} not finished (candidate_prune)" if dropped else ""),
                                       time.perf_counter() - t0, [], CandidatesInfo(
        workers=workers,
        chosen=best.index + 1,
        table=[CandidateRow(candidate=r.index + 1, label=r.label, on=list(cands[r.index].on_pattern),
                            hover_sum_rate_bps_hz=cands[r.index].sum_rate_bps_hz, ok=r.ok, error=r.error,
                            m=r.m, sbar_bps_hz=r.sbar_bps_hz if r.ok else None, refined=r.refined,
                            solver_failed=r.exception is not None
                            and not isinstance(r.exception, InfeasibleScenarioError),
                            flight_sbar_bps_hz=r.flight_sbar if np.isfinite(r.flight_sbar) else None,
                            assembled_sbar_bps_hz=r.assembled_sbar if np.isfinite(r.assembled_sbar) else None,
                            pruned=r.pruned, times_s=dict(r.times_s))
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
