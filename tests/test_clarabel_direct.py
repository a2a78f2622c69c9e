"""tpc.conic.clarabel_direct: the direct Clarabel assembly of a step's standard form and its solve."""

from __future__ import annotations

import dataclasses

import pytest

from tests.helpers import flight_step as _flight
from tpc.conic import clarabel_direct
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


@pytest.mark.parametrize("K, M, right", [(1, 3, False), (2, 3, False), (3, 2, False), (2, 2, True), (3, 1, True)])
def test_the_rate_program_has_the_documented_cones(K, M, right):
    """Per slot: K exponential cones (one log per link), K second-order cones of size 5 (one
    epigraph of ||q_j - q_bar_j||^2 per UAV), K(K-1) cones of size 3 (the interference
    quad-over-lin terms), and one size-3 cone per UAV and transition for the level speed (M
    transitions after the left anchor, one more into a right anchor); no equality rows."""
    import numpy as np

    from tpc.conic.subproblem import describe_rate_step
    from tpc.model.block import Block

    desc = _flight(K, Settings(), M=M)
    if right:
        block = desc.block
        block = Block(scenario=block.scenario, M=M, left=block.left, right=block.left.copy())
        desc = describe_rate_step(block, desc.x_bar * desc.scaled.L, np.full((K, M), block.scenario.p_max_w),
                                  Settings())
    prog = clarabel_direct.rate_program(desc)
    transitions = M + (1 if right else 0)
    assert prog.dims["exp"] == K * M and prog.dims["zero"] == 0
    assert sorted(prog.dims["soc"]) == sorted([5] * (K * M) + [3] * (K * (K - 1) * M + K * transitions))
    assert prog.A.shape[1] == desc.layout.n_var and prog.A.shape[0] == prog.b.size
    assert prog.A.shape[0] == prog.dims["nonneg"] + sum(prog.dims["soc"]) + 3 * prog.dims["exp"]
