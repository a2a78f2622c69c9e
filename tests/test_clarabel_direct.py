"""tpc.conic.clarabel_direct: the direct Clarabel assembly of a step's standard form and its solve."""

from __future__ import annotations

import dataclasses

from tests.test_subproblems import _flight
from tpc.model.settings import Settings


def test_clarabel_always_uses_the_single_threaded_kkt_solver(monkeypatch):
    """Clarabel's "auto" KKT solver picks faer (a rayon thread pool) on large programs, and a
    worker forked after that deadlocks in its first large factorisation; both backends pin QDLDL."""
    import clarabel

    from tpc.conic import clarabel_direct, cvxpy_backend
    from tpc.conic.step_solver import attempt_options
    from tpc.conic.attempt import CLARABEL_LINEAR_SOLVER

    assert CLARABEL_LINEAR_SOLVER == "qdldl"
    seen = []
    real = clarabel.DefaultSolver

    def spy(P, c, A, b, cones, opts):
        seen.append(opts.direct_solve_method)
        return real(P, c, A, b, cones, opts)

    monkeypatch.setattr(clarabel, "DefaultSolver", spy)
    desc = _flight(2, Settings(), M=3)
    assert clarabel_direct.solve_attempt(desc, attempt_options("clarabel", Settings())).status == "optimal"
    assert cvxpy_backend.solve_attempt(dataclasses.replace(desc, cache={}), attempt_options("clarabel", Settings())).status \
        == "optimal"
    assert seen and set(seen) == {"qdldl"}, seen
