"""Solving for an objective other than the seed's sum (model §10): the ``objective`` stage.

The method, for ``weighted``, ``max-min``, ``proportional`` and any objective with minimum rates:

1. the scheme asked for (``joint`` by default) solves the seed's sum-rate problem: hover points,
   fewest slots and flight phase give a feasible trajectory close to the BSs;
2. on the half horizon 1..ceil(N/2) (Lemma 1 as a restriction: the mirror image of a feasible half
   is feasible and has the same average rates, model §10) or on the whole horizon when V_A != V_D,
   and, where Lemma 1 is not proved for the objective (max-min, proportional, minimum rates) and
   N <= ``objective_whole_max_slots``, on the whole horizon too, each from the sum-rate start (the
   better answer is kept): an SCA on the objective's cone form (:class:`tpc.conic.subproblem.ObjectiveForm`), each step preceded
   by the time-sharing power pass (:func:`tpc.algorithms.share.share_power`), which is what lets
   slots serve different UAVs;
3. with minimum rates, a first phase maximises min_k R_bar_k / r_k to convergence (the main phase
   then keeps them as constraints) and, as a second run from the same start (setting
   ``objective_met_start``), only until every rate is met, so the main phase starts nearer the
   start's own allocation; for sum and weighted sum, a third run (setting
   ``objective_penalty_start``) first maximises the objective minus a penalty on the total
   shortfall (soft minimum rates), moving from the start without equalising the UAVs, and goes on
   as above from where it ends; the best answer is kept. For proportional fairness from a start where
   some UAV is silent, a first max-min phase makes every average rate positive;
4. under max-min (setting ``objective_tdma_start``) steps 2-3 run a second time from orthogonal
   TDMA's time split on the seed's method's trajectory (:func:`tpc.schemes.pipeline.solve` passes
   it in ``extra_starts``), and the better answer is kept: the sum-rate answer may leave a UAV the
   sum silences far from its BS, a local optimum max-min's SCA does not leave;
5. the runs of steps 2-4 (each start on each horizon) are independent and run in local worker
   processes (setting ``objective_workers``; results and events as with one); under max-min on
   one horizon the TDMA start's whole branch runs in a worker from the beginning, beside the
   scheme's solve (:func:`solve_objective_beside`, called by :func:`tpc.schemes.pipeline.solve`);
6. under max-min without minimum rates (setting ``objective_jump``, 0.02 by default) one more run
   from the best answer: a soft sum-rate phase towards targets a little above its bottleneck, then
   max-min again, kept when higher (:mod:`tpc.schemes.objective_jump`);
7. the result is assembled (mirrored), checked exactly, and its objective and minimum rates are
   evaluated exactly by :func:`tpc.model.checker.evaluate_objective`. When no point meeting the minimum
   rates is found, :class:`tpc.core.errors.SolverError` says which UAV is short and by how much (exit 4,
   nothing written); it is not a proof that none exists.

Every iterate passes the exact checker, and the exact objective never decreases (both the power
pass and the SCA step keep a point only if it gains).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable

import numpy as np

from tpc.algorithms.assembly import mirror_half
from tpc.algorithms.sca import StopWhen, block_average_rates, block_objective, rate_sca
from tpc.schemes.flight import flight_sca
from tpc.model.block import Block
from tpc.model.checker import check, evaluate_objective, require_feasible
from tpc.core.errors import SolverError
from tpc.schemes.joint_candidate import half_horizon_weights
from tpc.schemes.objective_jump import jump
from tpc.model.objective import Objective
from tpc.model.observe import Fanout, Observer
from tpc.core.records import LoopResult, ObjectiveInfo, StageReport
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings
from tpc.model.solution import Solution
from tpc.run.cores import usable_cores
from tpc.run.pool import LocalPool
from tpc.run.worker_events import LiveReplay, worker_observers

#: Proportional fairness starts with a max-min phase when some UAV's average rate is below this
#: share of the largest (ln R_bar of a nearly silent UAV makes the first steps ill-conditioned).
PROPORTIONAL_START = 1e-2


def _blocks(scenario: Scenario, objective: Objective, settings: Settings) -> list[tuple[str, Block]]:
    """The horizons the stage solves ``objective`` on, labelled ``half`` / ``whole``.

    The half horizon (Lemma 1 as a restriction) when V_A = V_D; the whole horizon when V_A != V_D;
    both when V_A = V_D, Lemma 1 is not proved for ``objective`` (max-min, proportional, any
    minimum rates: a symmetric trajectory may lose, model §10) and N <=
    ``settings.objective_whole_max_slots``, the better one kept.
    """
    start = scenario.uav_start_m.T.copy()
    whole = ("whole", Block(scenario=scenario, M=scenario.slots, left=start, right=start, objective=objective))
    if not scenario.symmetric:
        return [whole]
    half = ("half", Block(scenario=scenario, M=scenario.half_slots, left=start, right=None,
                          weights=half_horizon_weights(scenario), objective=objective))
    if objective.symmetric_optimum_proved or scenario.slots > settings.objective_whole_max_slots:
        return [half]
    return [half, whole]


def full_horizon(scenario: Scenario, start_q: np.ndarray, label: str, q_b: np.ndarray,
          p_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The full horizon [3, K, N+2] / [K, N+2] from the block's slots (mirrored for ``half``; else
    slots 0 and N+1 from the start's ``start_q``)."""
    if label == "half":
        return mirror_half(scenario, q_b, p_b)
    q, p = start_q.copy(), np.zeros(start_q.shape[1:])
    q[:, :, 1:scenario.slots + 1], p[:, 1:scenario.slots + 1] = q_b, p_b
    return q, p


def group_steps_apply(objective: Objective, settings: Settings) -> bool:
    """Whether the stage's loop for ``objective`` runs in the flight mode the settings choose
    (:func:`tpc.schemes.flight.flight_sca`: the parallel mode's group steps from ``parallel_min_k``
    UAVs on): with the setting ``objective_group_steps`` (off by default), for ``weighted`` and
    ``proportional`` without minimum rates. Every other phase (max-min,
    the minimum-rate phases, any objective with minimum rates) takes whole-block steps
    (:func:`tpc.algorithms.sca.rate_sca`): under max-min a group that cannot lift the bottleneck
    UAV's rate has a degenerate step and the joint step fails, and with minimum rates the linearised
    group step overestimates the held UAVs' rates, so joint points that miss a rate are refused
    (model §10)."""
    return (settings.objective_group_steps and objective.kind in ("weighted", "proportional")
            and objective.min_rates_bps_hz is None)


def run_phase(block: Block, q: np.ndarray, p: np.ndarray, settings: Settings, stage: str,
           observer: Observer, stop_when: StopWhen | None = None) -> LoopResult:
    """One phase's SCA loop on ``block`` (:func:`group_steps_apply`; the segment mode solves whole
    blocks here)."""
    loop = flight_sca if group_steps_apply(block.objective, settings) else rate_sca
    return loop(block, q, p, settings, stage=stage, tol=settings.sca_tol, max_iter=settings.sca_max_iter,
                observer=observer, power_pass=True, patience=settings.objective_patience, stop_when=stop_when)


def _rates_unmet(block: Block, q: np.ndarray, p: np.ndarray) -> bool:
    """True when the block's objective has minimum rates that (q, p) does not meet (phase 1 runs)."""
    return block.objective.min_rates_bps_hz is not None and not np.isfinite(block_objective(block, q, p))


def _solve_block(block: Block, q: np.ndarray, p: np.ndarray, settings: Settings, observer: Observer,
                 prefix: str, until_met: bool = False,
                 penalty: float | None = None) -> tuple[np.ndarray, np.ndarray, list[LoopResult], list[str]]:
    """Steps 3 and 2 of the module docstring on one block from its slots of the sum-rate start:
    the final (q [3,K,M], p [K,M]), the loops run and their phase names. ``until_met``: phase 1
    ends at its first point that meets every minimum rate (setting ``objective_met_start``).
    ``penalty``: first a phase on the objective with soft minimum rates at that cost per bit/s/Hz
    of shortfall (setting ``objective_penalty_start``)."""
    objective = block.objective
    r = objective.min_rates(block.scenario.K)
    loops: list[LoopResult] = []
    phases: list[str] = []
    if penalty is not None and _rates_unmet(block, q, p):
        bp = dataclasses.replace(block, objective=dataclasses.replace(objective, penalty=penalty))
        res = run_phase(bp, q, p, settings, prefix + "/penalty", observer)
        loops.append(res)
        phases.append("penalty")
        q, p = res.q, res.p
    if _rates_unmet(block, q, p):
        # phase 1: max-min of R_bar_k / r_k (UAVs without a minimum weighted by a small share)
        w1 = np.where(r > 0, r, 1e-3 * float(r.max()))
        b1 = dataclasses.replace(block, objective=Objective("max-min", weights=tuple(w1)))
        met = StopWhen(lambda qn, pn: not _rates_unmet(block, qn, pn), "every minimum rate met") if until_met else None
        res = run_phase(b1, q, p, settings, prefix + "/min-rates", observer, stop_when=met)
        loops.append(res)
        phases.append("min-rates")
        q, p = res.q, res.p
    avg = block_average_rates(block, q, p)
    if objective.kind == "proportional" and np.min(avg) < PROPORTIONAL_START * np.max(avg):
        b0 = dataclasses.replace(block, objective=Objective("max-min", weights=objective.weights,
                                                            min_rates_bps_hz=objective.min_rates_bps_hz))
        if np.isfinite(block_objective(b0, q, p)):
            res = run_phase(b0, q, p, settings, prefix + "/max-min", observer)
            loops.append(res)
            phases.append("max-min")
            q, p = res.q, res.p
    if np.isfinite(block_objective(block, q, p)):
        res = run_phase(block, q, p, settings, prefix, observer)
        loops.append(res)
        phases.append(objective.kind)
        q, p = res.q, res.p
    return q, p, loops, phases


@dataclasses.dataclass(frozen=True)
class RunTask:
    """One run of the stage (one start on one horizon), as a worker process receives it: the
    block, its slots of the start (q [3,K,M], p [K,M]), the stage-name prefix of its loops,
    whether its minimum-rate phase stops once they are met, and the penalty of its first phase
    (None: no such phase)."""

    index: int
    block: Block
    q: np.ndarray
    p: np.ndarray
    settings: Settings
    prefix: str
    record: bool
    sink: Any = None
    until_met: bool = False
    penalty: float | None = None


@dataclasses.dataclass
class RunResult:
    """What one run gives back: the block's final (q, p), its loops and phase names, and (from a
    worker) its observer events, to be replayed in run order."""

    q: np.ndarray
    p: np.ndarray
    loops: list[LoopResult]
    phases: list[str]
    events: list = dataclasses.field(default_factory=list)


def _run_task(task: RunTask) -> RunResult:
    """A run in a worker process: its events recorded (``task.record``) and forwarded live."""
    rec, obs = worker_observers(task.index, task.record, task.sink)
    q, p, loops, phases = _solve_block(task.block, task.q, task.p, task.settings, obs, task.prefix, task.until_met,
                                       task.penalty)
    return RunResult(q, p, loops, phases, getattr(rec, "events", []))


def run_workers(settings: Settings, n: int) -> int:
    """Worker processes for ``n`` runs of the stage: ``objective_workers``, or for 0 (auto) twice
    the usable cores (:func:`tpc.run.cores.usable_cores`), at most ``n``; 1 runs them here."""
    w = settings.objective_workers or 2 * usable_cores()
    return max(1, min(w, n))


def _run_all(tasks: list[RunTask], settings: Settings, observer: Observer) -> list[RunResult]:
    """Every run, in task order: in this process (one worker), or in local worker processes
    (:class:`tpc.run.pool.LocalPool`) with their events replayed to ``observer`` in task order
    (those already shown live are not shown again), so the recording and the results do not
    depend on the worker count."""
    workers = run_workers(settings, len(tasks))
    if workers == 1:
        return [RunResult(*_solve_block(t.block, t.q, t.p, t.settings, observer, t.prefix, t.until_met, t.penalty))
                for t in tasks]
    shown = LiveReplay(observer, len(tasks))
    on_progress = shown.on_progress
    record = tasks[0].record
    with LocalPool(workers, record=record, preload=("tpc.schemes.objective_stage",),
                   progress=on_progress is not None) as pool:
        results = pool.map(_run_task, tasks, on_progress=on_progress)
    for i, r in enumerate(results):
        shown.replay(i, r.events)
    return results


@dataclasses.dataclass(frozen=True)
class _Run:
    """One run's place in the stage: its start's name, the start (q [3,K,N+2], whose slots 0 and
    N+1 anchor a whole-horizon run), its horizon's label, whether that is the first horizon, and
    the task that solves it."""

    name: str
    start_q: np.ndarray
    label: str
    first: bool
    task: RunTask


def _plan(blocks: list[tuple[str, Block]], settings: Settings, starts: dict[str, Any], record: bool,
          first_index: int = 0) -> list[_Run]:
    """The runs of the stage from ``starts`` (name -> an object with q [3,K,N+2] and p [K,N+2]),
    in the stage's order: each start on each horizon, with minimum rates a start whose slots miss
    them also with its minimum-rate phase stopped once they are met (``objective_met_start``) and,
    under sum or weighted sum, with a first phase on the penalised objective
    (``objective_penalty_start``)."""
    runs: list[_Run] = []
    for name, st in starts.items():
        for label, block in blocks:
            sl = slice(1, block.M + 1)
            q0, p0 = st.q[:, :, sl].copy(), st.p[:, sl].copy()
            # the sum start's half (or only) horizon keeps the stage names "objective", "objective/max-min", ...
            first = label == blocks[0][0]
            variants = [(name, False, None)]
            unmet = _rates_unmet(block, q0, p0)
            if settings.objective_met_start and unmet:
                variants.append(("met" if name == "sum" else f"{name}-met", True, None))
            if settings.objective_penalty_start > 0 and unmet and block.objective.separable:
                variants.append(("penalty" if name == "sum" else f"{name}-penalty", False,
                                 settings.objective_penalty_start))
            for run_name, until_met, penalty in variants:
                prefix = ("objective" if run_name == "sum" else f"objective/{run_name}") + ("" if first else "/" + label)
                task = RunTask(first_index + len(runs), block, q0, p0, settings, prefix, record, until_met=until_met,
                               penalty=penalty)
                runs.append(_Run(run_name, st.q, label, first, task))
    return runs


def _select(scenario: Scenario, settings: Settings, objective: Objective, start: Solution,
            blocks: list[tuple[str, Block]], runs: list[_Run], results: list[RunResult], t0: float) -> Solution:
    """The best run's answer (steps 5-6 of the module docstring), as :func:`solve_objective` returns it."""
    loops: list[LoopResult] = []
    phases: list[str] = []
    best = None
    finals: dict[str, float] = {}
    for run, done in zip(runs, results):
        name, label, first = run.name, run.label, run.first
        loops += done.loops
        tag = "" if name == "sum" else f"{name}:"
        phases += [tag + (n if first else f"{label}:{n}") for n in done.phases]
        q_full, p_full = full_horizon(scenario, run.start_q, label, done.q, done.p)
        report = check(scenario, q_full, p_full, tol=settings.check_tol)
        require_feasible(report, "objective")
        value = evaluate_objective(report, objective)
        finals[name] = max(finals.get(name, -float("inf")), value.value)
        key = (value.rates_met, value.value if value.rates_met else -float(value.shortfall_bps_hz.sum()))
        if best is None or key > best[0]:
            best = (key, label, name, q_full, p_full, report, value)
    _, label, kept_start, q_full, p_full, report, value = best
    if not value.rates_met:
        raise SolverError(f"objective: no trajectory meeting the minimum rates was found (not a proof that none "
                          f"exists): {value.shortfall_text()}; lower objective.min_rates_bps_hz")
    stages = dict(start.stages)
    stages["objective"] = StageReport("objective", ",".join(lp.outcome.value for lp in loops) or "skipped",
                                      time.perf_counter() - t0, loops,
                                      ObjectiveInfo(objective=objective.name, phases=phases,
                                                    start_value=evaluate_objective(start.check, objective).value,
                                                    value=value.value, horizons=[lb for lb, _ in blocks],
                                                    kept=label, start=kept_start,
                                                    start_values=finals if len(finals) > 1 else {}))
    return dataclasses.replace(start, q=q_full, p=p_full, check=report, stages=stages, objective=objective,
                               wall_time_s=None if start.wall_time_s is None
                               else start.wall_time_s + time.perf_counter() - t0)


def solve_objective(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective,
                    start: Solution, extra_starts: dict[str, Solution] | None = None) -> Solution:
    """The ``objective`` stage (module docstring) from the sum-rate solution ``start`` and, when
    given, from each of ``extra_starts`` (name -> a checked feasible start, e.g. ``tdma``: setting
    ``objective_tdma_start``), keeping the best answer (ties: the sum-rate start's). With minimum
    rates a start whose slots miss them is also run with its minimum-rate phase stopped once
    they are met (setting ``objective_met_start``; the run is named ``met``, or ``tdma-met``) and,
    under sum or weighted sum, with a first phase penalising the shortfall (setting
    ``objective_penalty_start``; the run is named ``penalty``).

    Returns
    -------
    Solution
        ``start``'s stages plus ``objective``; q, p checked feasible; ``objective`` set.

    Raises
    ------
    SolverError
        When no point meeting the minimum rates was found (which UAV, how far short).
    """
    t0 = time.perf_counter()
    objective.check_size(scenario.K)
    blocks = _blocks(scenario, objective, settings)
    runs = _plan(blocks, settings, {"sum": start, **(extra_starts or {})}, type(observer) is not Observer)
    results = _run_all([r.task for r in runs], settings, observer)
    return jump(scenario, settings, observer, objective, blocks,
                _select(scenario, settings, objective, start, blocks, runs, results, t0))


# ---- the second start beside the first (one horizon, several workers) --------------------------------


def beside_applies(scenario: Scenario, settings: Settings, objective: Objective) -> bool:
    """Whether :func:`solve_objective_beside` runs this stage: max-min without minimum rates and
    with its TDMA start (``objective_tdma_start``) on one horizon, with more than one worker for
    its runs (``objective_workers``), and a flight mode that solves in one process (the whole-block
    SCA: not "segments", and "auto" below ``parallel_min_k`` UAVs; in a worker the parallel modes
    would run their groups one after the other). The TDMA start's whole branch (the seed's
    method's solve, the split, its run) needs nothing of the scheme's own solve, so it can run
    beside it from the start."""
    one_process = settings.flight_mode == "whole" or (settings.flight_mode == "auto"
                                                      and scenario.K < settings.parallel_min_k)
    return (objective.kind == "max-min" and objective.min_rates_bps_hz is None and settings.objective_tdma_start
            and one_process and len(_blocks(scenario, objective, settings)) == 1 and run_workers(settings, 2) > 1)


@dataclasses.dataclass(frozen=True)
class BesideTask:
    """The TDMA start's branch as its worker process receives it: ``tdma_start(scenario,
    settings, observer, objective)`` (a module-level function) gives that start, an object with
    q [3,K,N+2], p [K,N+2] and check, or None when there is none."""

    scenario: Scenario
    settings: Settings
    objective: Objective
    tdma_start: Any
    record: bool


@dataclasses.dataclass
class BesideResult:
    """What the branch gives back: its start's events (the seed's method's solve), the start
    (None when there is none) and its run's result, with its events."""

    start_events: list
    start: Any
    results: list[RunResult]


#: Live indices of :func:`solve_objective_beside`'s events: the branch's start, this process's
#: run from the scheme's answer, the branch's run (the order they are replayed in).
_BRANCH_START, _MINE, _BRANCH_RUN = 0, 1, 2


def _beside_task(task: BesideTask) -> BesideResult:
    """The TDMA start's branch in its worker: the start, then its run, each with its events
    recorded and forwarded live."""
    rec, obs = worker_observers(_BRANCH_START, task.record, None)
    st = task.tdma_start(task.scenario, task.settings, obs, task.objective)
    events = getattr(rec, "events", [])
    if st is None:
        return BesideResult(events, None, [])
    blocks = _blocks(task.scenario, task.objective, task.settings)
    (run,) = _plan(blocks, task.settings, {"tdma": st}, task.record, _BRANCH_RUN)
    return BesideResult(events, st, [_run_task(run.task)])


class _Drain(Observer):
    """Calls ``drain`` (the branch's progress so far, :meth:`tpc.run.pool.LocalPool.poll`) on every
    event it is given; put before the real observer in a :class:`tpc.model.observe.Fanout`, the
    branch's lines come among this process's as they happen, and its pipe never fills while this
    process solves."""

    shows_live = True

    def __init__(self, drain) -> None:
        self.drain = drain

    def stage_started(self, stage, info):
        self.drain()

    def iteration(self, stage, record, q, p):
        self.drain()

    def stage_finished(self, stage, outcome, info):
        self.drain()


def solve_objective_beside(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective,
                           solve_start: Callable[[Observer], Solution], tdma_start) -> Solution:
    """The scheme's solve ``solve_start(observer)`` followed by :func:`solve_objective` from it and
    from the TDMA start (``tdma_start``, :class:`BesideTask`), with that start's whole branch in a
    worker process from the beginning, beside the scheme's solve and its run in this process
    (when :func:`beside_applies`; the scheme's own workers run as always). The same runs, results
    and events in the same order as the sequence: the branch's events are replayed after the
    scheme's solve (those shown live are not shown again), and the results are taken in run order.
    (The scheme's answer's wall time and its stages are this process's; the stage's wall runs from
    the end of the scheme's solve.)"""
    objective.check_size(scenario.K)
    record = type(observer) is not Observer
    blocks = _blocks(scenario, objective, settings)
    shown = LiveReplay(observer, 3)
    live = shown.on_progress
    with LocalPool(1, record=record, preload=("tpc.schemes.objective_stage", "tpc.schemes.pipeline"),
                   progress=live is not None) as pool:
        def drain() -> None:
            pool.poll(live)

        def sink(item) -> None:  # this process's run: the branch's lines first, then its own
            drain()
            live(item)

        pool.submit(_beside_task, [BesideTask(scenario, settings, objective, tdma_start, record)])
        start = solve_start(Fanout(_Drain(drain), observer) if live is not None else observer)
        t0 = time.perf_counter()
        (mine,) = _plan(blocks, settings, {"sum": start}, record, _MINE)
        result = _run_task(dataclasses.replace(mine.task, sink=sink if live is not None else None))
        (branch,) = pool.collect(live)
    shown.replay(_BRANCH_START, branch.start_events)
    shown.replay(_MINE, result.events)
    runs, results = [mine], [result]
    if branch.start is not None:
        (theirs,) = _plan(blocks, settings, {"tdma": branch.start}, record, _BRANCH_RUN)
        shown.replay(_BRANCH_RUN, branch.results[0].events)
        runs.append(theirs)
        results += branch.results
    return jump(scenario, settings, observer, objective, blocks,
                _select(scenario, settings, objective, start, blocks, runs, results, t0))


__all__ = ["BesideResult", "BesideTask", "beside_applies", "full_horizon", "group_steps_apply", "run_phase",
           "solve_objective", "solve_objective_beside"]
