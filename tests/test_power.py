"""The power polish (tpc.algorithms.power): exact gradient, box-feasible and per-slot monotone
output, and the known optimum of a single link."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tests.helpers import coord_m as coord
from tests.helpers import fraction as frac
from tests.helpers import tiny
from tpc.model import channel
from tpc.model import rates as model
from tpc.algorithms.power import _gradient, polish_power


def _gains(sc, q):
    return channel.gains_per_w(sc, q)


def _slot_sum_rate_nats(sc, q, p):
    return model.rates_nats(q, p, sc.gamma0_per_w, sc.bs_m).sum(axis=0)


@settings(max_examples=25)
@given(K=st.integers(1, 4), T=st.integers(1, 5), data=st.data())
def test_polish_is_box_feasible_and_never_lowers_a_slot(K, T, data):
    """Property: for any positions and powers in [0, P_max], every slot's exact sum rate after the
    polish is at least its rate before, and the powers stay in [0, P_max]."""
    sc = tiny(K=K, N=4)
    xy = data.draw(arrays(float, (2, K, T), elements=coord))
    z = data.draw(arrays(float, (1, K, T), elements=st.floats(100.0, 200.0)))
    q = np.concatenate([xy, z])
    p = data.draw(arrays(float, (K, T), elements=frac)) * sc.p_max_w
    out = polish_power(sc, q, p, steps=30)
    assert out.shape == p.shape
    assert np.all(out >= 0.0) and np.all(out <= sc.p_max_w)
    before, after = _slot_sum_rate_nats(sc, q, p), _slot_sum_rate_nats(sc, q, out)
    assert np.all(after >= before - 1e-12 * np.abs(before))


def test_gradient_matches_central_differences():
    sc = tiny(K=3, N=4)
    rng = np.random.default_rng(5)
    q = np.concatenate([rng.uniform(-100, 300, (2, 3, 4)), rng.uniform(100, 200, (1, 3, 4))])
    p = rng.uniform(0.2, 0.8, (3, 4))
    g = _gains(sc, q)
    grad = _gradient(sc, g, p)
    h = 1e-6
    for j in range(3):
        e = np.zeros_like(p)
        e[j] = h
        fd = (_slot_sum_rate_nats(sc, q, p + e) - _slot_sum_rate_nats(sc, q, p - e)) / (2 * h)
        np.testing.assert_allclose(grad[j], fd, rtol=1e-5)


def test_single_link_goes_to_full_power():
    """Alone, the rate grows with power, so the optimum is P_max in every slot."""
    sc = tiny(K=1, N=4)
    q = np.array([[[40.0, 0.0, 300.0]], [[60.0, 0.0, 0.0]], [[100.0, 150.0, 200.0]]])
    out = polish_power(sc, q, np.full((1, 3), 0.01 * sc.p_max_w), steps=20)
    np.testing.assert_array_equal(out, np.full((1, 3), sc.p_max_w))


def test_strong_cross_interference_switches_a_link_off():
    """Two UAVs each right above the OTHER's BS (and far from their own): either link alone is
    worth more than both together, so from equal powers the polish ends at one link off, with
    the other at P_max; its sum rate beats both links on."""
    sc = tiny(K=2, N=4, bs_m=[[0.0, 0.0, 0.0], [50.0, 0.0, 0.0]], uav_start_m=[[0.0, 0.0, 150.0], [100.0, 0.0, 150.0]])
    q = np.array([[[50.0], [0.0]], [[0.0], [0.0]], [[100.0], [100.0]]])  # UAV 0 above BS 1 and vice versa
    out = polish_power(sc, q, np.array([[0.6], [0.5]]) * sc.p_max_w, steps=200)
    assert sorted(out[:, 0].tolist()) == [0.0, sc.p_max_w]
    both = _slot_sum_rate_nats(sc, q, np.full((2, 1), sc.p_max_w))
    assert _slot_sum_rate_nats(sc, q, out)[0] > both[0]


def test_zero_steps_returns_the_clipped_input():
    sc = tiny(K=2, N=4)
    q = np.zeros((3, 2, 2)) + np.array([0.0, 0.0, 150.0])[:, None, None]
    q[0, 1] = 100.0
    p = np.array([[0.5, 2.0], [-1.0, 0.3]])
    np.testing.assert_array_equal(polish_power(sc, q, p, steps=0), np.clip(p, 0.0, sc.p_max_w))


def test_best_on_off_is_the_brute_force_best_pattern():
    import itertools

    from tpc.algorithms.power import best_on_off

    sc = tiny(K=3, N=4, bs_m=[[0.0, 0.0, 0.0], [60.0, 0.0, 0.0], [0.0, 70.0, 0.0]],
              uav_start_m=[[0.0, 0.0, 150.0], [100.0, 0.0, 150.0], [0.0, 100.0, 150.0]])
    q = np.array([[[60.0], [0.0], [10.0]], [[0.0], [70.0], [5.0]], [[100.0], [100.0], [100.0]]])
    rate, p = best_on_off(sc, q)
    brute = max(model.sum_rate_bps_hz(sc, q, np.array(pat, float)[:, None] * sc.p_max_w)[0]
                for pat in itertools.product([0, 1], repeat=3) if any(pat))
    assert rate == pytest.approx(brute, rel=1e-12)
    assert set(np.unique(p)) <= {0.0, sc.p_max_w}
    assert model.sum_rate_bps_hz(sc, q, p)[0] == pytest.approx(rate, rel=1e-12)


def test_on_off_starts_find_the_two_link_time_sharing_optimum():
    """A two-link layout (draw 2 of the K x P_max grid sweep at 1 W) on which the full-power hover
    SCA keeps both links on although one link alone is worth far more: with the on/off starts
    the hover sum rate reaches at least the best on/off pattern at the initial guess."""
    from replication.common import seed_scenario
    from tpc.algorithms.power import best_on_off
    from tpc.model.observe import Observer
    from tpc.algorithms.hover import find_hover_points, initial_hover_guess
    from tpc.model.settings import Settings
    from tpc.sweep import draw_layout

    base = seed_scenario()
    starts, bss = draw_layout(2025, 2, 2, {"bs_square_m": 800.0, "start_spacing_m": 30.0}, base.h_min_m)
    sc = base.replace(uav_start_m=starts.tolist(), bs_m=bss.tolist(), name="grid-k2-draw2")
    plain, _ = find_hover_points(sc, Settings(hover_on_off_starts=False), Observer())
    hp, rep = find_hover_points(sc, Settings(), Observer())
    target, _ = best_on_off(sc, initial_hover_guess(sc))
    assert plain.sum_rate_bps_hz < 0.9 * target  # the defect the starts fix
    assert hp.sum_rate_bps_hz >= target * (1 - 1e-6)
    assert rep.info.on_off_start is not None and sum(rep.info.on_off_start) == 1


def test_greedy_on_off_above_the_exhaustive_limit_never_loses_to_all_on():
    from tpc.algorithms.power import EXHAUSTIVE_ON_OFF_MAX_K, best_on_off

    K = EXHAUSTIVE_ON_OFF_MAX_K + 1
    sc = tiny(K=K, N=4, spacing=30.0)
    rng = np.random.default_rng(2)
    q = np.concatenate([rng.uniform(0, 400, (2, K, 1)), np.full((1, K, 1), 120.0)])
    rate, p = best_on_off(sc, q)
    assert rate >= model.sum_rate_bps_hz(sc, q, np.full((K, 1), sc.p_max_w))[0]
    assert model.sum_rate_bps_hz(sc, q, p)[0] == pytest.approx(rate, rel=1e-12) and np.any(p > 0)
