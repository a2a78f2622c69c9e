"""tpc.model.channel: the channel gain gamma0 / d^2 computed in one place (issue 28 item 4)."""

from __future__ import annotations

import re

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import REPO_ROOT, seed_k4
from tpc.model import channel


def test_gains_are_gamma0_over_squared_distance():
    sc = seed_k4()
    q = np.random.default_rng(0).uniform(-500.0, 900.0, (3, sc.K, 7))
    d = np.array([[[np.sum((q[:, j, t] - sc.bs_m[k]) ** 2) for t in range(7)] for k in range(sc.K)]
                  for j in range(sc.K)])
    np.testing.assert_allclose(channel.sq_distances_m2(q, sc.bs_m), d, rtol=1e-14)
    assert np.array_equal(channel.gains_per_w(sc, q), sc.gamma0_per_w / channel.sq_distances_m2(q, sc.bs_m))
    assert channel.scaled_gain(sc, 100.0) == sc.gamma0_per_w * sc.p_max_w / 100.0**2


@settings(max_examples=50, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1))
def test_gain_bounds_hold_every_point_of_the_box(seed):
    """g_lo <= gamma0 / d^2 <= g_up for points drawn in each UAV's box, equality at a point box."""
    rng = np.random.default_rng(seed)
    K, B = 3, 4
    bs = rng.uniform(-300.0, 300.0, (K, 3))
    bs[:, 2] = 0.0
    lo = rng.uniform(-400.0, 400.0, (B, 3, K))
    hi = lo + rng.uniform(0.0, 200.0, (B, 3, K))
    g_up, g_lo = channel.gain_bounds(lo, hi, bs, 2.5e9)
    for b in range(B):
        x = lo[b][:, :, None] + rng.uniform(0.0, 1.0, (3, K, 16)) * (hi[b] - lo[b])[:, :, None]  # [3, K, 16]
        g = 2.5e9 / channel.sq_distances_m2(x, bs)  # [j, k, 16]
        assert np.all(g <= g_up[b][:, :, None] * (1 + 1e-12)) and np.all(g >= g_lo[b][:, :, None] * (1 - 1e-12))
    up, low = channel.gain_bounds(lo, lo, bs, 2.5e9)
    np.testing.assert_allclose(up, low, rtol=1e-12)


def test_gain_bound_of_a_box_that_reaches_the_bs_is_infinite_without_a_warning():
    """A box containing its BS has no finite upper gain bound: g_up is inf (a valid bound), with no
    overflow warning, and the lower bound stays finite and positive."""
    import warnings

    bs = np.array([[0.0, 0.0, 0.0]])
    lo, hi = np.full((1, 3, 1), -10.0), np.full((1, 3, 1), 10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g_up, g_lo = channel.gain_bounds(lo, hi, bs, 2.5e9)
    assert np.isposinf(g_up).all() and np.isfinite(g_lo).all() and (g_lo > 0).all()


def test_no_other_module_computes_the_gain():
    """Outside tpc/model/channel.py no module of tpc/ divides gamma0 by a distance or scales it by
    P_max / L^2 (the exact rates keep their own gamma0 p / d order, in tpc/model/rates.py)."""
    pattern = re.compile(r"gamma0_per_w\s*/|gamma0_per_w\s*\*\s*\w+\.p_max_w")
    found = [f"{path.relative_to(REPO_ROOT)}:{i}" for path in sorted((REPO_ROOT / "tpc").rglob("*.py"))
             if path.name != "channel.py"
             for i, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]
    assert found == []
