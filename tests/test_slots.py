"""tpc.algorithms.slots: step 2, the fewest flying slots m (seed eq. 12, model §6): m_k in closed
form, the galloping order, the leg blocks and the slot search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.helpers import tiny
from tpc.algorithms.slots import (candidate_order, fewest_slots, leg_block, lower_bound_m, slots_needed,
                                  swapped_vertical)
from tpc.core.errors import InfeasibleScenarioError
from tpc.core.records import LegSource
from tpc.model.checker import check
from tpc.model.observe import Observer
from tpc.model.settings import Settings


def _fewest_steps(sc, start, target) -> int:
    """The smallest s >= 1 with which a UAV flies start -> target and back within the speed
    limits, by counting up (the out leg climbs dz+ at V_A and descends dz- at V_D; the return
    leg the other way)."""
    dxy = math.hypot(*(target[:2] - start[:2]))
    up, down = max(target[2] - start[2], 0.0), max(start[2] - target[2], 0.0)
    ts = sc.slot_s
    s = 1
    while not (s * sc.v_level_mps * ts >= dxy - 1e-9 and s * sc.v_ascend_mps * ts >= max(up, down) - 1e-9
               and s * sc.v_descend_mps * ts >= max(up, down) - 1e-9):
        s += 1
    return s


@pytest.mark.parametrize("seed", range(8))
def test_slots_needed_is_the_fewest_steps_out_and_back(seed):
    rng = np.random.default_rng(seed)
    sc = tiny(K=3, N=40, v_ascend_mps=float(rng.uniform(2.0, 8.0)), v_descend_mps=float(rng.uniform(2.0, 8.0)))
    q_h = sc.uav_start_m.T.copy()
    q_h[0:2] += rng.uniform(-200.0, 200.0, (2, 3))
    q_h[2] = rng.uniform(sc.h_min_m, sc.h_max_m, 3)
    start = sc.uav_start_m
    need = slots_needed(sc, q_h)
    assert need.tolist() == [_fewest_steps(sc, start[k], q_h[:, k]) for k in range(3)]
    assert lower_bound_m(sc, q_h) == max(need)


def test_a_uav_that_stays_needs_one_slot_and_a_point_on_the_reach_boundary_is_reached():
    sc = tiny(K=2, N=10)
    q_h = sc.uav_start_m.T.copy()
    assert slots_needed(sc, q_h).tolist() == [1, 1]
    q_h[0, 0] += 3 * sc.v_level_mps * sc.slot_s * (1 + 1e-12)  # exactly three slots, up to round-off
    assert slots_needed(sc, q_h).tolist() == [3, 1]


def test_level_flight_counts_only_the_horizontal_distance():
    sc = tiny(K=1, N=10, h_min_m=150.0, h_max_m=150.0)
    q_h = sc.uav_start_m.T.copy()
    q_h[0] += 2.5 * sc.v_level_mps * sc.slot_s
    assert sc.level_flight and slots_needed(sc, q_h).tolist() == [3]


@pytest.mark.parametrize("lo, hi, order", [(3, 20, [3, 4, 6, 10, 18, 20]), (5, 5, [5]), (1, 2, [1, 2]),
                                           (2, 9, [2, 3, 5, 9])])
def test_candidate_order_gallops_from_m_l_to_the_cap(lo, hi, order):
    assert candidate_order(lo, hi) == order


def test_swapped_vertical_exchanges_the_climb_and_descent_limits():
    sc = tiny(K=2, N=10, v_ascend_mps=5.0, v_descend_mps=2.0)
    back = swapped_vertical(sc)
    assert (back.v_ascend_mps, back.v_descend_mps) == (2.0, 5.0) and back.slot_s == sc.slot_s
    assert swapped_vertical(back).v_ascend_mps == 5.0 and sc.v_ascend_mps == 5.0  # the input untouched


def test_leg_block_frees_slots_1_to_m_minus_1():
    sc = tiny(K=2, N=10)
    q_h = sc.uav_start_m.T + np.array([[30.0], [0.0], [10.0]])
    block = leg_block(sc, q_h, 4)
    assert block.M == 3 and block.scenario is sc
    np.testing.assert_array_equal(block.left, sc.uav_start_m.T)
    np.testing.assert_array_equal(block.right, q_h)
    q_h[0] += 1.0
    assert block.right[0, 0] != q_h[0, 0]  # a copy


def test_far_apart_uavs_take_m_l_slots_on_the_layered_path():
    """UAVs 300 m apart never meet: m = m_L, the out leg is the layered path, the search tried m_L
    once, and the fly-out, mirrored, passes the exact checker."""
    sc = tiny(K=2, N=11, spacing=300.0)
    q_h = sc.uav_start_m.T.copy()
    q_h[0:2] += [[25.0, -15.0], [20.0, 30.0]]
    found = fewest_slots(sc, q_h, Settings(), Observer())
    m = lower_bound_m(sc, q_h)
    assert found.m == found.m_l == m and found.back is None  # V_A = V_D: the return leg is the mirror
    assert found.out.source == LegSource.LAYERED and found.out.q.shape == (3, 2, m - 1)
    info = found.report.info
    assert [a.m for a in info.attempts] == [m] and info.attempts[0].feasible and info.m_k == slots_needed(sc, q_h).tolist()
    q = np.repeat(q_h[:, :, None], sc.N + 2, axis=2)  # hover at q_h between the legs
    q[:, :, 0] = q[:, :, -1] = sc.uav_start_m.T
    q[:, :, 1:m] = found.out.q
    q[:, :, sc.N + 2 - m:sc.N + 1] = found.out.q[:, :, ::-1]
    assert check(sc, q, np.full((2, sc.N + 2), sc.p_max_w)).ok


def test_hover_points_out_of_reach_name_the_stage_and_the_slots_needed():
    sc = tiny(K=2, N=5)
    q_h = sc.uav_start_m.T.copy()
    q_h[0, 1] += 10.5 * sc.v_level_mps * sc.slot_s  # m_L = 11 > ceil(5 / 2) = 3
    with pytest.raises(InfeasibleScenarioError) as err:
        fewest_slots(sc, q_h, Settings(), Observer())
    text = str(err.value)
    assert "stage 'fewest slots'" in text and "m_L = 11" in text and "ceil(N/2) = 3" in text
    assert "use slots >= 21" in text and "\n" not in text
