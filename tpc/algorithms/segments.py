"""Segment-by-segment flight SCA (issue 16; model §6b): block coordinate ascent over consecutive
segments of the flight's slots, each segment one SCA step of problem (18) on a :class:`Block`
whose anchors are the current iterate's neighbouring slots.

- A segment [a, b) of the block's free slots is a Block with left anchor q[a - 1] (the block's own
  left anchor for a = 0), right anchor q[b] (the block's own right anchor, or none, for b = M),
  and the block's weights on its slots. Its step is the power pass
  (:func:`tpc.algorithms.power.allocate_power`, as in the default scheme) and one surrogate step
  expanded at the current iterate; the result is kept only if it passes the exact checks on the
  segment and its transitions to both anchors and its TRUE objective is at least the power-pass
  point's (otherwise the power-pass point is kept, which is never below the iterate). Only the
  segment's slots change, the objective is a sum over slots, and constraints couple only a slot
  with its neighbours (speed) or the same slot (separation, altitude, power): so the whole
  trajectory stays exactly feasible and its objective never decreases.
- Schedules: ``"sweep"`` visits the segments forward and then backward (Gauss-Seidel);
  ``"red-black"`` solves the even segments, then the odd ones: segments of one colour share no
  slot and no constraint (their anchors are fixed slots of the other colour), so given the
  iterate they are exactly independent convex problems, solved in worker processes (or on a dask
  cluster) with the same result as one after the other. Successive sweeps shift the segment cuts
  by half a segment, so no slot stays an anchor for good.
- Pair pruning (:mod:`tpc.algorithms.pairs`, ``settings.prune_pairs``): a segment's separation
  rows only for the pairs that can come within d_min in that step.

Cost per sweep: segments of a fixed size, so linear in the number of slots.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.algorithms.loop import Point, Step, iterate
from tpc.algorithms.pairs import prune_pairs
from tpc.algorithms.power import allocate_power, polish_power
from tpc.algorithms.sca import block_objective, block_worst_residual, finish_loop, min_sep
from tpc.model.block import Block
from tpc.model.observe import Observer, StageStart
from tpc.run.pool import TaskRunner
from tpc.core.records import IterationRecord, LoopResult
from tpc.model.settings import Settings
from tpc.conic.step_solver import solve_rate_step


def segment_bounds(M: int, size: int, offset: int = 0) -> list[tuple[int, int]]:
    """Consecutive [a, b) covering 0..M: cuts at offset, offset + size, ... (offset 0: at size,
    2 size, ...); a first or last segment may be shorter."""
    first = offset if 0 < offset < M else size
    cuts = [0] + list(range(first, M, size)) + [M]
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def sub_block(block: Block, q: np.ndarray, a: int, b: int) -> Block:
    """The Block of free slots [a, b) of ``block`` with the iterate q [3, K, M] as anchors."""
    last = b == block.M
    return Block(scenario=block.scenario, M=b - a,
                 left=block.left if a == 0 else q[:, :, a - 1].copy(),
                 right=(block.right if last else q[:, :, b].copy()),
                 left_steps=block.left_steps if a == 0 else 1,
                 right_steps=block.right_steps if last else 1,
                 weights=block.w()[a:b].copy(), pairs=None)


@dataclasses.dataclass
class SegmentStep:
    """What one segment's step returned (picklable: it crosses process boundaries)."""

    a: int
    b: int
    q: np.ndarray  # [3, K, b - a]
    p: np.ndarray  # [K, b - a]
    before: float  # segment objective (weighted sum of S) at the iterate
    after: float  # at the returned point (>= before)
    status: str  # solver status, or "rejected_check" / "rejected_objective"
    step_kept: bool  # the surrogate step was kept (False: the power-pass point only)
    kept_pairs: int
    pairs_total: int
    solve_time_s: float
    compile_time_s: float
    solver_iterations: int | None
    wall_time_s: float


@dataclasses.dataclass(frozen=True)
class SegmentTask:
    """One segment's step as a worker task (picklable: it crosses process boundaries)."""

    sub: Block  # the segment's block (slots a..b-1 of the flight block, its anchors fixed)
    a: int
    b: int
    q: np.ndarray  # [3, K, b - a] the iterate's positions on the segment
    p: np.ndarray  # [K, b - a] and powers
    settings: Settings
    power_pass: bool  # the exact per-slot power pass before the step
    polish: bool  # the power polish before the step (when there is no power pass)


def segment_step(task: SegmentTask) -> SegmentStep:
    """One segment: power pass, one SCA step, exact check, monotone acceptance (module doc)."""
    sub, a, b, q_seg, p_seg, settings = task.sub, task.a, task.b, task.q, task.p, task.settings
    power_pass, polish_now = task.power_pass, task.polish
    t0 = time.perf_counter()
    sc = sub.scenario
    total = sc.K * (sc.K - 1) // 2
    if settings.prune_pairs:
        sub = dataclasses.replace(sub, pairs=prune_pairs(sub, settings))
    kept = total if sub.pairs is None else int(len(sub.pairs))
    f0 = block_objective(sub, q_seg, p_seg)
    p_exp = p_seg
    if power_pass:
        p_exp = allocate_power(sc, q_seg, p_seg)
    elif polish_now and settings.power_polish_steps:
        p_exp = polish_power(sc, q_seg, p_seg, settings.power_polish_steps)
    f_exp = block_objective(sub, q_seg, p_exp)
    if not f_exp >= f0:  # (cannot happen: both passes only accept gains per slot)
        p_exp, f_exp = p_seg, f0
    step = solve_rate_step(sub, q_seg, p_exp, settings)
    qn, pn, info = step.q, step.p, step.info
    status, kept_step = info.status, False
    q_out, p_out, f_out = q_seg, p_exp, f_exp
    if qn is not None:
        fn = block_objective(sub, qn, pn)
        if not block_worst_residual(sub, qn, pn) <= settings.check_tol:
            status = "rejected_check"
        elif not fn >= f_exp:
            status = "rejected_objective"
        else:
            q_out, p_out, f_out, kept_step = qn, pn, fn, True
    return SegmentStep(a, b, q_out, p_out, f0, f_out, status, kept_step, kept, total, info.solve_time_s,
                       info.compile_time_s, info.solver_iterations, time.perf_counter() - t0)


def _runner(settings: Settings, recording: bool, n_segments: int) -> TaskRunner:
    """Where the red-black schedule solves one colour's segments (serial for "sweep"); at most
    one local worker per segment (tpc.run.cores.capped_workers)."""
    if settings.segment_schedule != "red-black":
        return TaskRunner()
    return TaskRunner(settings.segment_workers, settings.segment_scheduler, setting="segment_scheduler",
                      preload=("tpc.algorithms.segments",), recording=recording, tasks=n_segments)


def _groups(bounds: list[tuple[int, int]], schedule: str) -> list[list[tuple[int, int]]]:
    if schedule == "red-black":
        return [g for g in (bounds[0::2], bounds[1::2]) if g]
    return [[s] for s in bounds + bounds[-2::-1]]  # forward, then backward


def segment_sca(block: Block, q0: np.ndarray, p0: np.ndarray, settings: Settings, *, stage: str, tol: float,
                max_iter: int, observer: Observer, polish: bool = False, power_pass: bool = False) -> LoopResult:
    """Block coordinate ascent over segments of ``settings.segment_slots`` slots (module doc) on
    ``block`` from a feasible (q0 [3, K, M], p0 [K, M]). One iteration = one sweep; stops when a
    sweep changes the true objective by at most ``tol`` (relative) or after ``max_iter`` sweeps.
    Every iterate is exactly feasible and the true objective never decreases."""
    q, p = q0.copy(), p0.copy()
    f = block_objective(block, q, p)
    size = settings.segment_slots
    hist = [IterationRecord(0, f, None, None, min_sep(q), "initial", True, 0.0, 0.0, 0.0, None)]
    observer.stage_started(stage, StageStart(block.M, slot_weight=float(np.sum(block.w())), flight_mode="segments",
                                             segment_slots=size, schedule=settings.segment_schedule))
    observer.iteration(stage, hist[0], block.with_anchors(q), p)
    last_change = np.inf
    runner = _runner(settings, recording=type(observer) is not Observer,
                     n_segments=max(len(segment_bounds(block.M, size, o)) for o in (0, size // 2)))
    active = np.ones(block.M, dtype=bool)  # slots whose segment step gained more than tol last sweep

    def sweep(it: int, cur: Point) -> Step:
        nonlocal last_change, active
        q, p, f = cur.q, cur.p, cur.f  # updated in place, segment by segment
        t0 = time.perf_counter()
        offset = (size // 2) if it % 2 == 0 else 0
        bounds = segment_bounds(block.M, size, offset)
        polish_now = polish and last_change <= settings.power_polish_below
        steps: list[SegmentStep] = []
        changed = np.zeros(block.M, dtype=bool)
        skipped = 0
        for group in _groups(bounds, settings.segment_schedule):
            todo = []
            for a, b in group:  # quiet: nothing in the segment or at its anchors moved the objective
                lo, hi = max(0, a - 1), min(block.M, b + 1)
                if not settings.segment_skip_quiet or active[lo:hi].any() or changed[lo:hi].any():
                    todo.append((a, b))
                else:
                    skipped += 1
            tasks = [SegmentTask(sub_block(block, q, a, b), a, b, q[:, :, a:b].copy(), p[:, a:b].copy(), settings,
                                 power_pass, polish_now) for a, b in todo]
            for r in runner.map(segment_step, tasks):
                q[:, :, r.a:r.b], p[:, r.a:r.b] = r.q, r.p
                steps.append(r)
                if r.after - r.before > tol * max(abs(r.before), 1e-12):
                    changed[r.a:r.b] = True
        active = changed
        fn = block_objective(block, q, p)
        statuses = sorted({r.status for r in steps})
        rec = IterationRecord(
            iteration=it, true_objective=fn, surrogate_objective=None, slack_m2=None,
            min_separation_m=min_sep(q), solver_status="segments:" + (",".join(statuses) or "all quiet"), accepted=True,
            solve_time_s=float(sum(r.solve_time_s for r in steps)),
            compile_time_s=float(sum(r.compile_time_s for r in steps)),
            wall_time_s=time.perf_counter() - t0,
            solver_iterations=int(sum(r.solver_iterations or 0 for r in steps)),
            kept_pairs=int(sum(r.kept_pairs for r in steps)),
            pairs_total=int(sum(r.pairs_total for r in steps)),
            segment_cuts=[int(a) for a, _ in bounds[1:]],
            segments=(f"sweep {it}: {settings.segment_schedule}, {len(bounds)} segments of <= {size} slots, "
                      f"cuts {[a for a, _ in bounds[1:]]}, {sum(r.step_kept for r in steps)}/{len(steps)} "
                      f"steps kept, {skipped} quiet segments skipped ({runner.where})"))
        change = abs(fn - f) / max(abs(f), 1e-12)
        last_change = change
        return Step(rec, Point(q, p, fn), change=change, settled=not active.any())

    try:
        end, it, stop = iterate(block, Point(q, p, f), sweep, hist, stage=stage, observer=observer, tol=tol,
                                iterations=range(1, max_iter + 1), unit="sweep")
    finally:
        runner.close()
    q, p, f = end.q, end.p, end.f
    return finish_loop(block, q, p, f, it, hist, stage, observer, stop.outcome, stop.reason, power_pass)
