"""Rates (tpc.model.rates, model §3) against an independent loop reference; residual scaling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from helpers import RTOL_SAME_FORMULA, hover_at_start, seed_k4, tiny
from tpc.model import channel
from tpc.model import rates as model


def reference_rates_bps_hz(q, p_w, bs_m, gain_1m_db, noise_psd_dbm_per_hz, bandwidth_hz):
    """Model §3 written out per (k, t), with its own unit conversions (no tpc.core.units)."""
    g0 = 10.0 ** (gain_1m_db / 10.0)
    noise_w = 10.0 ** (noise_psd_dbm_per_hz / 10.0) * 1e-3 * bandwidth_hz
    K, T = p_w.shape
    out = np.zeros((K, T))
    for t in range(T):
        for k in range(K):
            def gain(j):
                d2 = sum((q[i, j, t] - bs_m[k, i]) ** 2 for i in range(3))
                return g0 / d2
            signal = p_w[k, t] * gain(k)
            interference = sum(p_w[j, t] * gain(j) for j in range(K) if j != k)
            out[k, t] = math.log1p(signal / (noise_w + interference)) / math.log(2.0)
    return out


@st.composite
def rate_points(draw):
    """Random UAV positions in the seed's region (z in [100, 200] m), BSs on the ground, powers in
    [0, P_max] including exact zeros and tiny values."""
    K = draw(st.integers(1, 5))
    T = draw(st.integers(1, 4))
    xy = draw(hnp.arrays(float, (2, K, T), elements=st.floats(-1000.0, 1000.0)))
    z = draw(hnp.arrays(float, (1, K, T), elements=st.floats(100.0, 200.0)))
    bs_xy = draw(hnp.arrays(float, (K, 2), elements=st.floats(-1000.0, 1000.0)))
    # Powers below 1e-200 W become 0: the reference's watt-scale signal would underflow there.
    power = st.floats(0.0, 1.0).map(lambda v: 0.0 if v < 1e-200 else v)
    p = draw(hnp.arrays(float, (K, T), elements=power))
    return np.concatenate([xy, z]), p, np.concatenate([bs_xy, np.zeros((K, 1))], axis=1)


@given(rate_points())
@example((  # a weak link (1e-6 W, and a subnormal-ish 1e-300 W) under a strong interferer
    np.array([[[0.0, 0.0], [200.0, 200.0]], [[0.0, 0.0], [0.0, 0.0]], [[100.0, 100.0], [100.0, 100.0]]]),
    np.array([[1e-6, 1e-300], [1.0, 1.0]]),
    np.array([[150.0, 0.0, 0.0], [200.0, 0.0, 0.0]]),
))
def test_rates_match_loop_reference(point):
    """Property: tpc.model.rates rates equal the per-(k, t) loop reference of model §3, rtol 1e-10,
    also for weak links under strong interference (relative, not only absolute, accuracy)."""
    q, p, bs = point
    sc = seed_k4()
    got = model.rates_nats(q, p, sc.gamma0_per_w, bs) / math.log(2.0)
    want = reference_rates_bps_hz(q, p, bs, sc.gain_1m_db, sc.noise_psd_dbm_per_hz, sc.bandwidth_hz)
    np.testing.assert_allclose(got, want, rtol=RTOL_SAME_FORMULA, atol=0.0)
    assert np.all(got >= 0.0)


def test_rates_reference_on_seed_scenario():
    sc = seed_k4()
    q, p = hover_at_start(sc, power_w=1.0)
    got = model.rates_bps_hz(sc, q, p)
    want = reference_rates_bps_hz(q, p, sc.bs_m, -50.0, -160.0, 1e7)
    np.testing.assert_allclose(got, want, rtol=RTOL_SAME_FORMULA)
    np.testing.assert_allclose(model.sum_rate_bps_hz(sc, q, p), want.sum(axis=0), rtol=RTOL_SAME_FORMULA)


def test_single_uav_above_its_bs():
    """K = 1, UAV 100 m straight above its BS at 1 W: SNR = 1e7 / 1e4 = 1e3."""
    sc = tiny(K=1, N=1, z=100.0, bs_m=[[0.0, 0.0, 0.0]])
    q = np.array([0.0, 0.0, 100.0])[:, None, None].repeat(3, axis=2)  # [3, 1, 3]
    p = np.ones((1, 3))
    np.testing.assert_allclose(model.rates_bps_hz(sc, q, p), math.log2(1001.0), rtol=1e-13)
    np.testing.assert_allclose(channel.sq_distances_m2(q, sc.bs_m), 1e4, rtol=1e-15)


def test_rates_zero_power_and_interference_only():
    sc = tiny(K=2, N=1)
    q, p = hover_at_start(sc, power_w=1.0)
    p[0] = 0.0
    r = model.rates_bps_hz(sc, q, p)
    assert np.all(r[0] == 0.0)
    # UAV 1 alone: no interference from the silent UAV 0.
    alone = model.rates_bps_hz(tiny(K=1, N=1, uav_start_m=[sc.uav_start_m[1].tolist()],
                                    bs_m=[sc.bs_m[1].tolist()]), q[:, 1:], p[1:])
    np.testing.assert_allclose(r[1], alone[0], rtol=1e-14)


def test_interference_lowers_rate():
    sc = tiny(K=2, N=1, spacing=30.0)
    q, p = hover_at_start(sc, power_w=1.0)
    quiet = p.copy()
    quiet[1] = 0.0
    assert np.all(model.rates_bps_hz(sc, q, p)[0] < model.rates_bps_hz(sc, q, quiet)[0])


def test_residuals_name_the_free_slots_they_check():
    """Issue 28, names: residuals' keyword for the decision slots is ``free_slots`` ("free" is
    always slots; the UAVs a group step moves are ``moving_uavs``); the fixed end slots are out."""
    sc = tiny(K=2, N=2)
    q, p = hover_at_start(sc)
    q[2, :, 0] = sc.h_max_m + 50.0  # the start slot above the ceiling: not a decision slot
    assert model.residuals(sc, q, p, free_slots=slice(1, sc.N + 1)).altitude < 0.0
    assert model.residuals(sc, q, p).altitude > 0.0
    with pytest.raises(TypeError):
        model.residuals(sc, q, p, free=slice(1, sc.N + 1))


def test_residuals_are_relative():
    sc = tiny(K=2, N=2)
    q, p = hover_at_start(sc)
    q[0, 0, 1] += 2.0 * sc.v_level_mps * sc.slot_s  # level step twice the limit, out and back
    p[1, 2] = 1.5 * sc.p_max_w
    r = model.residuals(sc, q, p, free_slots=slice(1, sc.N + 1))
    assert r.speed_level == pytest.approx(1.0, rel=1e-12)
    assert r.power == pytest.approx(0.5, rel=1e-12)
    assert r.altitude == pytest.approx(-50.0 / 200.0, rel=1e-12)
    assert r.worst() == r.speed_level
