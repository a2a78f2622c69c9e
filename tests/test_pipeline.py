"""The fly-hover-fly pipeline end to end: seed-k4, small and asymmetric instances, result folders."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.helpers import seed_k4, tiny
from tpc.model.checker import check
from tpc.io.result_file import check_file
from tpc.schemes.pipeline import solve, solve_full_horizon
from tpc.io.result_folder import write_result
from tpc.model.settings import Settings


def small_k3(**overrides):
    starts = [[0.0, 0.0, 100.0], [30.0, 0.0, 100.0], [0.0, 30.0, 100.0]]
    bss = [[150.0, 0.0, 0.0], [-50.0, 120.0, 0.0], [100.0, 150.0, 0.0]]
    fields = dict(N=61, uav_start_m=starts, bs_m=bss, name="small-k3")
    fields.update(overrides)
    N = fields.pop("N")
    return tiny(K=3, N=N, **fields)


FAST = Settings(sca_max_iter=15, hover_max_iter=40)


@pytest.fixture(scope="module")
def small_solution():
    return solve(small_k3(), FAST, scheme="pipeline")


def test_small_solution_is_checked_and_shaped(small_solution):
    sol = small_solution
    sc = sol.scenario
    assert sol.q.shape == (3, sc.K, sc.N + 2) and sol.p.shape == (sc.K, sc.N + 2)
    np.testing.assert_array_equal(sol.q[:, :, 0], sc.uav_start_m.T)
    np.testing.assert_array_equal(sol.q[:, :, -1], sc.uav_start_m.T)
    assert check(sc, sol.q, sol.p).ok
    assert sol.m >= sol.m_l
    assert sol.average_sum_rate_bps_hz > sol.sca_start_average_sum_rate_bps_hz


def test_typed_results_are_what_summary_json_carries(small_solution):
    """Issue 14: Solution fields and each stage's info dataclass are read as attributes, and
    summary.json carries the same values under its keys (m_l as m_L, enums as their values)."""
    import dataclasses

    from tpc.core.records import HoverInfo, InitInfo, LegSource, SlotAttempt, SlotSearchInfo
    from tpc.io.result_folder import summary_of

    sol = small_solution
    assert not hasattr(sol, "extra")
    fs, init, hover = (sol.stages[k].info for k in ("fewest_slots", "init", "hover"))
    assert isinstance(fs, SlotSearchInfo) and isinstance(init, InitInfo) and isinstance(hover, HoverInfo)
    assert (fs.m, fs.m_l) == (sol.m, sol.m_l) and all(isinstance(a, SlotAttempt) for a in fs.attempts)
    assert isinstance(init.source, LegSource) and sol.hover.sum_rate_bps_hz == hover.sum_rate_bps_hz
    summary = json.loads(json.dumps(summary_of(sol)))
    st = summary["stages"]
    assert st["fewest_slots"]["m_L"] == sol.m_l and "m_l" not in st["fewest_slots"]
    assert [a["m"] for a in st["fewest_slots"]["attempts"]] == [a.m for a in fs.attempts]
    assert st["init"]["source"] == init.source.value == st["init"]["outcome"]
    assert st["hover"]["candidates"][0] == dataclasses.asdict(hover.candidates[0])
    assert (summary["m"], summary["m_L"]) == (sol.m, sol.m_l)
    assert summary["initial_average_sum_rate_bps_hz"] == sol.initial_average_sum_rate_bps_hz
    assert summary["hover_sum_rate_bps_hz"] == sol.hover.sum_rate_bps_hz


def test_small_solution_is_symmetric_fly_hover_fly(small_solution):
    """Lemma 1-2 structure: mirrored legs, constant hover segment."""
    sol = small_solution
    N, m = sol.scenario.N, sol.m
    np.testing.assert_array_equal(sol.q[:, :, 1:m], sol.q[:, :, N + 1 - np.arange(1, m)])
    hover = sol.q[:, :, m:N + 2 - m]
    assert np.all(hover == hover[:, :, :1])


def test_result_folder_round_trip(small_solution, tmp_path):
    out = write_result(tmp_path / "run", small_solution)
    assert sorted(f.name for f in out.iterdir()) == ["result.npz", "summary.json"]
    assert check_file(small_solution.scenario, out / "result.npz").ok
    summary = json.loads((out / "summary.json").read_text())
    for stage in ("hover", "fewest_slots", "init", "flight_sca", "assembly"):
        st = summary["stages"][stage]
        assert {"outcome", "iterations", "wall_time_s", "solver_time_s", "compile_time_s"} <= set(st)
    assert summary["m"] >= summary["m_L"]
    assert summary["final_average_sum_rate_bps_hz"] == pytest.approx(small_solution.average_sum_rate_bps_hz)
    assert summary["settings"]["sca_tol"] == FAST.sca_tol
    assert "cvxpy" in summary["versions"] and "clarabel" in summary["versions"]
    hist = summary["stages"]["flight_sca"]["objective_history"][0]
    assert all(b >= a - 1e-9 * abs(a) for a, b in zip(hist, hist[1:]))
    # no temporary folder left beside the result
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_result_is_bit_identical_when_rerun(small_solution, tmp_path):
    """Determinism: the same scenario and settings give a byte-identical result.npz."""
    again = solve(small_solution.scenario, FAST, scheme="pipeline")
    a = write_result(tmp_path / "a", small_solution) / "result.npz"
    b = write_result(tmp_path / "b", again) / "result.npz"
    assert a.read_bytes() == b.read_bytes()


def test_asymmetric_vertical_speeds_solve_the_return_leg_apart():
    """With V_A != V_D Lemma 1 does not apply: the return leg is solved on its own and the whole
    horizon still passes the checker."""
    sc = small_k3(N=61, v_ascend_mps=5.0, v_descend_mps=3.0, slot_s=0.45)
    sol = solve(sc, FAST, scheme="pipeline")
    assert sol.stages["assembly"].info.lemma1_mirrored is False
    assert "flight-back" in [lp.stage for lp in sol.stages["flight_sca"].loops]
    assert check(sc, sol.q, sol.p).ok


def test_single_uav():
    sc = tiny(K=1, N=31, z=100.0)
    sol = solve(sc, FAST, scheme="pipeline")
    assert check(sc, sol.q, sol.p).ok
    # alone, the UAV hovers straight above its BS at h_min with full power
    m = sol.m
    # the rate is flat to second order there, so a 1e-8 solver gap fixes the point only to about
    # sqrt(1e-8) x the 100 m length scale = 1 cm
    np.testing.assert_allclose(sol.q[0:2, 0, m], sc.bs_m[0, 0:2], atol=1e-2)
    assert sol.q[2, 0, m] == pytest.approx(sc.h_min_m, abs=1e-3)
    assert sol.p[0, m] == pytest.approx(sc.p_max_w, rel=1e-6)


def test_full_horizon_benchmark_from_the_same_start(small_solution):
    sol = small_solution
    bench = solve_full_horizon(sol.scenario, sol.start_q, sol.start_p, FAST)
    assert check(sol.scenario, bench.q, bench.p).ok
    assert bench.average_sum_rate_bps_hz > sol.sca_start_average_sum_rate_bps_hz


@pytest.mark.slow
def test_seed_k4_end_to_end(tmp_path, seed_solution):
    """Issue 2's bar on seed-k4: feasible; final S-bar above the layered full-power initial
    trajectory's; hover sum rate with optimised power above the same points at P_max; m >= m_L."""
    sc = seed_k4()
    sol = seed_solution
    assert check(sc, sol.q, sol.p).ok
    assert sol.average_sum_rate_bps_hz > sol.initial_average_sum_rate_bps_hz
    hover = sol.hover
    assert hover.sum_rate_bps_hz > hover.sum_rate_at_p_max_bps_hz
    assert sol.m >= sol.m_l
    out = write_result(tmp_path / "seed", sol)
    summary = json.loads((out / "summary.json").read_text())
    if summary["m"] > summary["m_L"]:
        assert summary["forced_by_pairs"], "m > m_L must name the pairs that forced it"


def test_short_horizon_limits_hover_points_to_reach():
    """A short horizon is not an error: the hover point is what the UAV can reach in c slots."""
    sc = tiny(K=1, N=31, z=150.0)  # 50 m above h_min but only c = 16 slots of 2.43 m descent
    sol = solve(sc, FAST, scheme="pipeline")
    assert check(sc, sol.q, sol.p).ok
    m = sol.m
    reach = sc.v_descend_mps * sc.slot_s * sc.half_slots
    assert sol.q[2, 0, m] == pytest.approx(150.0 - reach, rel=1e-5)
