"""tpc.algorithms.loop: the one SCA loop skeleton's stop rules, in their order, on scripted steps
(no solver): a step's stop wins over convergence, convergence over the hand-over, the cap last;
the history and the observer get one record per step, with the iterate the step left."""

from __future__ import annotations

import numpy as np
import pytest

from tpc.algorithms.loop import MONOTONE_SLACK, Point, Step, Stop, holds, iterate, not_worse
from tpc.core.records import IterationRecord, LoopOutcome
from tpc.model.settings import Settings


class _Block:  # what iterate uses of a Block
    def with_anchors(self, q):
        return q


class _Seen:
    def __init__(self):
        self.calls = []

    def iteration(self, stage, record, q, p):
        self.calls.append((stage, record.iteration, float(q[0])))


def _record(it: int) -> IterationRecord:
    return IterationRecord(it, None, None, None, np.inf, "scripted", True, 0.0, 0.0, 0.0, None)


def _scripted(changes, stop_at=None, settled_at=None):
    """A step that moves q by one per iteration and reports the given relative changes."""
    def step(it, cur):
        stop = Stop(LoopOutcome.SOLVER_FAILED, f"failed at {it}") if it == stop_at else None
        return Step(_record(it), Point(cur.q + 1.0, None, float(it)), change=changes[it - 1], stop=stop,
                    settled=it == settled_at)
    return step


def _run(step, n=5, tol=1e-3, **kw):
    hist, seen = [], _Seen()
    end, it, stop = iterate(_Block(), Point(np.zeros(1), None, 0.0), step, hist, stage="s", observer=seen, tol=tol,
                            iterations=range(1, n + 1), **kw)
    assert [r.iteration for r in hist] == list(range(1, it + 1)) == [c[1] for c in seen.calls]
    assert [c[2] for c in seen.calls] == [float(i) for i in range(1, it + 1)]  # the iterate each step left
    return end, it, stop


def test_converges_at_the_first_change_within_tol():
    end, it, stop = _run(_scripted([1.0, 0.1, 1e-4, 1e-9, 1e-9]))
    assert (it, stop.outcome, float(end.q[0])) == (3, LoopOutcome.CONVERGED, 3.0)
    assert stop.reason == "relative change 1.00e-04 <= 0.001 at iteration 3"


@pytest.mark.parametrize("patience, ends_at", [(1, 2), (2, 5), (3, 6)])
def test_patience_needs_that_many_calm_steps_in_a_row(patience, ends_at):
    """A calm step (change <= tol) that a larger step follows does not count towards patience:
    the run of calm steps starts again (a max-min SCA that slows down and speeds up again)."""
    end, it, stop = _run(_scripted([1.0, 1e-5, 1.0, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5]), n=8, patience=patience)
    assert (it, stop.outcome, float(end.q[0])) == (ends_at, LoopOutcome.CONVERGED, float(ends_at))


def test_settled_ends_the_loop_whatever_the_patience():
    _, it, stop = _run(_scripted([1.0, 1.0, 1.0, 1.0, 1.0], settled_at=2), patience=4)
    assert (it, stop.outcome) == (2, LoopOutcome.CONVERGED)


def test_a_step_stop_wins_over_convergence_and_the_cap():
    _, it, stop = _run(_scripted([1.0, 1e-9, 1.0, 1.0, 1.0], stop_at=2))
    assert (it, stop.outcome, stop.reason) == (2, LoopOutcome.SOLVER_FAILED, "failed at 2")


def test_settled_is_convergence_whatever_the_change():
    _, it, stop = _run(_scripted([1.0, 1.0, 1.0, 1.0, 1.0], settled_at=2), unit="sweep")
    assert (it, stop.outcome) == (2, LoopOutcome.CONVERGED) and stop.reason.endswith("at sweep 2")


def test_hand_over_comes_after_convergence_and_ends_without_an_outcome():
    _, it, stop = _run(_scripted([1.0, 0.05, 1e-4, 1.0, 1.0]), hand_over=lambda it, change: change <= 0.1)
    assert (it, stop) == (2, None)
    _, it, stop = _run(_scripted([1.0, 1e-4, 1.0, 1.0, 1.0]), hand_over=lambda it, change: change <= 0.1)
    assert (it, stop.outcome) == (2, LoopOutcome.CONVERGED)


def test_the_cap_and_its_outcome():
    _, it, stop = _run(_scripted([1.0] * 5))
    assert (it, stop.outcome, stop.reason) == (5, LoopOutcome.MAX_ITER, "reached 5 iterations")
    cap = Stop(LoopOutcome.INFEASIBLE, "capped")
    _, it, stop = _run(_scripted([None] * 5), at_cap=cap)  # no change: the convergence rule never applies
    assert (it, stop) == (5, cap)


def test_no_iteration_returns_the_start_and_the_cap():
    end, it, stop = _run(_scripted([]), n=0)
    assert (it, float(end.q[0]), stop.outcome) == (0, 0.0, LoopOutcome.MAX_ITER)


@pytest.mark.parametrize("f, f_new, kept", [(10.0, 10.0, True), (10.0, 10.0 - 5e-9, True), (10.0, 10.0 - 2e-8, False),
                                            (0.0, -5e-10, True), (0.0, -2e-9, False), (10.0, float("nan"), True)])
def test_not_worse_is_the_monotone_slack(f, f_new, kept):
    assert MONOTONE_SLACK == 1e-9
    assert not_worse(f_new, f) is kept


def test_holds_is_the_check_tolerance_and_refuses_nan():
    s = Settings()
    assert holds(s.check_tol, s) and holds(0.0, s)
    assert not holds(2 * s.check_tol, s) and not holds(float("nan"), s)
