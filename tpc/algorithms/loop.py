"""The one SCA loop skeleton every iterative stage plugs its step into: the whole-flight rate SCA
and FPP-SCA (:mod:`tpc.algorithms.sca`), the segment sweeps (:mod:`tpc.algorithms.segments`) and
the parallel group (Jacobi) iterations (:mod:`tpc.algorithms.jacobi`).

A loop owns its step: how an expansion point is chosen, which convex problems are solved, and
which point it keeps (a point is kept only if it passes the exact checks and does not lose true
objective: :func:`holds`, :func:`not_worse`). The skeleton owns the rest, the same for all of
them: the iteration count and cap, the history, the observer's events, and the stop rules, in
this order after every step:

1. the step said stop (a solver failure, a rejected point, a feasible or infeasible FPP end);
2. the step settled the loop (nothing left to move) or the relative change of the true
   objective has been at most ``tol`` for ``patience`` steps in a row (default 1: this step's):
   converged;
3. ``hand_over`` says another loop finishes from here (the parallel mode's switch to the
   whole-flight SCA): the skeleton ends without an outcome and the caller goes on;
4. else the next iteration, up to the cap (then the ``at_cap`` outcome).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from tpc.core.records import InfeasibleCause, IterationRecord, LoopOutcome
from tpc.model.block import Block
from tpc.model.observe import Observer
from tpc.model.settings import Settings

#: Slack, relative to the objective, by which an SCA step may lose true objective before it is
#: rejected as a solver inaccuracy (the surrogate is a global minoriser: exact steps never lose).
MONOTONE_SLACK = 1e-9


@dataclasses.dataclass
class Point:
    """An iterate of a loop: positions q [3, K, M] m, powers p [K, M] W (None in FPP-SCA, which
    has no powers) and its true objective (nan in FPP-SCA)."""

    q: np.ndarray
    p: np.ndarray | None
    f: float = float("nan")


@dataclasses.dataclass
class Stop:
    """Why a loop ends: its outcome, one line, and for an infeasible FPP end the cause."""

    outcome: LoopOutcome
    reason: str
    cause: InfeasibleCause | None = None


@dataclasses.dataclass
class Step:
    """What one iteration produced: its record (appended to the history and reported), the
    iterate after it (the previous one when the step was not kept), the relative change of the
    true objective it made (None: the convergence rule does not apply), and whether the loop ends
    here (``stop``) or has nothing left to move (``settled``: converged)."""

    record: IterationRecord
    point: Point
    change: float | None = None
    stop: Stop | None = None
    settled: bool = False


def not_worse(f_new: float, f: float) -> bool:
    """True unless ``f_new`` lost more than :data:`MONOTONE_SLACK` (relative) against ``f``."""
    return not f_new < f - MONOTONE_SLACK * max(1.0, abs(f))


def holds(worst_residual: float, settings: Settings) -> bool:
    """True when a point's worst relative residual of the exact checks is within ``check_tol``
    (False for nan)."""
    return worst_residual <= settings.check_tol


def converged(change: float, tol: float, it: int, unit: str) -> Stop:
    return Stop(LoopOutcome.CONVERGED, f"relative change {change:.2e} <= {tol:g} at {unit} {it}")


def iterate(block: Block, start: Point, step: Callable[[int, Point], Step], history: list[IterationRecord], *,
            stage: str, observer: Observer, tol: float, iterations: range, unit: str = "iteration",
            at_cap: Stop | None = None,
            hand_over: Callable[[int, float], bool] | None = None,
            patience: int = 1) -> tuple[Point, int, Stop | None]:
    """Run ``step`` for the iteration numbers of ``iterations`` from ``start`` (module doc).

    Parameters
    ----------
    block : Block
        The free slots the loop moves (the observer is shown them with their anchors).
    start : Point
        The iterate before the first step (its record is already in ``history``).
    step : callable
        ``step(it, point) -> Step``.
    history : list of IterationRecord
        Appended to, one record per step.
    stage, observer
        The stage's name and who hears of every iteration.
    tol : float
        The convergence rule's relative change.
    iterations : range
        The iteration numbers (``range(1, max_iter + 1)``, or numbered on after an earlier run).
    unit : str
        What an iteration is called in the reasons ("iteration", "sweep").
    at_cap : Stop, optional
        The end when the last iteration passed without a stop (default: MAX_ITER).
    hand_over : callable, optional
        ``hand_over(it, change)``: True when another loop is to finish from this iterate.
    patience : int
        How many steps in a row must change the true objective by at most ``tol`` before the loop
        has converged (1: the first such step ends it). A max-min SCA can pass through a stretch
        of tiny steps and then speed up again (model §10).

    Returns
    -------
    (Point, int, Stop or None)
        The last iterate, the last iteration number (``iterations.start - 1`` when there was
        none), and why the loop ended (None: handed over).
    """
    point = start
    end = at_cap or Stop(LoopOutcome.MAX_ITER, f"reached {len(iterations)} {unit}s")
    it = iterations.start - 1
    calm = 0  # steps in a row whose change was at most tol
    for it in iterations:
        done = step(it, point)
        history.append(done.record)
        point = done.point
        observer.iteration(stage, done.record, block.with_anchors(point.q), point.p)
        if done.stop is not None:
            return point, it, done.stop
        calm = calm + 1 if done.change is not None and done.change <= tol else 0
        if done.change is not None and (done.settled or calm >= patience):
            return point, it, converged(done.change, tol, it, unit)
        if hand_over is not None and done.change is not None and hand_over(it, done.change):
            return point, it, None
    return point, it, end


__all__ = ["MONOTONE_SLACK", "Point", "Step", "Stop", "converged", "holds", "iterate", "not_worse"]
