"""tpc.core.records: the typed records of a loop and a stage, and what summary.json gets from them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tpc.core.records import (POWER_PASS, BlockingPair, HoverPoints, InfeasibleCause, IterationRecord, LegSource,
                              LoopOutcome, LoopResult, SlotAttempt, SlotSearchInfo, StageReport)


def _rec(i: int, f: float | None, accepted: bool = True, status: str = "optimal", **kw) -> IterationRecord:
    base = dict(iteration=i, true_objective=f, surrogate_objective=None if f is None else f - 0.5, slack_m2=None,
                min_separation_m=25.0, solver_status=status, accepted=accepted, solve_time_s=0.25 * i,
                compile_time_s=0.125, wall_time_s=0.5, solver_iterations=None if i == 0 else 10 + i)
    base.update(kw)
    return IterationRecord(**base)


def _loop(p=np.ones((2, 3))) -> LoopResult:
    history = [_rec(0, 1.0, status="initial"),
               _rec(1, 2.0, retries=[{"attempt": "clarabel", "status": "solver_error"}]),
               _rec(2, 1.5, accepted=False, status="optimal_inaccurate"),
               _rec(3, None, accepted=False, status="solver_error"),
               _rec(4, 2.5),
               _rec(5, 2.75, status=POWER_PASS)]
    return LoopResult("flight", LoopOutcome.CONVERGED, np.zeros((3, 2, 3)), p, history, "relative change 1e-9")


def test_iterations_count_the_convex_solves_only():
    """Not the initial point, not the power pass; rejected and failed solves count."""
    assert _loop().iterations == 4


def test_objective_history_is_the_accepted_iterates_in_order():
    assert _loop().objective_history() == [1.0, 2.0, 2.5, 2.75]


def test_timing_sums_every_record():
    t = _loop().timing()
    assert t == {"solve_time_s": 0.25 * (0 + 1 + 2 + 3 + 4 + 5), "compile_time_s": 0.125 * 6, "wall_time_s": 3.0}


def test_loop_to_dict_is_json_and_lists_every_retry_with_its_iteration():
    d = _loop().to_dict()
    assert json.loads(json.dumps(d)) == d
    assert d["outcome"] == "converged" and d["iterations"] == 4 and len(d["history"]) == 6
    assert d["retries"] == [{"iteration": 1, "attempt": "clarabel", "status": "solver_error"}]
    assert d["history"][2]["accepted"] is False and d["solve_time_s"] == 3.75


def test_stage_to_dict_sums_its_loops_and_writes_the_info_fields_under_their_keys():
    fpp = LoopResult("fpp/m=4", LoopOutcome.INFEASIBLE, np.zeros((3, 2, 3)), None, [_rec(0, None), _rec(1, None)],
                     infeasible_cause=InfeasibleCause.SLACK_STALLED)
    info = SlotSearchInfo(m_l=3, m=4, m_k=[3, 2], attempts=[
        SlotAttempt(3, False, None, 1, [BlockingPair([0, 1], 12.5, [1, 2])]),
        SlotAttempt(4, True, LegSource.LAYERED, 0, [])], forced_by_pairs=[[0, 1]])
    d = StageReport("fewest_slots", "found", 1.5, [_loop(), fpp], info).to_dict()
    assert json.loads(json.dumps(d)) == d
    assert d["iterations"] == 4 + 1 and d["solver_time_s"] == 3.75 + 0.25 and d["wall_time_s"] == 1.5
    assert d["objective_history"] == [[1.0, 2.0, 2.5, 2.75]]  # the FPP loop (no powers) has none
    assert d["m_L"] == 3 and "m_l" not in d  # StageInfo.KEYS
    assert d["attempts"][0]["blocking_pairs"] == [{"pair": [0, 1], "slack_m2": 12.5, "slots": [1, 2]}]
    assert d["attempts"][1]["source"] == "layered" and d["attempts"][0]["source"] is None
    keys = list(d)
    assert keys[:7] == ["outcome", "iterations", "objective_history", "wall_time_s", "solver_time_s",
                        "compile_time_s", "loops"]
    assert keys[7:] == ["m_L", "m", "m_k", "attempts", "forced_by_pairs", "search"]  # the info's field order
    assert "infeasible_cause" not in d["loops"][1]  # not written to summary.json


def test_describe_per_slot_with_the_change():
    r = _rec(3, 8.0, retries=[{"attempt": "clarabel", "status": "numerical_error"}], kept_pairs=4, pairs_total=6)
    line = r.describe(slot_weight=4.0, previous=1.5)
    assert line.startswith("S/slot 2.000000 bit/s/Hz (change +5.000e-01), surrogate 1.875000 bit/s/Hz, ")
    assert "min sep 25.00 m, optimal, " in line and "pairs kept 4/6" in line
    assert "retries: clarabel -> numerical_error" in line and line.endswith("solve 750 ms / wall 500 ms")
    assert "\n" not in line


def test_describe_without_weights_and_a_rejected_step():
    line = _rec(2, 1.5, accepted=False, status="optimal_inaccurate", slack_m2=3.0).describe()
    assert line.startswith("objective 1.500000, surrogate 1.000000, slack 3.000e+00 m^2, min sep 25.00 m, ")
    assert "optimal_inaccurate (rejected)" in line


def test_enum_values_are_distinct_strings():
    for enum in (LoopOutcome, InfeasibleCause, LegSource):
        values = [e.value for e in enum]
        assert len(set(values)) == len(values) and all(isinstance(e, str) and e == e.value for e in enum)


@pytest.mark.parametrize("p_h, pattern", [([1.0, 0.0, 0.5], (1, 0, 1)), ([1.0, 1e-4, 2e-3], (1, 0, 1)),
                                          ([0.0, 0.0], (0, 0))])
def test_hover_on_pattern(p_h, pattern):
    hp = HoverPoints(np.zeros((3, len(p_h))), np.array(p_h), 1.0, 1.0)
    assert hp.on_pattern == pattern and hp.candidates == [] and hp.label == "sca"


def test_a_retry_is_typed_and_written_as_before():
    """Issue 28 item 5: a solver retry is a Retry record (attempt, status, detail, decision, and a
    group step's group), which reads as the mapping of its set fields; an iteration's dict and its
    loop's retries list give the same keys as the dicts of earlier versions (no group: no key)."""
    import dataclasses

    from tpc.core.records import Retry

    r = Retry("clarabel", "solver_error", "NumericalError", "retry")
    assert (r.attempt, r["status"], r.get("group")) == ("clarabel", "solver_error", None)
    assert dict(r) == {"attempt": "clarabel", "status": "solver_error", "detail": "NumericalError",
                       "decision": "retry"}
    g = dataclasses.replace(r, group="[0, 2]")
    assert list(g) == ["attempt", "status", "detail", "decision", "group"]
    rec = _rec(2, 3.0, retries=[r, g])
    assert rec.to_dict()["retries"] == [dict(r), dict(g)]
    assert json.loads(json.dumps(rec.to_dict()["retries"]))[1]["group"] == "[0, 2]"
    assert "retries: clarabel -> solver_error; clarabel -> solver_error" in rec.describe()
