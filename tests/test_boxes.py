"""tpc.certify.boxes: the bounds of the branch and bound, against an independent evaluation of the
weighted sum rate at random points of each box: the mixed-monotonic bound, the concave bound and
the box reduction never cut off a point above its target."""

from __future__ import annotations

import numpy as np
import pytest

from tpc.certify.boxes import concave_bound, rate_upper_bound, reduce_boxes, slot_value_bits


def _value_bits(g: np.ndarray, p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """sum_k w_k log2(1 + g_kk p_k / (1 + sum_{j != k} g_jk p_j)) per row, written out by loops."""
    B, K = p.shape
    out = np.zeros(B)
    for b in range(B):
        for k in range(K):
            interference = sum(g[b, j, k] * p[b, j] for j in range(K) if j != k)
            out[b] += w[k] * np.log2(1.0 + g[b, k, k] * p[b, k] / (1.0 + interference))
    return out


def _boxes(seed: int, B: int = 40, K: int = 3):
    """B random boxes: gains g_lo <= g_up [B, K, K] (strong own links, weaker cross links),
    powers p_lo <= p_hi [B, K] in [0, 1] W, weights w [K]."""
    rng = np.random.default_rng(seed)
    g_lo = 10.0 ** rng.uniform(0.0, 3.0, (B, K, K))
    g_lo[:, np.arange(K), np.arange(K)] *= 30.0
    g_up = g_lo * rng.uniform(1.0, 3.0, (B, K, K))
    a, b = rng.uniform(0.0, 1.0, (2, B, K))
    p_lo, p_hi = np.minimum(a, b), np.maximum(a, b)
    return g_lo, g_up, p_lo, p_hi, rng.uniform(0.5, 2.0, K), rng


def _inside(rng, g_lo, g_up, p_lo, p_hi, n):
    """n random points of each box: gains and powers, [n * B, ...]."""
    t = rng.uniform(0.0, 1.0, (n,) + g_lo.shape)
    s = rng.uniform(0.0, 1.0, (n,) + p_lo.shape)
    g = (g_lo + t * (g_up - g_lo)).reshape((-1,) + g_lo.shape[1:])
    p = (p_lo + s * (p_hi - p_lo)).reshape((-1,) + p_lo.shape[1:])
    return g, p


@pytest.mark.parametrize("seed", range(3))
def test_slot_value_is_the_weighted_sum_rate(seed):
    g_lo, _, p_lo, _, w, _ = _boxes(seed)
    np.testing.assert_allclose(slot_value_bits(g_lo, p_lo, w), _value_bits(g_lo, p_lo, w), rtol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_the_mixed_monotonic_bound_is_above_every_point_of_its_box(seed):
    g_lo, g_up, p_lo, p_hi, w, rng = _boxes(seed)
    bound = rate_upper_bound(g_up, g_lo, p_lo, p_hi, w)
    g, p = _inside(rng, g_lo, g_up, p_lo, p_hi, 50)
    values = _value_bits(g, p, w).reshape(50, -1)
    assert np.all(values <= bound[None, :] * (1 + 1e-12))
    corner = np.array(p_lo)
    np.testing.assert_allclose(rate_upper_bound(g_lo, g_lo, corner, corner, w), _value_bits(g_lo, corner, w),
                               rtol=1e-12)  # a degenerate box: the exact value


@pytest.mark.parametrize("seed", range(4))
def test_the_concave_bound_is_above_every_point_and_tight_on_a_point_box(seed):
    g_lo, _, p_lo, p_hi, w, rng = _boxes(seed)
    g = g_lo  # the concave bound is over the power box (gains as the bounds give them)
    bound, x = concave_bound(g, g, p_lo, p_hi, w)
    _, p = _inside(rng, g, g, p_lo, p_hi, 50)
    values = _value_bits(np.tile(g, (50, 1, 1)), p, w).reshape(50, -1)
    assert np.all(values <= bound[None, :] + 1e-9 * np.abs(bound[None, :]))
    assert np.all(x >= p_lo - 1e-15) and np.all(x <= p_hi + 1e-15)  # its point is in the box
    point, _ = concave_bound(g, g, p_lo, p_lo.copy(), w)
    np.testing.assert_allclose(point, _value_bits(g, p_lo, w), rtol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_a_reduced_box_keeps_every_point_above_the_target(seed):
    g_lo, g_up, p_lo, p_hi, w, rng = _boxes(seed)
    g = g_lo
    n = 200
    _, p = _inside(rng, g, g, p_lo, p_hi, n)
    values = _value_bits(np.tile(g, (n, 1, 1)), p, w).reshape(n, -1)  # [n, B]
    target = np.quantile(values, 0.7, axis=0)  # most boxes lose a part, none all of it
    lo, hi, empty = reduce_boxes(g, g, p_lo, p_hi, w, target)
    assert np.all(lo >= p_lo) and np.all(hi <= p_hi) and np.all(lo <= hi)
    pts = p.reshape(n, -1, p_lo.shape[1])
    above = values > target[None, :]
    kept = np.all((pts >= lo[None] - 1e-12) & (pts <= hi[None] + 1e-12), axis=2)
    assert np.all(kept[above])  # no point above the target was cut
    assert not np.any(empty & above.any(axis=0))  # a box called empty has no such point
    assert np.any((lo > p_lo) | (hi < p_hi))  # and the reduction did cut somewhere
    _, _, all_cut = reduce_boxes(g, g, p_lo, p_hi, w, rate_upper_bound(g, g, p_lo, p_hi, w) + 1.0)
    assert np.all(all_cut)  # a target above the bound empties every box
