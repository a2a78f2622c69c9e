"""tpc.algorithms.hover: the hover stage (step 1) and its settings."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import tiny
from tpc.algorithms.hover import HOVER_SOLVER_TOL, find_hover_points, hover_block, hover_settings, initial_hover_guess
from tpc.model.observe import Observer
from tpc.model.settings import Settings


def test_hover_settings_cap_only_loose_tolerances():
    """The default settings reach the hover stage as they are (the same object: no result
    changes); a looser solver_tol is capped at HOVER_SOLVER_TOL, a tighter one kept."""
    default = Settings()
    assert hover_settings(default) is default
    assert hover_settings(Settings(solver_tol=1e-4)).solver_tol == HOVER_SOLVER_TOL
    assert hover_settings(Settings(solver_tol=1e-4)).hover_tol == default.hover_tol
    assert hover_settings(Settings(solver_tol=1e-10)).solver_tol == 1e-10


def test_the_hover_block_is_one_slot_reachable_out_and_back():
    sc = tiny(K=2, N=9)
    block = hover_block(sc)
    assert block.M == 1 and block.left_steps == block.right_steps == sc.half_slots == 5
    np.testing.assert_array_equal(block.left, sc.uav_start_m.T)
    np.testing.assert_array_equal(block.right, sc.uav_start_m.T)


def test_the_first_guess_is_above_each_bs_at_h_min_pulled_into_reach():
    sc = tiny(K=2, N=9, bs_m=[[20.0, 20.0, 0.0], [400.0, 0.0, 0.0]], z=100.0)
    g = initial_hover_guess(sc)[:, :, 0]
    reach = sc.v_level_mps * sc.slot_s * sc.half_slots
    np.testing.assert_allclose(g[0:2, 0], [20.0, 20.0])  # within reach: right above its BS
    start1 = sc.uav_start_m[1]
    assert np.hypot(*(g[0:2, 1] - start1[0:2])) == pytest.approx(reach, rel=1e-5)  # pulled to the edge
    assert g[1, 1] == pytest.approx(0.0, abs=1e-9) and g[0, 1] > start1[0]  # straight toward its BS
    assert np.all(g[2] > sc.h_min_m) and np.all(g[2] - sc.h_min_m < 1e-4)  # just inside the band
    fixed = tiny(K=2, N=9, h_min_m=150.0, h_max_m=150.0)
    np.testing.assert_array_equal(initial_hover_guess(fixed)[2, :, 0], [150.0, 150.0])  # level flight


def test_a_lone_uav_hovers_above_its_bs_at_h_min_at_full_power():
    """K = 1, its BS within reach: the hover optimum of log2(1 + g p) is right above the BS at the
    lowest altitude, at P_max; the stage reports that point and its rate."""
    sc = tiny(K=1, N=9, bs_m=[[20.0, 20.0, 0.0]], z=110.0)  # h_min 10 m below: within reach (12 m)
    hp, report = find_hover_points(sc, Settings(), Observer())
    np.testing.assert_allclose(hp.q_h[:, 0], [20.0, 20.0, sc.h_min_m], atol=1e-3)
    assert hp.p_h[0] == pytest.approx(sc.p_max_w, rel=1e-6)
    exact = np.log2(1.0 + sc.gamma0_per_w * sc.p_max_w / sc.h_min_m ** 2)
    assert hp.sum_rate_bps_hz == pytest.approx(exact, rel=1e-6) and hp.sum_rate_bps_hz <= exact * (1 + 1e-12)
    assert report.name == "hover" and report.info.sum_rate_bps_hz == hp.sum_rate_bps_hz
