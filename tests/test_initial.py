"""tpc.algorithms.initial: the layered cruise altitudes and the layered full-speed path from the
start to the hover point (seed §V.B, model §6)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import seed_k4, tiny
from tpc.algorithms.initial import LAYER_READINGS, layer_altitudes_m, layered_path
from tpc.algorithms.slots import slots_needed


def _hover(sc, rng):
    """Random hover points [3, K] within 250 m of the starts and inside the altitude band."""
    q_h = sc.uav_start_m.T.copy()
    q_h[0:2] += rng.uniform(-250.0, 250.0, (2, sc.K))
    q_h[2] = rng.uniform(sc.h_min_m, sc.h_max_m, sc.K)
    return q_h


def _steps_within_limits(sc, q, rtol=1e-12):
    step = np.diff(q, axis=2)
    level = sc.v_level_mps * sc.slot_s * (1 + rtol)
    return (np.all(np.hypot(step[0], step[1]) <= level)
            and np.all(step[2] <= sc.v_ascend_mps * sc.slot_s * (1 + rtol) + 1e-9)
            and np.all(-step[2] <= sc.v_descend_mps * sc.slot_s * (1 + rtol) + 1e-9))


def test_ascend_reading_climbs_every_uav_and_h_min_reading_is_unchanged():
    from tpc.algorithms.initial import layer_altitudes_m

    sc = seed_k4()
    q_h = np.array([[300.0, 100.0, 700.0, 100.0], [0.0, 600.0, 700.0, 800.0], [100.0] * 4])
    low, up = layer_altitudes_m(sc, q_h), layer_altitudes_m(sc, q_h, "ascend")
    dist = np.linalg.norm(q_h[0:2] - sc.uav_start_m.T[0:2], axis=0)
    np.testing.assert_allclose(low, sc.h_min_m + np.argsort(np.argsort(dist)) * sc.d_min_m)  # the solver's
    assert np.all(up > sc.uav_start_m[:, 2].max())  # every UAV first ascends
    np.testing.assert_allclose(up - low, sc.d_min_m)
    with pytest.raises(ValueError, match="layer reading"):
        layer_altitudes_m(sc, q_h, "high")
    assert layer_altitudes_m(sc.replace(h_max_m=170.0), q_h, "ascend") is None  # 120 + 3 x 20 > 170


def test_layers_are_d_min_apart_and_the_longest_flight_flies_highest():
    sc = tiny(K=3, N=20, h_max_m=200.0)
    start = sc.uav_start_m.T
    q_h = start.copy()
    q_h[0] += [90.0, 10.0, 50.0]  # horizontal distances 90, 10, 50 m
    np.testing.assert_allclose(layer_altitudes_m(sc, q_h), [140.0, 100.0, 120.0])
    tie = start.copy()
    tie[0] += 30.0  # equal distances: the UAV order breaks the tie (a stable sort)
    np.testing.assert_allclose(layer_altitudes_m(sc, tie), [100.0, 120.0, 140.0])
    assert LAYER_READINGS == ("h_min", "ascend")


def test_no_layers_when_they_do_not_fit_or_the_flight_is_level():
    sc = tiny(K=3, N=20)  # band [100, 200], d_min 20: 3 layers fit
    q_h = sc.uav_start_m.T.copy()
    assert layer_altitudes_m(sc, q_h) is not None
    assert layer_altitudes_m(sc.replace(d_min_m=60.0, slot_s=None), q_h) is None  # 100 + 2 x 60 > 200
    fixed = tiny(K=3, N=20, h_min_m=150.0, h_max_m=150.0)
    assert fixed.level_flight and layer_altitudes_m(fixed, fixed.uav_start_m.T.copy()) is None


@pytest.mark.parametrize("seed", range(6))
def test_layered_path_goes_from_start_to_hover_within_the_limits(seed):
    """From the start (slot 0) to q_h (slot m) in m >= m_k slots: every step within the level and
    vertical speed limits, every altitude in the band, full level speed until above the hover point."""
    rng = np.random.default_rng(seed)
    sc = tiny(K=3, N=40, v_ascend_mps=5.0, v_descend_mps=3.0, spacing=120.0)
    q_h = _hover(sc, rng)
    m = int(slots_needed(sc, q_h).max()) + int(rng.integers(0, 4))
    layers = layer_altitudes_m(sc, q_h)
    for lay in (layers, None):
        q = layered_path(sc, q_h, m, lay)
        assert q.shape == (3, sc.K, m + 1)
        np.testing.assert_array_equal(q[:, :, 0], sc.uav_start_m.T)
        np.testing.assert_array_equal(q[:, :, m], q_h)
        assert _steps_within_limits(sc, q)
        assert np.all(q[2] >= sc.h_min_m) and np.all(q[2] <= sc.h_max_m)
        dist = np.linalg.norm(q_h[0:2] - sc.uav_start_m.T[0:2], axis=0)
        flown = np.linalg.norm(q[0:2] - sc.uav_start_m.T[0:2, :, None], axis=0)  # [K, m+1]
        full = np.minimum(np.arange(m + 1)[None, :] * sc.v_level_mps * sc.slot_s, dist[:, None])
        np.testing.assert_allclose(flown, full, rtol=1e-12, atol=1e-9)  # straight at full speed, then waits


def test_layered_path_cruises_at_its_layer_when_there_is_time():
    """A long leg: each UAV climbs to its layer, cruises there, and descends to the hover altitude at
    the end; without layers the altitude moves straight from start to hover altitude."""
    sc = tiny(K=2, N=80, z=100.0)
    q_h = sc.uav_start_m.T.copy()
    q_h[0] += [400.0, 300.0]
    q_h[2] = [110.0, 105.0]
    m = 30
    layers = layer_altitudes_m(sc, q_h)
    np.testing.assert_allclose(layers, [120.0, 100.0])
    q = layered_path(sc, q_h, m, layers)
    assert np.allclose(q[2, 0, 10:20], 120.0) and np.allclose(q[2, 1, 10:20], 100.0)
    straight = layered_path(sc, q_h, m, None)
    np.testing.assert_allclose(straight[2], sc.uav_start_m.T[2][:, None] + (q_h[2] - 100.0)[:, None]
                               * np.arange(m + 1)[None, :] / m, atol=1e-12)


def test_a_uav_already_above_its_hover_point_stays_there_horizontally():
    sc = tiny(K=2, N=30)
    q_h = sc.uav_start_m.T.copy()
    q_h[2] = [150.0, 170.0]
    m = int(slots_needed(sc, q_h).max())
    assert m == int(np.ceil(20.0 / (sc.v_ascend_mps * sc.slot_s)))  # the climb of 20 m sets m
    q = layered_path(sc, q_h, m, None)
    np.testing.assert_array_equal(q[0:2], np.repeat(q_h[0:2, :, None], m + 1, axis=2))
    assert _steps_within_limits(sc, q)


def test_the_seed_scenario_s_layers_are_in_the_band():
    sc = seed_k4()
    q_h = sc.uav_start_m.T.copy()
    q_h[0] += [100.0, 200.0, 300.0, 400.0]
    layers = layer_altitudes_m(sc, q_h)
    np.testing.assert_allclose(np.sort(layers), sc.h_min_m + sc.d_min_m * np.arange(sc.K))
    assert layers[3] == layers.max()
