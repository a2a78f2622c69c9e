"""Fault injection: every bad solver status at a chosen iteration ends in a correct result or a
clear error, never a silent wrong answer (issue 7)."""

from __future__ import annotations

import pytest

import tpc.convex as convex
from tests.helpers import tiny
from tpc.algorithms.sca import Outcome
from tpc.checker import check
from tpc.pipeline import solve
from tpc.settings import Settings

FAST = Settings(sca_max_iter=8, hover_max_iter=8)
BAD = [s for s, d in convex.STATUS_POLICY.items() if d != "accept"]


def scenario():
    return tiny(K=2, N=41, z=100.0, uav_start_m=[[0.0, 0.0, 100.0], [30.0, 0.0, 100.0]],
                bs_m=[[120.0, 20.0, 0.0], [-60.0, 90.0, 0.0]])


class Injector:
    """Replaces the solver's answer at the n-th subproblem (1-based) and, with ``every_attempt``,
    also at all its retries; otherwise the real solver runs."""

    def __init__(self, status: str, at_call: int, every_attempt: bool = False, corrupt: bool = False):
        self.status, self.at, self.every, self.corrupt = status, at_call, every_attempt, corrupt
        self.calls = 0
        self.injected = 0
        self.real = convex._run_attempt
        self.hit = False

    def __call__(self, job, attempt):
        if attempt == convex.SOLVE_ATTEMPTS[0]:
            self.calls += 1
            self.hit = self.calls == self.at
        if self.hit and (attempt == convex.SOLVE_ATTEMPTS[0] or self.every):
            self.injected += 1
            if self.corrupt:  # a real solve whose point is then damaged, reported as inaccurate
                res = self.real(job, attempt)
                res.x = res.x + 5.0
                res.status = "optimal_inaccurate"
                return res
            return convex.Attempt(self.status, detail="injected")
        return self.real(job, attempt)


@pytest.mark.parametrize("status", BAD)
def test_bad_status_is_retried_and_logged(monkeypatch, reliability, status):
    """A bad status on the first attempt of the 3rd subproblem is retried with the next attempt;
    the run succeeds, passes the checker, and the retry is logged in the stage history."""
    inj = Injector(status, at_call=3)
    monkeypatch.setattr(convex, "_run_attempt", inj)
    sol = solve(scenario(), FAST, scheme="pipeline")
    assert inj.injected == 1
    assert check(sol.scenario, sol.q, sol.p).ok
    logged = [r for st in sol.stages.values() for lp in st.loops for rec in lp.history for r in rec.retries]
    assert logged and logged[0]["status"] == status and logged[0]["attempt"] == "clarabel"
    reliability(f"solver status '{status}' on one attempt", "retried, run checked feasible, retry logged")


@pytest.mark.parametrize("status", BAD)
def test_failure_on_every_attempt_keeps_the_last_feasible_iterate(monkeypatch, reliability, status):
    """Every attempt fails at the flight stage's 2nd subproblem: the stage stops with
    'solver_failed', keeps its last feasible iterate, and the assembled result still passes."""
    sc = scenario()
    clean = solve(sc, FAST, scheme="pipeline")
    calls_before_flight = sum(lp.iterations for name in ("hover", "fewest_slots") for lp in clean.stages[name].loops)
    inj = Injector(status, at_call=calls_before_flight + 2, every_attempt=True)
    monkeypatch.setattr(convex, "_run_attempt", inj)
    sol = solve(sc, FAST, scheme="pipeline")
    flight = sol.stages["flight_sca"].loops[0]
    assert flight.outcome is Outcome.SOLVER_FAILED
    assert status in flight.reason and "iteration 2" in flight.reason
    assert flight.iterations == 2 and flight.history[-1].accepted is False
    assert len(flight.history[-1].retries) == len(convex.SOLVE_ATTEMPTS)
    assert check(sc, sol.q, sol.p).ok
    # the kept iterate is iteration 1's (the last accepted one), not the failed step's
    from tpc.algorithms.sca import block_objective
    from tpc.pipeline import leg_block
    block = leg_block(sc, sol.extra["hover"].q_h, sol.extra["m"])
    assert block_objective(block, flight.q, flight.p) == pytest.approx(flight.history[1].true_objective, rel=1e-12)
    reliability(f"solver status '{status}' on every attempt", "stage stops 'solver_failed', last feasible iterate kept")


def test_inaccurate_point_that_breaks_a_constraint_is_rejected(monkeypatch, reliability):
    """'optimal_inaccurate' with a point that violates the constraints: the exact check rejects it
    and the stage keeps its previous iterate (outcome 'rejected_iterate')."""
    sc = scenario()
    clean = solve(sc, FAST, scheme="pipeline")
    calls_before_flight = sum(lp.iterations for name in ("hover", "fewest_slots") for lp in clean.stages[name].loops)
    inj = Injector("optimal_inaccurate", at_call=calls_before_flight + 1, corrupt=True)
    monkeypatch.setattr(convex, "_run_attempt", inj)
    sol = solve(sc, FAST, scheme="pipeline")
    flight = sol.stages["flight_sca"].loops[0]
    assert flight.outcome is Outcome.REJECTED
    assert check(sc, sol.q, sol.p).ok
    reliability("'optimal_inaccurate' with a constraint-violating point", "rejected by the exact check, previous iterate kept")
