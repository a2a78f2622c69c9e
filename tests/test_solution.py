"""A checked solution (tpc.model.solution.Solution): S-bar, the objective report and the outcome it
derives from its check and stages, each against a value computed here."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import RTOL_SAME_FORMULA, hover_at_start, tiny
from tpc.model.checker import check
from tpc.model.objective import SUM, Objective
from tpc.model.rates import rates_bps_hz
from tpc.model.settings import Settings
from tpc.model.solution import Solution


def _solution(**kw) -> tuple[Solution, np.ndarray]:
    """A Solution of the hover-at-start trajectory of tiny(K=3, N=5), UAV 3 silent; and its rates [K, N]."""
    sc = tiny(K=3, N=5)
    q, p = hover_at_start(sc, power_w=0.8)
    p[2] = 0.0
    rates = rates_bps_hz(sc, q, p)[:, 1:sc.N + 1]  # [K, N] decision slots
    return Solution(scenario=sc, settings=Settings(), scheme="pipeline", q=q, p=p, check=check(sc, q, p),
                    stages={}, **kw), rates


def test_average_sum_rate_is_the_mean_over_the_decision_slots_of_the_sum_rate():
    sol, rates = _solution()
    assert sol.check.ok
    assert sol.average_sum_rate_bps_hz == pytest.approx(rates.sum(axis=0).mean(), rel=RTOL_SAME_FORMULA)
    assert sol.objective is SUM


def test_objective_report_is_the_solutions_objective_on_the_checked_rates():
    sol, rates = _solution()
    report = sol.objective_report
    np.testing.assert_allclose(report.average_rates_bps_hz, rates.mean(axis=1), rtol=RTOL_SAME_FORMULA)
    assert report.value == pytest.approx(rates.mean(axis=1).sum(), rel=RTOL_SAME_FORMULA)
    assert report.silent_uavs == (3,)  # numbered 1..K
    maxmin, _ = _solution(objective=Objective(kind="max-min"))
    assert maxmin.objective_report.value == pytest.approx(0.0, abs=1e-300)  # the silent UAV's rate
    weighted, _ = _solution(objective=Objective(kind="weighted", weights=(2.0, 1.0, 1.0)))
    assert weighted.objective_report.value == pytest.approx(rates.mean(axis=1) @ [2.0, 1.0, 1.0],
                                                            rel=RTOL_SAME_FORMULA)


def test_outcome_is_ok_without_failures_and_fallback_with_a_reason():
    sol, _ = _solution()
    assert sol.outcome.outcome == "ok" and sol.outcome.failed_stages == []
    fallback, _ = _solution(fallback_reason="stage 'fewest slots': no collision-free flight")
    assert fallback.outcome.outcome == "fallback" and "fewest slots" in fallback.outcome.reason
