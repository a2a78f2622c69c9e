"""Settings (tpc.model.settings): every field documented, bad values refused with an error that names
the field, NAME=VALUE strings parsed to the field's type."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tpc.core.errors import SettingsError
from tpc.model.settings import Settings, parse_assignment, settings_from_table

BAD = {
    "sca_tol": [0.0, 1.0, -1e-4, float("nan"), "1e-4", True],
    "sca_max_iter": [0, 10001, 2.5, True],
    "hover_tol": [0.0, 2.0],
    "hover_max_iter": [0, -3],
    "fpp_max_iter": [0],
    "fpp_slack_tol_m2": [0.0, -1.0, float("inf")],
    "fpp_stall_tol": [0.0, 1.0],
    "fpp_working_set_min_k": [0, 100001, 1.5, True],
    "margin": [-1e-9, 1e-3],
    "check_tol": [0.0, 0.5],
    "length_scale_m": [0.0, -100.0, float("inf")],
    "solver_tol": [0.0, 1e-2],
    "solver_tol_early": [-1e-9, 1e-3, float("nan"), "1e-5", True],
    "solver_reuse": [0, 1, "true", None],
    "solver_max_iter": [0, 10001],
    "backend": ["mosek", 3],
    "extrapolate": [1, "yes"],
    "power_polish_steps": [-1, 10001, 5.0, True],
    "power_polish_below": [0.0, -1e-2, float("nan"), "0.01", True],
    "hover_on_off_starts": [1, "yes"],
    "hover_candidates": [-1, 65, 2.0, True],
    "candidate_workers": [-1, 257, 1.5],
    "candidate_prune": [-0.01, float("nan"), "0.01", True],
    "joint_refine": [1, "no"],
    "objective_whole_max_slots": [-1, 1_000_001, 2.0, True],
    "objective_tdma_start": [1, "no"],
    "objective_met_start": [1, "no"],
    "objective_penalty_start": [-1.0, "high", math.nan],
    "objective_jump": [-0.01, 1.5, math.inf, "0.02"],
    "objective_patience": [0, 101, 2.5, True],
    "objective_workers": [-1, 257, 1.5],
    "objective_group_steps": [1, "no"],
    "detour_rounds": [-1, 65, 1.0],
    "flight_mode": ["segment", 1],
    "segment_slots": [1, 0, 2.5, True],
    "parallel_min_k": [0, 3.0],
    "segment_schedule": ["parallel", 0],
    "segment_workers": [-1, 257, 2.0],
    "segment_scheduler": [8786, "tcp://a\nb", None],
    "segment_skip_quiet": [0, "no"],
    "prune_pairs": [1, "yes"],
    "uav_groups": [-1, 100001, 2.0, True],
    "parallel_workers": [-1, 257, 2.0],
    "parallel_switch": [-0.1, 1.5, "x"],
    "parallel_fast_solve": [1, "yes"],
    "parallel_working_set": [0, "no"],
    "parallel_group_step": ["linear", 1],
    "parallel_scheduler": [8786, "tcp://a\nb", None],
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


def test_a_removed_setting_is_an_error_that_says_what_to_do(tmp_path):
    """Issue 14: ``run_benchmark`` documented a function that does not exist and nothing read it; it
    is gone, and a file or --set that still sets it gets one line naming it (not silence)."""
    from tests.helpers import small_toml
    from tpc.core.errors import ScenarioError
    from tpc.model.scenario import read_scenario_file
    from tpc.model.settings import REMOVED, parse_assignment, settings_from_table

    assert "run_benchmark" in REMOVED and "run_benchmark" not in {f.name for f in dataclasses.fields(Settings)}
    with pytest.raises(SettingsError, match=r"setting 'run_benchmark' was removed: .*--benchmark"):
        settings_from_table({"run_benchmark": True})
    with pytest.raises(SettingsError, match="'run_benchmark' was removed"):
        parse_assignment("run_benchmark=true")
    path = tmp_path / "old.toml"
    path.write_text(small_toml() + "\n[settings]\nrun_benchmark = true\n")
    with pytest.raises(ScenarioError) as err:
        read_scenario_file(path)
    assert "'run_benchmark' was removed" in str(err.value) and "\n" not in str(err.value)


def test_inf_polishes_every_step_and_is_accepted():
    assert Settings(power_polish_below=float("inf")).power_polish_below == float("inf")


@pytest.mark.parametrize("text, expected", [
    ("sca_max_iter=50", ("sca_max_iter", 50)),
    ("sca_tol = 1e-3", ("sca_tol", 1e-3)),
    ("power_polish_below=inf", ("power_polish_below", math.inf)),
    ("extrapolate=False", ("extrapolate", False)),
    ("backend=cvxpy", ("backend", "cvxpy")),
])
def test_assignments_parse_to_the_field_type(text, expected):
    assert parse_assignment(text) == expected


@pytest.mark.parametrize("text, needle", [
    ("sca_max_iter=2.5", "'sca_max_iter'"),
    ("sca_tol=small", "'sca_tol'"),
    ("extrapolate=1", "'extrapolate'"),
    ("warp=9", "'warp' is not a setting"),
    ("sca_max_iter", "NAME=VALUE"),
])
def test_bad_assignments_name_the_setting(text, needle):
    with pytest.raises(SettingsError) as err:
        parse_assignment(text)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_a_settings_table_refuses_unknown_names():
    assert settings_from_table({"sca_max_iter": 5}).sca_max_iter == 5
    with pytest.raises(SettingsError, match="'warp' is not a setting"):
        settings_from_table({"warp": 1})


def test_presets_are_exactly_their_settings():
    """Issue 26 item 5: a preset is its listed settings on top of the defaults; a [settings]
    table's own names win over its preset; the seed scheme's forced settings and the large-swarm
    settings are the presets ``seed`` and ``swarm`` (one definition); an unknown preset is one
    SettingsError naming the known ones."""
    from replication.bench_scale import SWARM_SETTINGS
    from tpc.schemes.pipeline import SEED_EXACT
    from tpc.model.settings import PRESETS, preset, settings_from_table

    assert set(PRESETS) >= {"default", "seed", "swarm"}
    for name in PRESETS:
        got = settings_from_table({"preset": name})
        assert got == Settings(**preset(name))
        changed = {k for k, v in got.to_dict().items() if v != Settings().to_dict()[k]}
        assert changed <= set(preset(name))
    assert dict(SEED_EXACT) == preset("seed") and dict(SWARM_SETTINGS) == preset("swarm")
    assert settings_from_table({"preset": "swarm", "hover_candidates": 2}).hover_candidates == 2
    with pytest.raises(SettingsError, match=r"preset 'swrm' is not a preset \(known: default, seed, swarm"):
        settings_from_table({"preset": "swrm"})
    with pytest.raises(TypeError):
        PRESETS["seed"]["extrapolate"] = True  # read-only: SEED_EXACT cannot drift from the preset


def test_cli_preset_prints_and_applies_exactly_its_settings(tmp_path):
    """``tpc settings --preset NAME`` prints the preset as [settings] lines that read back to it;
    ``tpc solve --preset NAME`` runs with it over the file's [settings], and --set wins over it
    (summary.json's settings)."""
    import json
    import subprocess
    import sys
    import tomllib

    from tests.helpers import REPO_ROOT, small_toml
    from tpc.model.settings import preset

    out = subprocess.run([sys.executable, "-m", "tpc", "settings", "--preset", "seed"], capture_output=True,
                         text=True, check=True, cwd=REPO_ROOT)
    assert tomllib.loads(out.stdout) == preset("seed")
    bad = subprocess.run([sys.executable, "-m", "tpc", "settings", "--preset", "sed"], capture_output=True, text=True)
    assert bad.returncode == 2 and "known: default, seed, swarm" in bad.stderr
    scen = tmp_path / "s.toml"
    scen.write_text(small_toml(slots=21) + "\n[settings]\nhover_candidates = 2\nextrapolate = true\n")
    run = subprocess.run([sys.executable, "-m", "tpc", "solve", str(scen), "--out", str(tmp_path / "o"), "--quiet",
                          "--preset", "seed", "--set", "power_polish_steps=5", "--max-iter", "5"],
                         capture_output=True, text=True, cwd=REPO_ROOT, timeout=600)
    assert run.returncode == 0, run.stderr
    got = json.loads((tmp_path / "o" / "summary.json").read_text())["settings"]
    assert got["hover_candidates"] == 2  # the file's, not touched by the preset
    assert got["extrapolate"] is False and got["hover_on_off_starts"] is False and got["flight_mode"] == "whole"
    assert got["power_polish_steps"] == 5 and got["sca_max_iter"] == 5  # the flags win over the preset
