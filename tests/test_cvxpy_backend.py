"""tpc.conic.cvxpy_backend: a description written as a readable cvxpy.Problem (the reference the
direct assembly is held to), built once per description and solved by Clarabel or SCS through
CVXPY. (The NumPy surrogate and linearised separation of this module: tests/test_surrogate.py;
both backends on the whole catalogue: tests/test_subproblems.py.)"""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import numpy as np
import pytest

from tests.helpers import flight_step as _flight
from tests.helpers import fpp_k3_step as _fpp_k3
from tpc.conic import clarabel_direct, cvxpy_backend
from tpc.conic.attempt import AttemptOptions
from tpc.conic.subproblem import describe_rate_step
from tpc.model.settings import Settings

CLARABEL = AttemptOptions("clarabel", 1e-9, 300)


def test_the_rate_step_is_a_dcp_maximisation_over_positions_and_amplitudes():
    desc = _flight(2, Settings(), M=3)
    prog = cvxpy_backend.rate_problem(desc)
    assert isinstance(prog.problem.objective, cp.Maximize) and prog.problem.is_dcp()
    assert [x.shape for x in prog.X] == [(2, 3)] * 3 and prog.second.shape == (2, 3)
    assert prog.build_time_s >= 0.0


def test_the_fpp_step_minimises_the_normalised_slack():
    desc = _fpp_k3(Settings())
    prog = cvxpy_backend.fpp_problem(desc)
    assert isinstance(prog.problem.objective, cp.Minimize) and prog.problem.is_dcp()
    assert prog.second.shape == desc.layout.slack.shape and prog.second.is_nonneg()


@pytest.mark.parametrize("build", [lambda st: _flight(2, st, M=3), _fpp_k3], ids=["rate", "fpp"])
def test_cvxpy_and_the_direct_assembly_reach_the_same_optimum(build):
    st = Settings()
    a = cvxpy_backend.solve_attempt(build(st), CLARABEL)
    b = clarabel_direct.solve_attempt(build(st), CLARABEL)
    assert a.status == b.status == "optimal"
    assert a.objective == pytest.approx(b.objective, rel=1e-7, abs=1e-9)
    if a.slack is not None:
        assert a.a is None and a.slack.shape == b.slack.shape and np.all(a.slack >= -1e-9)
        assert a.objective > 0.0  # the close pair needs slack
    else:
        assert a.slack is None and np.all(a.a >= -1e-9) and np.all(a.a <= 1.0 + 1e-9)


def test_the_problem_is_built_once_per_description():
    desc = _flight(2, Settings(), M=3)
    first = cvxpy_backend.solve_attempt(desc, CLARABEL)
    prog = desc.cache["cvxpy"]
    second = cvxpy_backend.solve_attempt(desc, dataclasses.replace(CLARABEL, equilibrate=False))
    assert desc.cache["cvxpy"] is prog
    assert first.objective == pytest.approx(second.objective, rel=1e-7)
    assert second.compile_time_s < first.compile_time_s + prog.build_time_s  # no second build counted


def test_scs_through_cvxpy_reaches_clarabel_s_optimum():
    desc = _flight(2, Settings(), M=3)
    ipm = cvxpy_backend.solve_attempt(desc, CLARABEL)
    first_order = cvxpy_backend.solve_attempt(dataclasses.replace(desc, cache={}), AttemptOptions("scs", 1e-7, 20000))
    assert first_order.status in ("optimal", "optimal_inaccurate")
    assert first_order.objective == pytest.approx(ipm.objective, rel=1e-4, abs=1e-6)


def test_a_linearised_group_step_is_refused_in_one_line():
    desc = _flight(2, Settings(), M=3)
    group = describe_rate_step(desc.block, desc.x_bar * desc.scaled.L, np.full((2, 3), 1.0), Settings(),
                               moving_uavs=np.array([True, False]), linearised_others=True)
    with pytest.raises(ValueError) as err:
        cvxpy_backend.solve_attempt(group, CLARABEL)
    assert "linearised_others" in str(err.value) and 'backend = "clarabel"' in str(err.value)
    assert "\n" not in str(err.value)
