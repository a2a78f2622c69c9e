"""Parallel flight SCA across UAVs (issue 16; model §6c): a Jacobi step over groups of UAVs with a
monotone acceptance rule.

One iteration, from a feasible iterate (q, p):

1. the power pass (:func:`tpc.algorithms.power.allocate_power`) at the current positions, as in
   every flight step of the default scheme: the expansion point (q, p_bar);
2. for each group G of UAVs (:func:`uav_groups`), the SCA step of problem (18) in G's positions
   and amplitudes alone, the other UAVs held at the expansion point
   (:func:`tpc.conic.step_solver.solve_rate_step` with ``moving_uavs``). The groups' steps are independent
   convex problems given the expansion point, solved in parallel worker processes or on a dask
   cluster (:class:`tpc.run.pool.TaskRunner`); a separation pair across two groups is split in
   halves, so all the groups' steps taken at once still satisfy the linearised (3). With
   ``parallel_group_step = "linearised"`` the rate of every BS outside the group enters by the
   tangent of its logarithm (model §6c): g M instead of K M exponential cones, still concave and
   first-order tight, but no longer a minoriser;
3. the joint point, every group moved at once, is the direction D; along it, positions
   q + g D_q and amplitudes a + g D_a for g = 1, 1/2, 1/4 (``JACOBI_STEPS``), the first that
   passes the exact checker and raises the true objective is kept. Each group's surrogate is a
   concave minoriser of the true objective in that group's variables, tight at the expansion
   point with the same gradient, so D is an ascent direction (model §6c) and a short enough step
   always gains (concavity and the gradient match are all this needs, so it holds for the
   linearised step too);
4. if no step length gains, the best single group's move alone is kept if it gains: for the
   surrogate step it is one minorise-maximise step in that group's variables (the other groups
   fixed), so it never loses; failing that, the power-pass point.

So every iterate passes the exact checker and the true objective never decreases, exactly. The
loop stops when an iteration changes the true objective by at most ``tol`` (relative). With
``settings.parallel_switch`` > 0, once an iteration changes it by at most that much, the rest of the
loop is the whole-flight SCA (:func:`tpc.algorithms.sca.rate_sca`) from the current iterate: the
cheap Jacobi steps take the large early gains, the centralised steps the coordinated tail.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.algorithms.loop import Point, Step, Stop, holds, iterate
from tpc.algorithms.power import allocate_power, polish_power
from tpc.algorithms.sca import (EXTRAPOLATION_MAX, StopWhen, block_objective, block_power_pass,
                                block_worst_residual, extrapolate, finish_loop, min_sep, rate_sca)
from tpc.model.block import Block
from tpc.model.observe import Observer, StageStart
from tpc.run.pool import TaskRunner
from tpc.core.records import IterationRecord, LoopOutcome, LoopResult, Retry
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings
from tpc.algorithms.pairs import largest_moves, working_rows
from tpc.conic.step_solver import FAST_ATTEMPT, SOLVE_ATTEMPTS, solve_working_set
from tpc.conic.subproblem import describe_rate_step, regroup

#: Step lengths tried along the joint step, in order (step 3 of the module doc).
JACOBI_STEPS = (1.0, 0.5, 0.25)

#: The solve attempts of a group step: the first three interior-point ones. A group with no answer
#: sits the iteration out (its UAVs stay at the expansion point, so the joint direction is zero
#: there and the acceptance rule is unchanged); SCS on one K = 32 group program ran for more than
#: 10 minutes (2026-12-15, bench_scale k32_groups, seen in gdb under scs_solve). Only when no group
#: is solved are the groups retried with the rest (GROUP_FALLBACK), as every other step would be.
GROUP_ATTEMPTS = ("clarabel", "clarabel-unequilibrated", "clarabel-relaxed")
GROUP_FALLBACK = tuple(a for a in SOLVE_ATTEMPTS if a not in GROUP_ATTEMPTS)


def group_attempts(settings: Settings) -> tuple[str, ...]:
    """The attempts of a group step: with ``parallel_fast_solve`` on the direct Clarabel backend,
    first Clarabel without iterative refinement and at tolerance max(1e-5, solver_tol)
    (:data:`tpc.conic.step_solver.FAST_ATTEMPT`), then :data:`GROUP_ATTEMPTS`. A direction needs no 1e-8
    solve: whatever a group returns, the joint point is kept only if it passes the exact checker
    and gains true objective (module doc). Not on the CVXPY backend: its program (the held
    variables pinned by equalities) ended in a Clarabel solver error without refinement at 1e-6 on
    the K = 4 flight block of the tests, so the attempt would only cost time there."""
    fast = settings.parallel_fast_solve and settings.backend == "clarabel"
    return ((FAST_ATTEMPT,) if fast else ()) + GROUP_ATTEMPTS


def uav_groups(scenario: Scenario, n_groups: int) -> list[np.ndarray]:
    """A partition of the K UAVs into ``n_groups`` groups of near-equal size (0 or >= K: one UAV
    per group), by recursive median bisection of the UAVs' (start x, start y, BS x, BS y) along
    the coordinate of widest spread, so UAVs that fly and transmit near each other, whose coupling
    through interference and separation is strongest, share a group. Deterministic; each group
    sorted, groups ordered by their first UAV."""
    K = scenario.K
    n = K if n_groups <= 0 or n_groups >= K else n_groups
    pts = np.column_stack([scenario.uav_start_m[:, :2], scenario.bs_m[:, :2]])  # [K, 4]

    def bisect(idx: np.ndarray, parts: int) -> list[np.ndarray]:
        if parts == 1:
            return [np.sort(idx)]
        spread = np.ptp(pts[idx], axis=0)
        axis = int(np.argmax(spread))
        order = idx[np.argsort(pts[idx, axis], kind="stable")]
        left = parts // 2
        cut = int(round(idx.size * left / parts))
        return bisect(order[:cut], left) + bisect(order[cut:], parts - left)

    groups = bisect(np.arange(K), n)
    return sorted(groups, key=lambda g: int(g[0]))


@dataclasses.dataclass
class GroupStep:
    """What one group's step returned (picklable: it crosses process boundaries)."""

    group: np.ndarray  # [G] UAV indices
    q: np.ndarray | None  # [3, G, M] the group's new positions, None without a solution
    p: np.ndarray | None  # [G, M]
    status: str
    solve_time_s: float
    compile_time_s: float
    solver_iterations: int | None
    wall_time_s: float
    retries: list[Retry] = dataclasses.field(default_factory=list)  # failed attempts before the used one
    rounds: int = 1  # solves of the working-set loop (group_step)
    separation_rows: int | None = None  # separation rows of the last solve


@dataclasses.dataclass(frozen=True)
class GroupTask:
    """The groups' steps one worker task computes (picklable: it crosses process boundaries)."""

    block: Block
    q_bar: np.ndarray  # [3, K, M] the expansion point's positions
    p_bar: np.ndarray  # [K, M] and powers
    settings: Settings
    groups: tuple[np.ndarray, ...]  # each [G] UAV indices
    attempts: tuple[str, ...]  # tpc.conic.step_solver attempt names, in order
    rows: np.ndarray | None  # the working set of separation rows, None: every row


def group_step(task: GroupTask) -> GroupStep:
    """One group's SCA step at the expansion point (module doc, step 2; ``task`` holds one group),
    on a working set of its separation rows when ``task.rows`` is given
    (:func:`tpc.algorithms.pairs.working_rows`, :func:`tpc.conic.step_solver.solve_working_set`: the result is
    the step with every row)."""
    (group,) = task.groups
    return _group_step(task.block, task.q_bar, task.p_bar, task.settings, group, task.attempts, task.rows, None)[0]


def group_steps(task: GroupTask) -> list[GroupStep]:
    """Several groups' steps (:func:`group_step`) in one task: their description is computed once
    and re-grouped (:func:`tpc.conic.subproblem.regroup`, the same description)."""
    out, base = [], None
    for g in task.groups:
        step, base = _group_step(task.block, task.q_bar, task.p_bar, task.settings, g, task.attempts, task.rows,
                                 base)
        out.append(step)
    return out


def _group_step(block: Block, q_bar: np.ndarray, p_bar: np.ndarray, settings: Settings, group: np.ndarray,
                attempts: tuple[str, ...], rows: np.ndarray | None, base):
    """:func:`group_step`, its description re-grouped from ``base`` (a group step's description at
    the same point) when given; returns the step and a description to re-group from."""
    t0 = time.perf_counter()
    moving = np.zeros(block.scenario.K, dtype=bool)
    moving[group] = True
    # the user setting parallel_group_step = "linearised" is the descriptions' linearised_others switch
    linearised_others = (settings.parallel_group_step == "linearised" and settings.backend == "clarabel"
                         and "scs" not in attempts and not moving.all())

    def describe(r):
        nonlocal base
        if base is not None and not moving.all():
            return regroup(base, moving, separation_rows=r, linearised_others=linearised_others)
        desc = describe_rate_step(block, q_bar, p_bar, settings, moving_uavs=moving, separation_rows=r,
                                  linearised_others=linearised_others)
        base = desc if desc.moving_uavs is not None else None
        return desc

    step, rounds, n_rows = solve_working_set(describe, rows, attempts)
    info = step.info
    q = None if step.q is None else step.q[:, group, :]
    p = None if step.p is None else step.p[group, :]
    return GroupStep(group, q, p, info.status, info.solve_time_s, info.compile_time_s, info.solver_iterations,
                     time.perf_counter() - t0, [dataclasses.replace(r, group=str(group.tolist())) for r in info.retries],
                     rounds=rounds, separation_rows=n_rows), base


#: Groups per task of the parallel mode's map (:func:`group_steps`): each task describes its
#: groups' step once; about this many tasks per worker keep the workers evenly loaded.
TASKS_PER_WORKER = 4


def _runs(n: int, parts: int) -> list[tuple[int, int]]:
    """[(start, stop)]: 0..n in at most ``parts`` (at least 1) runs of consecutive items of
    near-equal length."""
    k = max(1, min(n, parts))
    cuts = np.linspace(0, n, k + 1).round().astype(int)
    return list(zip(cuts[:-1].tolist(), cuts[1:].tolist()))


def _map_groups(runner: TaskRunner, block: Block, q: np.ndarray, p: np.ndarray, settings: Settings,
                groups: list[np.ndarray], attempts: tuple[str, ...], rows: np.ndarray | None) -> list[GroupStep]:
    """Every group's step, in group order, in runs of consecutive groups per task."""
    chunks = runner.map(group_steps, [GroupTask(block, q, p, settings, tuple(groups[a:b]), attempts, rows)
                                      for a, b in _runs(len(groups), runner.workers * TASKS_PER_WORKER)])
    return [s for chunk in chunks for s in chunk]


def _runner(settings: Settings, recording: bool, n_groups: int) -> TaskRunner:
    """The groups' runner: at most one local worker per group (tpc.run.cores.capped_workers)."""
    return TaskRunner(settings.parallel_workers, settings.parallel_scheduler, setting="parallel_scheduler",
                      preload=("tpc.algorithms.jacobi",), recording=recording, tasks=n_groups)


@dataclasses.dataclass(frozen=True)
class PowerTask:
    """The power pass on one run of consecutive slots: q [3, K, T] m, p [K, T] W."""

    scenario: Scenario
    q: np.ndarray
    p: np.ndarray


def _power_task(task: PowerTask) -> np.ndarray:
    return allocate_power(task.scenario, task.q, task.p)


def _power_pass(runner: TaskRunner, scenario: Scenario, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The power pass (:func:`allocate_power`) with its slots split into one run of consecutive
    slots per worker: it separates over slots, and each slot's answer is computed alone (checked
    bit-identical to one call on every slot, tests/test_jacobi.py)."""
    runs = _runs(q.shape[2], runner.workers)
    if len(runs) < 2:
        return allocate_power(scenario, q, p)
    parts = runner.map(_power_task, [PowerTask(scenario, q[:, :, a:b], p[:, a:b]) for a, b in runs])
    return np.concatenate(parts, axis=1)


def _rows_note(steps: list[GroupStep], rows: np.ndarray | None) -> str:
    """The working sets of an iteration's group steps, for its record."""
    if rows is None:
        return ""
    counts = [s.separation_rows for s in steps if s.separation_rows is not None]
    again = sum(s.rounds > 1 for s in steps)
    return (f"; separation rows: {int(rows.sum())} of {rows.size} (pair, slot) in the working set, "
            f"{sum(counts)} built over the groups, {again} group(s) solved again")


def _moved(q, a, steps: list[GroupStep], only: int | None = None):
    """The joint displacement (D_q, D_a) of the groups' steps (only group ``only`` if given)."""
    dq, da = np.zeros_like(q), np.zeros_like(a)
    for i, s in enumerate(steps):
        if s.q is None or (only is not None and i != only):
            continue
        g = s.group
        dq[:, g, :] = s.q - q[:, g, :]
        da[g, :] = np.sqrt(np.clip(s.p, 0.0, None)) - a[g, :]
    return dq, da


def jacobi_sca(block: Block, q0: np.ndarray, p0: np.ndarray, settings: Settings, *, stage: str, tol: float,
               max_iter: int, observer: Observer, polish: bool = False, power_pass: bool = False,
               patience: int = 1, stop_when: StopWhen | None = None) -> LoopResult:
    """The parallel flight SCA (module doc) on ``block`` from a feasible (q0 [3, K, M], p0 [K, M]),
    over ``settings.uav_groups`` groups solved on ``settings.parallel_workers`` processes (or the
    dask cluster at ``settings.parallel_scheduler``). Every iterate is exactly feasible and the
    true objective never decreases; the result does not depend on where the groups ran."""
    sc = block.scenario
    q, p = q0.copy(), p0.copy()
    f = block_objective(block, q, p)
    groups = uav_groups(sc, settings.uav_groups)
    hist = [IterationRecord(0, f, None, None, min_sep(q), "initial", True, 0.0, 0.0, 0.0, None)]
    observer.stage_started(stage, StageStart(block.M, slot_weight=float(np.sum(block.w())), flight_mode="parallel",
                                             groups=len(groups)))
    observer.iteration(stage, hist[0], block.with_anchors(q), p)
    last_change = np.inf
    prev: tuple[np.ndarray, np.ndarray] | None = None
    beta = 1.0
    runner = _runner(settings, recording=type(observer) is not Observer, n_groups=len(groups))
    attempts = group_attempts(settings)
    plain = block.objective is None or block.objective.is_plain_sum
    met = False  # ended by stop_when
    reach = None  # [K, M] m: how far each UAV moved near each slot in the last group steps (working_rows)

    def step(it: int, cur: Point) -> Step:
        nonlocal last_change, prev, beta, reach, met
        q, p, f = cur.q, cur.p, cur.f
        t0 = time.perf_counter()
        q_it, p_it, f_it = q, p, f
        if settings.extrapolate and prev is not None:  # as rate_sca: a better feasible base point
            cand = extrapolate(block, q, p, prev, beta, False, False)
            f_cand = -np.inf if cand is None else block_objective(block, *cand)
            if f_cand > f:
                (q, p), f = cand, f_cand
                beta = min(2.0 * beta, EXTRAPOLATION_MAX)
            else:
                beta = 1.0
        p_exp = p
        if power_pass and plain:
            p_exp = _power_pass(runner, sc, q, p)
        elif power_pass:  # an objective's pass couples the slots (time sharing): one call
            p_exp = block_power_pass(block, q, p)
        elif polish and settings.power_polish_steps and last_change <= settings.power_polish_below:
            p_exp = polish_power(sc, q, p, settings.power_polish_steps)
        f_exp = block_objective(block, q, p_exp)
        if not f_exp >= f:  # (cannot happen: both passes only accept gains per slot)
            p_exp, f_exp = p, f
        rows = working_rows(block, q, settings, reach) if settings.parallel_working_set else None
        steps = _map_groups(runner, block, q, p_exp, settings, groups, attempts, rows)
        if not any(s.q is not None for s in steps):  # none solved: the fallback attempts (SCS)
            again = _map_groups(runner, block, q, p_exp, settings, groups, GROUP_FALLBACK, None)
            steps = [dataclasses.replace(b, retries=a.retries + b.retries, solve_time_s=a.solve_time_s + b.solve_time_s,
                                         wall_time_s=a.wall_time_s + b.wall_time_s) for a, b in zip(steps, again)]
        a = np.sqrt(np.clip(p_exp / sc.p_max_w, 0.0, 1.0)) * np.sqrt(sc.p_max_w)  # sqrt(W)
        q_new, p_new, f_new, taken, kept = q, p_exp, f_exp, None, "power pass only"
        solved = [s for s in steps if s.q is not None]
        if solved:
            dq, da = _moved(q, a, steps)
            reach = largest_moves(dq)
            for g in JACOBI_STEPS:
                qc, pc = q + g * dq, np.clip(a + g * da, 0.0, None) ** 2
                fc = block_objective(block, qc, pc)
                if fc > f_exp and holds(block_worst_residual(block, qc, pc), settings):
                    q_new, p_new, f_new, taken, kept = qc, pc, fc, g, f"joint step x {g:g}"
                    break
            if taken is None:  # the best single group's move (a minorise-maximise step)
                for i, s in enumerate(steps):
                    if s.q is None:
                        continue
                    dq1, da1 = _moved(q, a, steps, only=i)
                    qc, pc = q + dq1, (a + da1) ** 2
                    fc = block_objective(block, qc, pc)
                    if fc > f_new and holds(block_worst_residual(block, qc, pc), settings):
                        q_new, p_new, f_new, kept = qc, pc, fc, f"group {i + 1} alone"
        statuses = sorted({s.status for s in steps})
        rec = IterationRecord(
            iteration=it, true_objective=f_new, surrogate_objective=None, slack_m2=None,
            min_separation_m=min_sep(q_new), solver_status="parallel:" + ",".join(statuses), accepted=True,
            solve_time_s=float(sum(s.solve_time_s for s in steps)),
            compile_time_s=float(sum(s.compile_time_s for s in steps)), wall_time_s=time.perf_counter() - t0,
            solver_iterations=int(sum(s.solver_iterations or 0 for s in steps)), step_size=taken,
            retries=[r for s in steps for r in s.retries],
            groups=(f"iteration {it}: {len(groups)} groups of sizes {sorted({g.size for g in groups})} "
                    f"({runner.where}), {len(solved)}/{len(steps)} solved, kept {kept}"
                    + _rows_note(steps, rows)))
        change = abs(f_new - f_it) / max(abs(f_it), 1e-12)
        last_change = change
        prev = (q_it, p_it)
        failed = None if solved else Stop(LoopOutcome.SOLVER_FAILED,
                                          f"iteration {it}: no group step solved ({', '.join(statuses)})")
        if failed is None and stop_when is not None and stop_when.test(q_new, p_new):
            met = True
            failed = Stop(LoopOutcome.CONVERGED, f"iteration {it}: {stop_when.reason}")
        return Step(rec, Point(q_new, p_new, f_new), change=change, stop=failed)

    try:
        end, it, stop = iterate(block, Point(q, p, f), step, hist, stage=stage, observer=observer, tol=tol,
                                iterations=range(1, max_iter + 1),
                                hand_over=lambda it, change: change <= settings.parallel_switch and it < max_iter,
                                patience=patience)
        q, p, f = end.q, end.p, end.f
        if stop is None:  # the whole-flight SCA finishes (settings.parallel_switch)
            change = last_change
            finish = rate_sca(block, q, p, settings, stage=stage, tol=tol, max_iter=max_iter - it,
                              observer=Observer(), polish=polish, power_pass=power_pass, patience=patience,
                              stop_when=stop_when)
            for r in finish.history[1:]:  # renumbered after the Jacobi iterations, reported as they were
                rec = dataclasses.replace(r, iteration=it + r.iteration,
                                          groups=f"whole-flight step (parallel_switch: change {change:.2e})")
                hist.append(rec)
                observer.iteration(stage, rec, block.with_anchors(finish.q), finish.p)
            q, p = finish.q, finish.p
            f = block_objective(block, q, p)
            stop = Stop(finish.outcome, f"{finish.outcome.value} after {it} parallel iterations and "
                                        f"{finish.iterations} whole-flight steps ({finish.reason})")
            it += finish.iterations
            power_pass = False  # rate_sca ended with its own power pass
    finally:
        runner.close()
    return finish_loop(block, q, p, f, it, hist, stage, observer, stop.outcome, stop.reason, power_pass and not met)
