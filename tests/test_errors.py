"""tpc.core.errors: the error hierarchy (what the CLI may print without a traceback) and
did_you_mean."""

from __future__ import annotations

import pytest

from tpc.core import errors
from tpc.core.errors import (CheckFailedError, InfeasibleScenarioError, InputError, OutputError, OutputExistsError,
                             ScenarioError, ScenarioWarning, SettingsError, SolverError, TPCError, did_you_mean)

#: The errors that are bad input (a caller catching ValueError catches them too).
VALUE_ERRORS = (ScenarioError, InputError, SettingsError, OutputError)
#: The errors that are not about a value handed in.
OTHER_ERRORS = (InfeasibleScenarioError, SolverError, CheckFailedError, OutputExistsError)


def test_every_error_of_the_module_is_a_tpc_error_and_only_bad_input_is_a_value_error():
    classes = [c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, Exception)
               and not issubclass(c, Warning)]
    assert set(classes) == {TPCError, *VALUE_ERRORS, *OTHER_ERRORS}  # a new class must be sorted in here
    for cls in VALUE_ERRORS:
        assert issubclass(cls, TPCError) and issubclass(cls, ValueError)
    for cls in OTHER_ERRORS:
        assert issubclass(cls, TPCError) and not issubclass(cls, ValueError)
    assert issubclass(ScenarioWarning, UserWarning) and not issubclass(ScenarioWarning, TPCError)


def test_an_error_keeps_its_one_line_message():
    with pytest.raises(ValueError, match=r"^'slots': must be an integer >= 1$"):
        raise ScenarioError("'slots': must be an integer >= 1")


@pytest.mark.parametrize("name, known, expected", [
    ("slot", ["slots", "name", "bs_m"], "; did you mean 'slots'?"),
    ("bs", ["slots", "name", "bs_m"], "; did you mean 'bs_m'?"),
    ("p_max", ["p_max_w", "d_min_m"], "; did you mean 'p_max_w'?"),
    ("altitude", ["slots", "name"], ""),  # nothing close
    ("slots", [], ""),
    (3, ["slots"], ""),  # not a name at all
    (None, ["slots"], ""),
])
def test_did_you_mean_names_the_closest_known_name_or_nothing(name, known, expected):
    assert did_you_mean(name, known) == expected


def test_did_you_mean_reads_any_iterable_of_names_once():
    assert did_you_mean("nme", iter(["name", "slots"])) == "; did you mean 'name'?"
    assert did_you_mean("nme", {"name": 1}.keys()) == "; did you mean 'name'?"
