"""Fault injection: every bad solver status at a chosen iteration ends in a correct result or a
clear error, never a silent wrong answer (issue 7); a run with a failed stage says so (issue 12,
class 1); the one I/O layer's atomic writes (tpc.core.durable). Output races, replacing what is not
a tpc result and file-system errors before the compute (issue 12, classes 3 and 4) are tested in
tests/test_output_claim.py, a sweep driver's SIGKILL in tests/test_preload.py.

Each test class is tallied by the ``reliability`` fixture into RELIABILITY.md.
"""

from __future__ import annotations

import json

import pytest

from tpc.conic import step_solver
from tests.helpers import FailStage, tiny
from tpc.core.records import LoopOutcome
from tpc.model.checker import check
from tpc.schemes.pipeline import solve
from tpc.model.settings import Settings

FAST = Settings(sca_max_iter=8, hover_max_iter=8)
BAD = [s for s, d in step_solver.STATUS_POLICY.items() if d != "accept"]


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
        self.real = step_solver._run_attempt
        self.hit = False

    def __call__(self, job, attempt):
        if attempt == step_solver.SOLVE_ATTEMPTS[0]:
            self.calls += 1
            self.hit = self.calls == self.at
        if self.hit and (attempt == step_solver.SOLVE_ATTEMPTS[0] or self.every):
            self.injected += 1
            if self.corrupt:  # a real solve whose point is then damaged, reported as inaccurate
                res = self.real(job, attempt)
                res.x = res.x + 5.0
                res.status = "optimal_inaccurate"
                return res
            return step_solver.Attempt(self.status, detail="injected")
        return self.real(job, attempt)


@pytest.mark.parametrize("status", BAD)
def test_bad_status_is_retried_and_logged(monkeypatch, reliability, status):
    """A bad status on the first attempt of the 3rd subproblem is retried with the next attempt;
    the run succeeds, passes the checker, and the retry is logged in the stage history."""
    inj = Injector(status, at_call=3)
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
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
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
    sol = solve(sc, FAST, scheme="pipeline")
    flight = sol.stages["flight_sca"].loops[0]
    assert flight.outcome is LoopOutcome.SOLVER_FAILED
    assert status in flight.reason and "iteration 2" in flight.reason
    assert flight.iterations == 2 and flight.history[-1].accepted is False
    assert len(flight.history[-1].retries) == len(step_solver.SOLVE_ATTEMPTS)
    assert check(sc, sol.q, sol.p).ok
    # the kept iterate is iteration 1's (the last accepted one), not the failed step's
    from tpc.algorithms.sca import block_objective
    from tpc.algorithms.slots import leg_block
    block = leg_block(sc, sol.hover.q_h, sol.m)
    assert block_objective(block, flight.q, flight.p) == pytest.approx(flight.history[1].true_objective, rel=1e-12)
    reliability(f"solver status '{status}' on every attempt", "stage stops 'solver_failed', last feasible iterate kept")


def test_inaccurate_point_that_breaks_a_constraint_is_rejected(monkeypatch, reliability):
    """'optimal_inaccurate' with a point that violates the constraints: the exact check rejects it
    and the stage keeps its previous iterate (outcome 'rejected_iterate')."""
    sc = scenario()
    clean = solve(sc, FAST, scheme="pipeline")
    calls_before_flight = sum(lp.iterations for name in ("hover", "fewest_slots") for lp in clean.stages[name].loops)
    inj = Injector("optimal_inaccurate", at_call=calls_before_flight + 1, corrupt=True)
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
    sol = solve(sc, FAST, scheme="pipeline")
    flight = sol.stages["flight_sca"].loops[0]
    assert flight.outcome is LoopOutcome.REJECTED
    assert check(sc, sol.q, sol.p).ok
    reliability("'optimal_inaccurate' with a constraint-violating point", "rejected by the exact check, previous iterate kept")


# ---- issue 12, class 1: a degraded solve is never reported as a success ---------------------------------


@pytest.mark.parametrize("stage, stage_key", [("hover", "hover"), ("flight", "flight_sca")])
@pytest.mark.parametrize("status", BAD)
def test_degraded_solve_says_so_in_summary_last_line_and_exit_code(monkeypatch, tmp_path, capsys, reliability,
                                                                   status, stage, stage_key):
    """Every attempt of a stage's convex steps fails: the run still returns a checked trajectory
    (the stage keeps its last feasible iterate), but summary.json says outcome "degraded" naming
    the stage, the last stdout line says DEGRADED also under --quiet, and the exit code is 5."""
    from tpc.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text(scenario().to_toml())
    inj = FailStage(status, stage)
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
    code = main(["solve", str(scen), "--out", str(tmp_path / "out"), "--quiet", "--scheme", "pipeline",
                 "--max-iter", "8"])
    out = capsys.readouterr().out.strip().splitlines()
    assert inj.injected >= len(step_solver.SOLVE_ATTEMPTS)
    assert code == 5, out
    assert "outcome DEGRADED" in out[-1] and stage_key in out[-1]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["outcome"] == "degraded" and stage_key in summary["failed_stages"]
    assert any(f["outcome"] == "solver_failed" and status in f["reason"] for f in summary["failures"])
    monkeypatch.undo()
    assert main(["check", str(scen), str(tmp_path / "out" / "result.npz")]) == 0
    reliability(f"[12.1] solver status '{status}' on every attempt of the {stage} stage (CLI)",
                "result written and checked; summary outcome 'degraded' naming the stage; last line DEGRADED; exit 5")


def test_clean_solve_says_ok(tmp_path, capsys, reliability):
    from tpc.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text(scenario().to_toml())
    assert main(["solve", str(scen), "--out", str(tmp_path / "out"), "--quiet", "--scheme", "pipeline"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.endswith("outcome ok")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["outcome"] == "ok" and summary["failed_stages"] == [] and summary["failures"] == []
    reliability("[12.1] a clean solve", "summary outcome 'ok', last line 'outcome ok', exit 0")


def test_rejected_iterate_makes_the_library_solution_degraded(monkeypatch, reliability):
    """'optimal_inaccurate' with a constraint-violating point: the stage's outcome is
    'rejected_iterate' and Solution.outcome is degraded (not only the CLI knows)."""
    sc = scenario()
    clean = solve(sc, FAST, scheme="pipeline")
    assert clean.outcome.outcome == "ok"
    calls_before_flight = sum(lp.iterations for name in ("hover", "fewest_slots") for lp in clean.stages[name].loops)
    monkeypatch.setattr(step_solver, "_run_attempt", Injector("optimal_inaccurate", at_call=calls_before_flight + 1,
                                                         corrupt=True))
    sol = solve(sc, FAST, scheme="pipeline")
    assert sol.outcome.outcome == "degraded" and sol.outcome.failed_stages == ["flight_sca"]
    assert sol.outcome.failures[0]["outcome"] == "rejected_iterate"
    reliability("[12.1] a solver point that breaks a constraint (library)", "Solution.outcome 'degraded', stage named")
