"""Valid input answered wrongly (issue 25, items 13-15): loose solver tolerances, tiny d_min, speeds
and slots, the length scale's range, and fixed-altitude flight. Each scenario here has an obvious
feasible flight; the solve must find one (outcome "ok", exit 0), not the stay-at-start fallback.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from tests.helpers import SEED_K4, small_toml
from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.slots import fewest_slots
from tpc.model.checker import check
from tpc.cli import main
from tpc.core.errors import ScenarioError, SettingsError
from tpc.model.observe import Observer
from tpc.core.records import LegSource
from tpc.model.scenario import Scenario, scenario_from_dict
from tpc.model.setting_specs import SPECS
from tpc.model.settings import Settings

SMALL = scenario_from_dict(tomllib.loads(small_toml("valid-small", slots=41))["scenario"])

#: A K = 8 layout (replication.bench.random_scenario(8, 101, 3): BSs uniform in an 800 m square,
#: starts on a 30 m grid at 100 m) on which every solver_tol from 1e-6 to 0.000999 ended in "no
#: flight found": the hover SCA's first step, solved loosely, lost true objective, was rejected,
#: and the hover points stayed at the first guess on the edge of what ceil(N/2) = 51 slots reach.
K8 = SMALL.replace(
    name="random-k8-n101-s3", slots=101, slot_s=0.48507125007,
    uav_start_m=[[30.0 * (k % 3), 30.0 * (k // 3), 100.0] for k in range(8)],
    bs_m=[[68.51933371489949, 587.6617211273716, 0.0], [189.44840527687975, 90.93761593712273, 0.0],
          [641.0195721651176, 312.9825523965296, 0.0], [465.7296288514942, 413.3921460970909, 0.0],
          [75.30291379231934, 344.50241633134226, 0.0], [346.50155218917905, 469.4388571505126, 0.0],
          [383.2410385126672, 590.2702298337282, 0.0], [127.79113170966285, 765.0138038688789, 0.0]],
)


def _solve_cli(tmp_path, capsys, sc: Scenario, *args: str) -> tuple[int, dict, str]:
    """Solve ``sc`` with the CLI into tmp_path/o: (exit code, summary.json, stderr)."""
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml())
    code = main(["solve", str(path), "--out", str(tmp_path / "o"), "--quiet", "--overwrite", *args])
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text()) if (tmp_path / "o" / "summary.json").exists() else {}
    return code, summary, err


def _result(tmp_path) -> tuple[np.ndarray, np.ndarray]:
    with np.load(tmp_path / "o" / "result.npz") as data:
        return data["q"], data["p"]


# ---- item 13a: a loose solver_tol still finds the flight ---------------------------------------

@pytest.mark.parametrize("tol", [1e-6, 1e-5, 1e-4, 5e-4, 0.000999])
def test_loose_solver_tol_finds_the_flight_the_default_finds(tol):
    """Over the documented range of solver_tol, steps 1-2 find a collision-free flight in fewer than
    ceil(N/2) slots on the K = 8 layout (it was "no flight found for any m in [51, 51]")."""
    default_hp, _ = find_hover_points(K8, Settings(), Observer())
    default_m = fewest_slots(K8, default_hp.q_h, Settings(), Observer(), suggest=False).m
    st_ = Settings(solver_tol=tol)
    hp, _ = find_hover_points(K8, st_, Observer())
    found = fewest_slots(K8, hp.q_h, st_, Observer(), suggest=False)
    assert found.m < K8.half_slots
    assert found.m == default_m


def test_loose_solver_tol_solves_end_to_end(tmp_path, capsys):
    """The issue's reproduction: `tpc solve --set solver_tol=1e-4` on the K = 8 layout exits 0
    with a checked flight (it exited 3 with the stay-at-start trajectory)."""
    code, summary, err = _solve_cli(tmp_path, capsys, K8, "--scheme", "pipeline", "--set", "solver_tol=1e-4")
    assert code == 0, err
    assert summary["outcome"] == "ok" and summary["m"] is not None and summary["m"] < K8.half_slots
    q, p = _result(tmp_path)
    assert check(K8, q, p).ok


# ---- items 13b, 13c: tiny d_min, climb limit or slot ------------------------------------------

TINY = [dict(d_min_m=3e-8, slot_s=None), dict(v_ascend_mps=3e-8), dict(v_descend_mps=3e-8), dict(slot_s=3e-8),
        dict(v_ascend_mps=3e-5),
        dict(v_ascend_mps=1e-6, v_descend_mps=1e-6), dict(d_min_m=1e-7, slot_s=None), dict(v_level_mps=1e-9)]


@pytest.mark.parametrize("over", TINY, ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()))
@pytest.mark.parametrize("scheme", ["pipeline", "joint"])
def test_tiny_limits_solve(tmp_path, capsys, over, scheme):
    """UAVs starting at h_min with a tiny d_min (and so a tiny default slot), a tiny climb or
    descent limit, or a tiny slot: the flight is found (exit 0, outcome ok), it passes the
    checker, and it is at least as good as staying at the start. (The hover stage said "cannot
    place the hover points d_min_m apart ... lower d_min_m", with slack 0 and 30 m separation.)"""
    from tpc.schemes.pipeline import stay_at_start

    sc = SMALL.replace(**over)
    code, summary, err = _solve_cli(tmp_path, capsys, sc, "--scheme", scheme, "--set", "candidate_workers=1")
    assert code == 0, err
    assert summary["outcome"] == "ok", summary.get("fallback_reason")
    q, p = _result(tmp_path)
    report = check(sc, q, p)
    assert report.ok
    floor = stay_at_start(sc, Settings(), scheme, "").average_sum_rate_bps_hz
    assert report.average_sum_rate_bps_hz >= floor * (1 - 1e-9)
    assert "lower d_min_m" not in err


def test_a_tiny_climb_limit_still_flies_level():
    """V_A = 3e-8 m/s with the starts at h_min: the UAVs fly (the flight is level), and reach about
    what the ordinary limits reach (the climb they cannot make is worth little here)."""
    from tpc.schemes.pipeline import solve

    sc = SMALL.replace(v_ascend_mps=3e-8)
    assert sc.level_flight and not sc.stationary
    sol = solve(sc, Settings(), scheme="pipeline")
    assert sol.outcome.outcome == "ok" and sol.m is not None and sol.m > 1
    assert np.all(sol.q[2] == sc.uav_start_m[:, 2][:, None])
    ordinary = solve(SMALL, Settings(), scheme="pipeline").average_sum_rate_bps_hz
    assert sol.average_sum_rate_bps_hz >= 0.99 * ordinary


def test_ordinary_scenarios_are_neither_level_nor_stationary():
    """The seed's layout and the small one are solved as before: no level flight, no stationary
    hover (their vertical and horizontal reach are metres, not micrometres)."""
    from tpc.model.scenario import load_scenario

    for sc in (SMALL, load_scenario(SEED_K4), K8):
        assert not sc.level_flight and not sc.stationary and not sc.fixed_altitude


# ---- item 15: length_scale_m ------------------------------------------------------------------

@pytest.mark.parametrize("value", [1e-300, 1e-6, 0.1, 29.999, 1000.001, 3000.0, 1e5, 1e100, 1e300, 0.0, float("inf")])
def test_length_scale_outside_the_working_range_is_one_line_exit_2(tmp_path, capsys, value):
    """length_scale_m values that crashed (exit 70: ZeroDivisionError, OverflowError, NaN) or gave
    no flight are refused before solving, one line naming the setting, exit 2."""
    with pytest.raises(SettingsError, match="length_scale_m"):
        Settings(length_scale_m=value)
    path = tmp_path / "s.toml"
    path.write_text(SMALL.to_toml())
    code = main(["solve", str(path), "--out", str(tmp_path / "o"), "--quiet", "--set", f"length_scale_m={value!r}"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "length_scale_m" in err and "[30, 1000]" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("value", [SPECS["length_scale_m"].lo, SPECS["length_scale_m"].hi])
@pytest.mark.parametrize("which", ["small", "seed-k4", "k8", "cookbook-fixed"])
def test_length_scale_at_the_ends_of_its_range_solves(value, which):
    """At both ends of the validated range, the small layout, seed-k4, the K = 8 layout and the
    fixed-altitude cookbook layout solve with every stage's solves succeeding (outcome ok) and a
    checked result."""
    from tpc.schemes.pipeline import solve
    from tpc.model.scenario import load_scenario

    sc = {"small": SMALL, "k8": K8, "cookbook-fixed": COOKBOOK_FIXED}.get(which) or load_scenario(SEED_K4)
    sol = solve(sc, Settings(length_scale_m=value), scheme="pipeline")
    assert sol.outcome.outcome == "ok", sol.outcome.failures
    assert sol.check.ok and sol.m is not None


# ---- item 14: fixed-altitude flight -----------------------------------------------------------

#: The README cookbook's K = 3 layout, flown at h = 100 m (h_min_m = h_max_m, no vertical speed).
COOKBOOK_FIXED = SMALL.replace(
    name="cookbook-fixed", slots=81, h_min_m=100.0, h_max_m=100.0, v_ascend_mps=0.0, v_descend_mps=0.0,
    slot_s=None, uav_start_m=[[0, 0, 100], [30, 0, 100], [0, 30, 100]],
    bs_m=[[250, 0, 0], [100, 300, 0], [-150, 200, 0]],
)


def test_fixed_altitude_is_accepted_and_its_rules_hold():
    """h_min_m = h_max_m is accepted, and then V_A = V_D = 0 too; a zero vertical limit with a
    band, h_min_m > h_max_m, and a start off the altitude are still refused, naming the field."""
    assert COOKBOOK_FIXED.fixed_altitude and COOKBOOK_FIXED.level_flight and COOKBOOK_FIXED.symmetric
    assert COOKBOOK_FIXED.slot_s == pytest.approx(20.0 / 40.0)  # (6.2) with V_A + V_D = 0
    assert SMALL.replace(h_max_m=100.0).fixed_altitude  # with the ordinary vertical limits
    for over, field in [(dict(v_ascend_mps=0.0), "v_ascend_mps"), (dict(v_descend_mps=0.0), "v_descend_mps"),
                        (dict(h_min_m=100.0, h_max_m=99.0), "h_min_m"),
                        (dict(h_min_m=100.0, h_max_m=100.0, v_ascend_mps=-1.0), "v_ascend_mps"),
                        (dict(h_min_m=110.0, h_max_m=110.0), "uav_start_m"),
                        (dict(h_min_m=0.0, h_max_m=0.0, bs_m=[[0, 0, -1], [1, 1, -1]]), "h_max_m")]:
        with pytest.raises(ScenarioError, match=field):
            SMALL.replace(**over)


@pytest.mark.parametrize("scheme", ["pipeline", "joint", "seed"])
def test_fixed_altitude_cookbook_layout_solves_at_one_altitude(tmp_path, capsys, scheme):
    """The cookbook layout at h = 100 m solves end to end (exit 0, outcome ok), the exact checker
    passes, and every position of the result is at z = 100 m exactly."""
    code, summary, err = _solve_cli(tmp_path, capsys, COOKBOOK_FIXED, "--scheme", scheme,
                                    "--set", "candidate_workers=1")
    assert code == 0, err
    assert summary["outcome"] == "ok" and summary["m"] is not None
    q, p = _result(tmp_path)
    assert check(COOKBOOK_FIXED, q, p).ok
    assert np.all(q[2] == 100.0)
    path = tmp_path / "s.toml"
    assert main(["check", str(path), str(tmp_path / "o")]) == 0


def test_fixed_altitude_crossing_paths_start_from_fpp_sca():
    """Two UAVs whose straight paths meet head-on at the one altitude: there are no layers to
    separate them, so the slot search starts from FPP-SCA (model §6), which passes them side by
    side at that altitude; the solve is checked and stays at z = 100 m."""
    from tpc.schemes.pipeline import solve

    sc = SMALL.replace(name="fixed-crossing", slots=81, h_max_m=100.0, v_ascend_mps=0.0, v_descend_mps=0.0, slot_s=None,
                       p_max_w=1e-4, bs_m=[[300, 0, 0], [-270, 0, 0]])
    hp, _ = find_hover_points(sc, Settings(), Observer())
    found = fewest_slots(sc, hp.q_h, Settings(), Observer())
    assert found.out.source is LegSource.FPP_SCA
    assert np.all(found.out.q[2] == 100.0)
    sol = solve(sc, Settings(), scheme="pipeline")
    assert sol.outcome.outcome == "ok" and sol.check.ok
    assert np.all(sol.q[2] == 100.0)


def test_fpp_sca_trusts_the_exact_check_over_a_loose_solvers_slack(monkeypatch):
    """FPP-SCA whose steps return a collision-free point with a slack sum above delta (what a
    loose solver_tol leaves: slack of the solver's own size) ends FEASIBLE with that point; it
    stalled into "infeasible" before, and the slot search then reported no flight."""
    from tpc.algorithms import sca
    from tpc.algorithms.hover import hover_block
    from tpc.model.block import SolveInfo
    from tpc.conic.step_solver import StepResult

    block = hover_block(SMALL)
    starts = block.left[:, :, None].copy()  # [3, K, 1]: feasible hover points
    q0 = np.repeat(starts[:, :1], 2, axis=1)  # both UAVs at UAV 1's start: violates (3)
    info = SolveInfo(status="optimal", objective=None, solve_time_s=0.0, compile_time_s=0.0, wall_time_s=0.0,
                     solver_iterations=1, retries=[], solver="clarabel")
    noisy = StepResult(starts.copy(), None, np.full((1, 1), 1e-3), 1e-3, info)
    monkeypatch.setattr(sca, "solve_fpp_step", lambda *a, **k: noisy)
    res = sca.fpp_sca(block, q0, Settings(), stage="t", observer=Observer())
    assert res.outcome is sca.LoopOutcome.FEASIBLE, res.reason
    assert np.array_equal(res.q, starts)
    assert sca.block_worst_residual(block, res.q, None) <= Settings().check_tol
