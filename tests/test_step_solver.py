"""tpc.conic.step_solver: the attempt policy (attempt list, options, working sets) of one convex step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.helpers import OBJ_RTOL_DEFAULT, TIGHT
from tests.helpers import flight_step as _flight
from tests.helpers import fpp_k3_step as _fpp_k3
from tests.helpers import objective_step as _with_objective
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


def test_attempt_options_are_derived_from_the_settings():
    from tpc.conic.attempt import AttemptOptions
    from tpc.conic.step_solver import (CAUTIOUS_STEP_FRACTION, FAST_ATTEMPT, FAST_STEP_FRACTION, FAST_TOL,
                                       KNOWN_ATTEMPTS, SOLVE_ATTEMPTS, attempt_options)

    st = Settings(solver_tol=1e-7, solver_max_iter=150)
    assert SOLVE_ATTEMPTS[0] == "clarabel" and SOLVE_ATTEMPTS[-1] == "scs" and FAST_ATTEMPT not in SOLVE_ATTEMPTS
    assert attempt_options("clarabel", st) == AttemptOptions("clarabel", 1e-7, 150)
    assert attempt_options("clarabel-unequilibrated", st) == AttemptOptions("clarabel", 1e-7, 150, equilibrate=False)
    relaxed = attempt_options("clarabel-relaxed", st)
    assert relaxed.tol == pytest.approx(100 * 1e-7, rel=1e-12) and relaxed.max_iter == 4 * 150  # 100x looser, 4x longer
    assert attempt_options("clarabel-relaxed", Settings(solver_tol=1e-5)).tol == 1e-4  # never looser than 1e-4
    assert attempt_options("clarabel-cautious", st).step_fraction == CAUTIOUS_STEP_FRACTION
    fast = attempt_options(FAST_ATTEMPT, st)
    assert fast.tol == max(FAST_TOL, 1e-7) and not fast.refine and fast.step_fraction == FAST_STEP_FRACTION
    assert attempt_options("scs", st).solver == "scs"
    assert all(attempt_options(a, st).solver in ("clarabel", "scs") for a in KNOWN_ATTEMPTS)
    with pytest.raises(ValueError, match="unknown attempt 'mosek'; expected one of"):
        attempt_options("mosek", st)


class _Scripted:
    """Stands in for the solver interfaces: answers the attempts with the given statuses in turn
    (a status of "real" runs the real attempt), and records which attempts ran."""

    def __init__(self, real, *statuses: str):
        self.real, self.statuses, self.ran = real, list(statuses), []

    def __call__(self, desc, attempt):
        from tpc.conic.attempt import Attempt

        self.ran.append(attempt)
        status = self.statuses.pop(0)
        if status == "real":
            return self.real(desc, attempt)
        if status == "optimal-without-a-point":
            return Attempt("optimal", detail="scripted")
        return Attempt(status, detail="scripted")


def _script(monkeypatch, *statuses):
    from tpc.conic import step_solver

    fake = _Scripted(step_solver._run_attempt, *statuses)
    monkeypatch.setattr(step_solver, "_run_attempt", fake)
    return fake


def test_a_bad_status_is_retried_with_the_next_attempt_and_logged(monkeypatch):
    from tpc.conic.step_solver import SOLVE_ATTEMPTS, solve_step

    fake = _script(monkeypatch, "solver_error", "optimal-without-a-point", "a status nobody knows", "real")
    res = solve_step(_flight(2, Settings(), M=3))
    assert res.ok and fake.ran == list(SOLVE_ATTEMPTS[:4]) and res.info.solver == SOLVE_ATTEMPTS[3]
    assert [(r["attempt"], r["status"]) for r in res.info.retries] == [
        ("clarabel", "solver_error"), ("clarabel-unequilibrated", "optimal"),  # "optimal" with no point: not used
        ("clarabel-relaxed", "a status nobody knows")]
    assert res.info.retries[0]["decision"] == res.info.retries[2]["decision"] == "retry"  # unknown: retried
    # an accepted status without a point is logged as what happened: retried, and why
    assert res.info.retries[1]["decision"] == "retry" and res.info.retries[1]["detail"].endswith("no point returned")


def test_when_every_attempt_fails_there_is_no_point_and_each_failure_is_logged(monkeypatch):
    from tpc.conic.step_solver import SOLVE_ATTEMPTS, solve_step

    fake = _script(monkeypatch, *["numerical trouble"] * len(SOLVE_ATTEMPTS))
    res = solve_step(_flight(2, Settings(), M=3))
    assert not res.ok and res.q is None and res.p is None and res.objective is None
    assert fake.ran == list(SOLVE_ATTEMPTS) and len(res.info.retries) == len(SOLVE_ATTEMPTS)
    assert res.info.status == "numerical trouble" and res.info.solver is None


@pytest.mark.parametrize("kind", ["rate", "fpp"])
def test_infeasible_stops_an_fpp_step_at_once_but_is_retried_in_a_rate_step(monkeypatch, kind):
    """FPP-SCA reads 'infeasible' as "the tightened limits admit no path" (no retry can help); an
    SCA step expanded at a feasible point is never infeasible, so there it is numerical trouble."""
    from tpc.conic.step_solver import solve_step

    desc = _flight(2, Settings(), M=3) if kind == "rate" else _fpp_k3(Settings())
    fake = _script(monkeypatch, "infeasible", "real")
    res = solve_step(desc)
    if kind == "fpp":
        assert not res.ok and fake.ran == ["clarabel"] and res.info.retries[0]["decision"] == "stop"
    else:
        assert res.ok and fake.ran == ["clarabel", "clarabel-unequilibrated"]


def test_the_answer_is_in_si_units_and_the_powers_in_the_box():
    """The rate step's positions are metres (within a slot's level reach of the start, right=None)
    and its powers in [0, P_max]; the other backend reaches the same step from the same description."""
    from tpc.conic.step_solver import solve_step

    desc = _flight(2, Settings(), M=3)
    sc = desc.block.scenario
    res = solve_step(desc)
    assert res.ok and res.q.shape == (3, 2, 3) and res.p.shape == (2, 3) and res.slack is None
    assert np.all(res.p >= 0.0) and np.all(res.p <= sc.p_max_w)
    first = np.hypot(*(res.q[0:2, :, 0] - sc.uav_start_m.T[0:2]))
    assert np.all(first <= sc.v_level_mps * sc.slot_s * (1 + 1e-6)) and np.all(first > 0.5 * sc.v_level_mps * sc.slot_s)
    other = solve_step(desc, backend="cvxpy")
    assert other.objective == pytest.approx(res.objective, rel=1e-6) and desc.settings.backend == "clarabel"
