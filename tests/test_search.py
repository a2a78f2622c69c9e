"""tpc.certify.search: the branch and bound over power boxes (fixed positions) and position boxes,
against a brute-force grid of the power box and the closed form of a single link."""

from __future__ import annotations

import numpy as np
import pytest

from tpc.certify.search import best_per_instance, branch_and_bound

BS = np.array([[0.0, 0.0, 0.0], [120.0, 0.0, 0.0]])  # [K, 3]
GAMMA0 = 1e7  # 1/W at 1 m: -50 dB over a 1e-12 W noise floor
P_MAX = 1.0


def _value(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Sum rate (bit/s/Hz) of positions x [3, K] at powers p [B, K]: gains gamma0 / d^2, by loops."""
    K = x.shape[1]
    g = np.array([[GAMMA0 / np.sum((x[:, j] - BS[k]) ** 2) for k in range(K)] for j in range(K)])
    out = np.zeros(p.shape[0])
    for k in range(K):
        interference = sum(g[j, k] * p[:, j] for j in range(K) if j != k)
        out += np.log2(1.0 + g[k, k] * p[:, k] / (1.0 + interference))
    return out


def _positions(seed: int) -> np.ndarray:
    """Two UAVs [3, K] at 100-150 m over the BSs' neighbourhood (strong interference somewhere)."""
    rng = np.random.default_rng(seed)
    x = np.empty((3, 2))
    x[0:2] = rng.uniform(-60.0, 180.0, (2, 2))
    x[2] = rng.uniform(100.0, 150.0, 2)
    return x


def _grid(x: np.ndarray, n: int = 201) -> float:
    t = np.linspace(0.0, P_MAX, n)
    pp = np.stack(np.meshgrid(t, t, indexing="ij"), axis=-1).reshape(-1, 2)
    return float(_value(x, pp).max())


@pytest.mark.parametrize("seed", range(5))
def test_power_optimum_is_certified_against_a_grid(seed):
    x = _positions(seed)[None]  # [I = 1, 3, K]
    tol = 1e-3
    res = branch_and_bound(x, x, BS, GAMMA0, P_MAX, np.ones(2), tol=tol)
    best = _grid(x[0])
    assert res.limited_by == "tolerance" and res.open_boxes.tolist() == [0]
    assert res.upper_bps_hz[0] >= best - 1e-12  # a bound above every grid point
    assert res.lower_bps_hz[0] >= best - tol and res.lower_bps_hz[0] <= res.upper_bps_hz[0]
    assert res.upper_bps_hz[0] - res.lower_bps_hz[0] <= tol + 1e-12
    assert _value(x[0], res.powers_w)[0] == pytest.approx(res.lower_bps_hz[0], rel=1e-12)  # attained there
    assert np.all(res.powers_w >= 0.0) and np.all(res.powers_w <= P_MAX)
    np.testing.assert_array_equal(res.positions_m, x)


def test_a_box_budget_stops_the_search_with_a_valid_bound():
    x = _positions(1)[None]
    res = branch_and_bound(x, x, BS, GAMMA0, P_MAX, np.ones(2), tol=1e-9, max_boxes=8, batch=2)
    assert res.limited_by == "box_limit" and res.open_boxes[0] > 0
    assert res.upper_bps_hz[0] >= _grid(x[0]) - 1e-12 and res.boxes >= 8


def test_instances_are_searched_at_once_and_deterministically():
    x = np.stack([_positions(s) for s in range(3)])
    a = branch_and_bound(x, x, BS, GAMMA0, P_MAX, np.ones(2), tol=1e-3)
    b = branch_and_bound(x, x, BS, GAMMA0, P_MAX, np.ones(2), tol=1e-3)
    np.testing.assert_array_equal(a.upper_bps_hz, b.upper_bps_hz)
    np.testing.assert_array_equal(a.powers_w, b.powers_w)
    for i in range(3):
        assert a.upper_bps_hz[i] >= _grid(x[i]) - 1e-12


def test_a_single_link_over_a_position_box_reaches_its_closest_point():
    """K = 1, the UAV anywhere in a box: the maximum is at full power at the box's point nearest
    the BS, log2(1 + gamma0 P_max / d_min^2)."""
    bs = np.array([[200.0, 50.0, 0.0]])
    xlo = np.array([[[0.0], [0.0], [100.0]]])
    xhi = np.array([[[150.0], [80.0], [130.0]]])
    d2 = (200.0 - 150.0) ** 2 + 0.0 + 100.0 ** 2  # nearest point (150, 50, 100)
    exact = np.log2(1.0 + GAMMA0 * P_MAX / d2)
    res = branch_and_bound(xlo, xhi, bs, GAMMA0, P_MAX, np.ones(1), tol=1e-4, relative=True)
    assert res.upper_bps_hz[0] >= exact * (1 - 1e-12)
    assert res.lower_bps_hz[0] >= exact * (1 - 1e-4) and res.lower_bps_hz[0] <= exact * (1 + 1e-12)
    assert np.all(res.positions_m[0] >= xlo[0] - 1e-12) and np.all(res.positions_m[0] <= xhi[0] + 1e-12)


def test_best_per_instance_keeps_the_best_row_and_the_earliest_of_ties():
    inst = np.array([2, 0, 2, 0, 2, 5])
    value = np.array([1.0, 3.0, 4.0, 3.0, 4.0, -1.0])
    ii, rows = best_per_instance(inst, value, 6)
    assert ii.tolist() == [0, 2, 5] and rows.tolist() == [1, 2, 5]
