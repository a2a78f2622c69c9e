"""Settings: every field documented, bad values refused with an error that names the field."""

from __future__ import annotations

import dataclasses

import pytest

from tpc.errors import SettingsError
from tpc.settings import Settings

BAD = {
    "sca_tol": [0.0, 1.0, -1e-4, float("nan"), "1e-4", True],
    "sca_max_iter": [0, 10001, 2.5, True],
    "hover_tol": [0.0, 2.0],
    "hover_max_iter": [0, -3],
    "fpp_max_iter": [0],
    "fpp_slack_tol_m2": [0.0, -1.0, float("inf")],
    "fpp_stall_tol": [0.0, 1.0],
    "margin": [-1e-9, 1e-3],
    "check_tol": [0.0, 0.5],
    "length_scale_m": [0.0, -100.0, float("inf")],
    "solver_tol": [0.0, 1e-2],
    "solver_max_iter": [0, 10001],
    "backend": ["mosek", 3],
    "extrapolate": [1, "yes"],
    "power_polish_steps": [-1, 10001, 5.0, True],
    "power_polish_below": [0.0, -1e-2, float("nan"), "0.01", True],
    "hover_on_off_starts": [1, "yes"],
    "hover_candidates": [0, 65, 2.0, True],
    "candidate_workers": [-1, 257, 1.5],
    "joint_refine": [1, "no"],
    "detour_rounds": [-1, 65, 1.0],
    "run_benchmark": [0, "no"],
}


def test_every_field_is_documented_and_has_bad_values_here():
    fields = [f.name for f in dataclasses.fields(Settings)]
    doc = Settings.__doc__
    for name in fields:
        assert f"{name}:" in doc, f"Settings docstring does not document {name}"
    assert set(BAD) == set(fields)


@pytest.mark.parametrize("name,value", [(n, v) for n, vs in BAD.items() for v in vs])
def test_bad_value_names_the_field(name, value):
    with pytest.raises(SettingsError) as err:
        Settings(**{name: value})
    msg = str(err.value)
    assert f"'{name}'" in msg and "\n" not in msg


def test_inf_polishes_every_step_and_is_accepted():
    assert Settings(power_polish_below=float("inf")).power_polish_below == float("inf")
