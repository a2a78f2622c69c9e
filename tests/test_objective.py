"""tpc.model.objective: each kind's value from average rates, and the [objective] table's errors."""

from __future__ import annotations

import numpy as np
import pytest

from tpc.core.errors import ScenarioError
from tpc.model.objective import Objective, objective_from_table


def test_values_follow_their_definitions():
    """Each kind's value from average rates, against its formula written out."""
    avg = np.array([1.0, 4.0, 2.0])
    w = (1.0, 2.0, 4.0)
    assert Objective("sum").value(avg) == pytest.approx(7.0)
    assert Objective("weighted", weights=w).value(avg) == pytest.approx(1.0 + 8.0 + 8.0)
    assert Objective("max-min").value(avg) == pytest.approx(1.0)
    assert Objective("max-min", weights=w).value(avg) == pytest.approx(0.5)  # min(1, 2, 0.5)
    assert Objective("proportional", weights=w).value(avg) == pytest.approx(2 * np.log(4.0) + 4 * np.log(2.0))
    assert Objective("proportional").value(np.array([0.0, 1.0, 1.0])) == -np.inf
    np.testing.assert_allclose(Objective(min_rates_bps_hz=(0.0, 5.0, 1.0)).shortfall(avg), [0.0, 1.0, 0.0])
    # soft minimum rates (the stage's penalty phase): the value minus the penalty times the total shortfall
    soft = Objective("weighted", weights=w, min_rates_bps_hz=(3.0, 5.0, 1.0), penalty=10.0)
    assert soft.value(avg) == pytest.approx(17.0 - 10.0 * (2.0 + 1.0))
    assert soft.name == "weighted+soft-min-rate"


@pytest.mark.parametrize("fields", [{"kind": "max-min", "min_rates_bps_hz": (1.0, 1.0)}, {"kind": "sum"},
                                    {"kind": "sum", "min_rates_bps_hz": (1.0, 1.0), "penalty": 0.0},
                                    {"kind": "sum", "min_rates_bps_hz": (1.0, 1.0), "penalty": float("inf")}])
def test_a_penalty_needs_a_sum_with_minimum_rates(fields):
    """A penalty is for sum or weighted sum with minimum rates, finite and positive: else one line."""
    with pytest.raises(ScenarioError, match="objective.penalty"):
        Objective(**{"penalty": 5.0, **fields})


def test_objective_table_errors_name_the_field():
    """One-line errors naming the [objective] field."""
    with pytest.raises(ScenarioError, match="objective.kind"):
        objective_from_table({"kind": "fairest"})
    with pytest.raises(ScenarioError, match="objective.weights"):
        objective_from_table({"kind": "weighted", "weights": [1, -1]})
    with pytest.raises(ScenarioError, match="objective.weights: expected 3"):
        objective_from_table({"kind": "max-min", "weights": [1, 1]}, K=3)
    with pytest.raises(ScenarioError, match="objective.colour"):
        objective_from_table({"colour": 1})
    with pytest.raises(ScenarioError, match="min_rates_bps_hz"):
        objective_from_table({"min_rates_bps_hz": [1, "x", 2]})
