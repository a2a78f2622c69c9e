"""tpc.conic.attempt: what one solver attempt is asked (AttemptOptions) and answers (Attempt).
Each option reaches the solver as the setting its docstring names, through every interface: the
direct Clarabel assembly, CVXPY's Clarabel and the direct SCS interface."""

from __future__ import annotations

import dataclasses

import clarabel
import numpy as np
import pytest
import scs

from tests.helpers import flight_step as _flight
from tpc.conic import clarabel_direct, cvxpy_backend, scs_direct
from tpc.conic.attempt import CLARABEL_LINEAR_SOLVER, Attempt, AttemptOptions
from tpc.model.settings import Settings

#: Options that differ from every default, so that each one is seen to arrive.
ODD = AttemptOptions("clarabel", 3e-7, 77, equilibrate=False, refine=False, step_fraction=0.9)


def _clarabel_settings_seen(monkeypatch) -> list:
    seen = []
    real = clarabel.DefaultSolver

    def spy(P, c, A, b, cones, opts):
        seen.append({"tol_gap_abs": opts.tol_gap_abs, "tol_gap_rel": opts.tol_gap_rel, "tol_feas": opts.tol_feas,
                     "max_iter": opts.max_iter, "equilibrate_enable": opts.equilibrate_enable,
                     "iterative_refinement_enable": opts.iterative_refinement_enable,
                     "max_step_fraction": opts.max_step_fraction, "direct_solve_method": opts.direct_solve_method})
        return real(P, c, A, b, cones, opts)

    monkeypatch.setattr(clarabel, "DefaultSolver", spy)
    return seen


def test_the_defaults_are_clarabel_s_usual_switches():
    opts = AttemptOptions("clarabel", 1e-8, 200)
    assert (opts.equilibrate, opts.refine, opts.step_fraction) == (True, True, 0.99)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.tol = 1e-3  # type: ignore[misc]
    assert CLARABEL_LINEAR_SOLVER == "qdldl"


@pytest.mark.parametrize("backend", [clarabel_direct, cvxpy_backend])
def test_every_option_reaches_clarabel_as_its_setting(monkeypatch, backend):
    seen = _clarabel_settings_seen(monkeypatch)
    desc = _flight(2, Settings(), M=3)
    backend.solve_attempt(desc, ODD)
    assert seen == [{"tol_gap_abs": 3e-7, "tol_gap_rel": 3e-7, "tol_feas": 3e-7, "max_iter": 77,
                     "equilibrate_enable": False, "iterative_refinement_enable": False, "max_step_fraction": 0.9,
                     "direct_solve_method": CLARABEL_LINEAR_SOLVER}]


def test_the_tolerance_and_cap_reach_scs_as_its_settings(monkeypatch):
    seen = []
    real = scs.SCS

    def spy(data, cones, **kw):
        seen.append({k: kw[k] for k in ("eps_abs", "eps_rel", "max_iters")})
        return real(data, cones, **kw)

    monkeypatch.setattr(scs, "SCS", spy)
    out = scs_direct.solve_attempt(_flight(2, Settings(), M=3), AttemptOptions("scs", 2e-6, 5000))
    assert seen == [{"eps_abs": 2e-6, "eps_rel": 2e-6, "max_iters": 5000}]
    assert out.status in ("optimal", "optimal_inaccurate") and out.iterations <= 5000


def test_an_iteration_cap_of_one_stops_clarabel_with_no_point():
    """The cap is obeyed: one interior-point iteration is not an answer."""
    desc = _flight(2, Settings(), M=3)
    out = clarabel_direct.solve_attempt(desc, dataclasses.replace(ODD, max_iter=1, equilibrate=True, refine=True))
    assert out.status not in ("optimal", "optimal_inaccurate") and out.x is None and out.iterations == 1


def test_an_answer_is_in_solver_units_and_may_be_damaged_on_purpose():
    desc = _flight(2, Settings(), M=3)
    out = clarabel_direct.solve_attempt(desc, AttemptOptions("clarabel", 1e-8, 200))
    assert out.status == "optimal" and out.x.shape == (3, 2, 3) and out.a.shape == (2, 3) and out.slack is None
    L = desc.scaled.L
    assert L > 1.0 and np.all(np.abs(out.x * L - desc.block.scenario.uav_start_m.T[:, :, None]) < 200.0)
    out.x = out.x + 1.0  # mutable: the fault-injection tests move a real point
    empty = Attempt("solver_error")
    assert (empty.x, empty.a, empty.slack, empty.objective, empty.iterations, empty.detail) == \
        (None, None, None, None, None, "")
