"""tpc.certify.trajectories: the reach sets of each decision slot, the slots whose sets the bound
computes, and the upper bound on S-bar over every feasible trajectory (against the closed form of
a single UAV and a feasible trajectory's value)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import hover_at_start, tiny
from tpc.certify.trajectories import bound_slots, reach_sets, sbar_upper_bound
from tpc.model.checker import check


def test_reach_sets_are_the_discs_and_altitudes_reachable_out_and_back():
    sc = tiny(K=2, N=9, v_ascend_mps=5.0, v_descend_mps=2.0, uav_start_m=[[0, 0, 110.0], [100, 0, 190.0]])
    radius, zlo, zhi = reach_sets(sc)
    T = sc.slot_s
    for n in range(1, sc.N + 1):
        steps = min(n, sc.N + 1 - n)
        assert radius[n - 1].tolist() == pytest.approx([sc.v_level_mps * T * steps] * 2, rel=1e-15)
        for k, z0 in enumerate((110.0, 190.0)):
            up = min(5.0 * T * n, 2.0 * T * (sc.N + 1 - n))  # climb out, descend back
            down = min(2.0 * T * n, 5.0 * T * (sc.N + 1 - n))
            assert zhi[n - 1, k] == pytest.approx(min(sc.h_max_m, z0 + up), rel=1e-14)
            assert zlo[n - 1, k] == pytest.approx(max(sc.h_min_m, z0 - down), rel=1e-14)
    assert np.all(radius[::-1] == radius) and radius[:, 0].argmax() == (sc.N + 1) // 2 - 1


@pytest.mark.parametrize("N, dense, ratio, slots", [(9, 12, 1.25, [1, 2, 3, 4, 5]),
                                                     (101, 3, 2.0, [1, 2, 3, 6, 12, 24, 48, 51]),
                                                     (2, 12, 1.25, [1]), (1, 12, 1.25, [1])])
def test_bound_slots_are_dense_first_then_growing_up_to_the_middle(N, dense, ratio, slots):
    assert (bound_slots(tiny(K=1, N=N), dense, ratio) + 1).tolist() == slots


def test_a_single_uav_s_bound_is_its_reach_sets_closest_point_to_its_bs():
    """K = 1: slot n's maximum is at full power at the point of its reach set nearest the BS; the
    bound of every computed slot is within the relative tolerance above it, and every slot's bound
    at or above its own maximum."""
    sc = tiny(K=1, N=9, bs_m=[[120.0, 0.0, 0.0]])
    radius, zlo, _ = reach_sets(sc)
    horiz = np.maximum(120.0 - radius[:, 0], 0.0)  # the start is at the origin
    exact = np.log2(1.0 + sc.gamma0_per_w * sc.p_max_w / (horiz ** 2 + zlo[:, 0] ** 2))  # [N]
    tol = 1e-3
    b = sbar_upper_bound(sc, tol=tol, time_limit_s=None, max_boxes=200_000)
    assert np.all(b.slot_upper_bps_hz >= exact * (1 - 1e-12))
    computed = np.array(b.instance_slots) - 1
    assert np.all(b.slot_upper_bps_hz[computed] <= exact[computed] * (1 + tol) + 1e-12)
    assert b.upper_bps_hz == pytest.approx(b.slot_upper_bps_hz.mean(), rel=1e-15)
    assert b.achieved_bps_hz is None and b.gap is None


def test_the_bound_is_above_a_feasible_trajectory_and_reports_the_gap():
    sc = tiny(K=2, N=7)
    q, p = hover_at_start(sc, sc.p_max_w)
    report = check(sc, q, p)
    assert report.ok
    b = sbar_upper_bound(sc, q=q, p=p, tol=0.1, time_limit_s=None, max_boxes=20_000)  # a cut search bounds too
    assert b.achieved_bps_hz == pytest.approx(float(np.mean(report.sum_rate_bps_hz)), rel=1e-12)
    assert b.upper_bps_hz >= b.achieved_bps_hz and b.gap == pytest.approx(
        (b.upper_bps_hz - b.achieved_bps_hz) / b.achieved_bps_hz)
    d = b.to_dict()
    assert d["upper_bps_hz"] == b.upper_bps_hz and d["instances"] == len(d["instance_slots"]) == b.instances
    assert sum(d["instance_count"]) == sc.N and d["widest_instance_slot"] in d["instance_slots"]
