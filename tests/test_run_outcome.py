"""tpc.core.run_outcome: a run's outcome (ok / degraded / fallback) from its stage reports."""

from __future__ import annotations

import json

import numpy as np

from tpc.core.run_outcome import DEGRADED, FAILED_LOOP_OUTCOMES, FALLBACK, OK, RunOutcome, assess
from tpc.core.records import CandidateRow, CandidatesInfo, LoopOutcome, LoopResult, StageReport


def _loop(stage: str, how: LoopOutcome, reason: str = "") -> LoopResult:
    return LoopResult(stage, how, np.zeros((3, 1, 1)), np.zeros((1, 1)), [], reason)


def _stage(name: str, *outcomes: LoopOutcome) -> StageReport:
    return StageReport(name, "done", 0.0, [_loop(f"{name}/{i}", o, f"why {i}") for i, o in enumerate(outcomes)])


def test_the_failed_loop_outcomes_are_loop_outcomes():
    values = {o.value for o in LoopOutcome}
    assert set(FAILED_LOOP_OUTCOMES) == {LoopOutcome.SOLVER_FAILED.value, LoopOutcome.REJECTED.value} <= values


def test_loops_that_ended_as_designed_are_ok():
    ended = [o for o in LoopOutcome if o.value not in FAILED_LOOP_OUTCOMES]
    assert LoopOutcome.STALLED in ended and LoopOutcome.INFEASIBLE in ended  # neither is a failure of the run
    run = assess({"hover": _stage("hover", *ended), "empty": StageReport("empty", "skipped", 0.0)})
    assert run == RunOutcome(OK) and run.line() == "outcome ok" and run.failed_stages == []


def test_a_failed_loop_makes_the_run_degraded_and_names_it():
    stages = {"hover": _stage("hover", LoopOutcome.CONVERGED, LoopOutcome.SOLVER_FAILED),
              "flight_sca": _stage("flight_sca", LoopOutcome.REJECTED, LoopOutcome.MAX_ITER, LoopOutcome.SOLVER_FAILED)}
    run = assess(stages)
    assert run.outcome == DEGRADED
    assert run.failures == ({"stage": "hover", "loop": "hover/1", "outcome": "solver_failed", "reason": "why 1"},
                            {"stage": "flight_sca", "loop": "flight_sca/0", "outcome": "rejected_iterate",
                             "reason": "why 0"},
                            {"stage": "flight_sca", "loop": "flight_sca/2", "outcome": "solver_failed",
                             "reason": "why 2"})
    assert run.failed_stages == ["hover", "flight_sca"]  # run order, each once
    assert run.line() == ("outcome DEGRADED (hover: hover/1 solver_failed; flight_sca: flight_sca/0 "
                          "rejected_iterate; flight_sca: flight_sca/2 solver_failed; see summary.json)")
    d = run.to_dict()
    assert d == json.loads(json.dumps(d)) and d["outcome"] == "degraded" and d["fallback_reason"] is None
    assert d["failed_stages"] == ["hover", "flight_sca"] and len(d["failures"]) == 3


def test_the_last_line_names_four_failures_and_counts_the_rest():
    run = assess({"flight_sca": _stage("flight_sca", *[LoopOutcome.SOLVER_FAILED] * 6)})
    assert run.line().count("solver_failed") == 4 and "; +2 more; see summary.json)" in run.line()


def test_a_fallback_is_a_fallback_whatever_failed_on_the_way():
    run = assess({"hover": _stage("hover", LoopOutcome.SOLVER_FAILED)}, fallback_reason="no m fits")
    assert run.outcome == FALLBACK and len(run.failures) == 1
    assert run.line() == "outcome FALLBACK (no flight found, stayed at the start: no m fits)"
    assert run.to_dict()["fallback_reason"] == "no m fits"
    assert assess({}, fallback_reason="x").outcome == FALLBACK and assess({}).outcome == OK


def test_failures_a_stage_records_outside_its_loops_count():
    """The joint scheme's candidate pool: a candidate that stopped on a solver failure degrades the
    run even when another candidate was chosen; one with too few slots does not."""
    def row(i, solver_failed, error):
        return CandidateRow(i, f"c{i}", [1, 1], 9.0, not error, error, 10, None if error else 9.5, False,
                            solver_failed=solver_failed)

    info = CandidatesInfo(workers=1, chosen=1, table=[row(1, False, ""), row(2, True, "stage 'hover': solver_error"),
                                                      row(3, False, "no m fits")])
    run = assess({"candidates": StageReport("candidates", "done", 0.0, [], info)})
    assert run.outcome == DEGRADED
    assert run.failures == ({"stage": "candidates", "loop": "candidate-2", "outcome": "solver_failed",
                             "reason": "stage 'hover': solver_error"},)
