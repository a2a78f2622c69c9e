"""tpc.conic.step_solver: the attempt policy (attempt list, options, working sets) of one convex step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.test_subproblems import OBJ_RTOL_DEFAULT, TIGHT, _flight, _fpp_k3, _with_objective
from tpc.conic.subproblem import describe_fpp_step
from tpc.model.objective import Objective
from tpc.model.settings import Settings


def test_fpp_step_on_a_working_set_is_the_whole_step():
    """tpc.conic.step_solver.solve_fpp_step from an empty working set: the relaxation's first solution
    violates the close pair's rows, which join the set; the answer has the whole step's slack
    sum, its slack in the whole [P, M] shape (0 for the rows left out), and satisfies every
    row (with its slack)."""
    from tpc.conic.step_solver import solve_fpp_step, solve_working_set

    st_ = TIGHT
    full_desc = _fpp_k3(st_)
    block, q_bar = full_desc.block, full_desc.x_bar * full_desc.scaled.L
    full = solve_fpp_step(block, q_bar, st_)
    empty = np.zeros((3, 2), dtype=bool)
    step, rounds, n_rows = solve_working_set(lambda r: describe_fpp_step(block, q_bar, st_, separation_rows=r), empty)
    assert full.ok and step.ok and rounds >= 2 and n_rows < 6
    assert step.slack.shape == full.slack.shape == (3, 2)
    assert step.objective == pytest.approx(full.objective, rel=1e-6) and full.objective > 1.0
    x = step.q / full_desc.scaled.L
    assert np.all(full_desc.separation.slack(x) + step.slack / full_desc.scaled.L**2 >= -1e-9)
    assert solve_fpp_step(block, q_bar, st_, empty).objective == pytest.approx(full.objective, rel=1e-6)


def test_cautious_attempt_comes_before_scs_and_reaches_the_same_optimum():
    """The fourth attempt (Clarabel with interior steps of at most CAUTIOUS_STEP_FRACTION of the way
    to the boundary, tpc.conic.step_solver) runs before SCS and is the same program: on the flight case and an
    objective's case it agrees with the first attempt; group steps do not use it."""
    from tpc.conic import clarabel_direct
    from tpc.algorithms.jacobi import GROUP_ATTEMPTS
    from tpc.conic.step_solver import CAUTIOUS_STEP_FRACTION, SOLVE_ATTEMPTS, attempt_options

    ST = Settings()
    assert SOLVE_ATTEMPTS.index("clarabel-cautious") == SOLVE_ATTEMPTS.index("scs") - 1
    assert "clarabel-cautious" not in GROUP_ATTEMPTS
    opts = attempt_options("clarabel-cautious", ST)
    assert opts.solver == "clarabel" and opts.step_fraction == CAUTIOUS_STEP_FRACTION < 0.99
    for desc in (_flight(4, ST, M=4), _with_objective(Objective("proportional"))(ST)):
        a = clarabel_direct.solve_attempt(dataclasses.replace(desc, cache={}), attempt_options("clarabel", ST))
        b = clarabel_direct.solve_attempt(dataclasses.replace(desc, cache={}), opts)
        assert a.status == "optimal" and b.status == "optimal", (a.status, b.status)
        assert b.objective == pytest.approx(a.objective, rel=OBJ_RTOL_DEFAULT, abs=1e-9)
