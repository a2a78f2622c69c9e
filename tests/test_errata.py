"""Errata of the seed report and its authors' code that a test can demonstrate (REPLICATION.md)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from tests.helpers import seed_k4, tiny
from tpc import model
from tpc.algorithms.initial import layered_path
from tpc.algorithms.slots import lower_bound_m, slots_needed
from tpc.convex import linearised_separation_m2


def test_linearisation_without_the_norm_term_admits_collisions():
    """Erratum 3: the authors' code uses 2 (q_bar_k - q_bar_j)^T (q_k - q_j) >= d_min^2, dropping
    -||q_bar_k - q_bar_j||^2. At q = q_bar with the UAVs 15 m apart (< d_min = 20 m) that
    constraint holds (2 * 225 = 450 >= 400), so it admits collisions; eq. 17 as printed rejects it."""
    d_min = 20.0
    q = np.zeros((3, 2, 1))
    q[0, 1, 0] = 15.0
    j, k = 0, 1
    db = q[:, k, 0] - q[:, j, 0]
    code_lhs = 2.0 * db @ (q[:, k, 0] - q[:, j, 0])
    assert code_lhs >= d_min**2  # the code's constraint is satisfied ...
    assert np.linalg.norm(db) < d_min  # ... by a colliding pair
    assert linearised_separation_m2(q, q)[0, 0] < d_min**2  # eq. 17 rejects it


def test_hover_problem_is_not_concave():
    """Erratum 6: problem (10) is not convex. Along UAV 1's hover position (others fixed at their
    BSs at P_max) the sum rate at the midpoint of two feasible points is below the chord."""
    sc = seed_k4()
    q = sc.bs_m.T.copy()[:, :, None]
    q[2] = sc.h_min_m
    p = np.full((sc.K, 1), sc.p_max_w)
    vals = []
    for dx in (300.0, 900.0, 600.0):
        qq = q.copy()
        qq[0, 0, 0] = sc.bs_m[0, 0] + dx
        vals.append(model.sum_rate_bps_hz(sc, qq, p)[0])
    assert vals[2] < (vals[0] + vals[1]) / 2


coord = st.floats(-400.0, 400.0, allow_nan=False)


@given(st.tuples(coord, coord, st.floats(100.0, 200.0)))
def test_closed_form_m_l_is_the_relaxed_minimum(target):
    """Erratum 7: no bisection is needed for the collision-free relaxation of (12). With m_k
    steps the straight full-speed path (layered_path) reaches the target within the limits,
    and with m_k - 1 steps the level or vertical distance exceeds what the limits allow."""
    sc = tiny(K=1, N=401, z=150.0)
    q_h = np.array(target, dtype=float)[:, None]
    m = int(slots_needed(sc, q_h)[0])
    assert lower_bound_m(sc, q_h) == m
    path = layered_path(sc, q_h, m, None)
    res = model.residuals(sc, path, None, free=slice(1, m))
    assert max(res.speed_level, res.speed_vertical, res.altitude) <= 1e-9
    if m > 1:
        ts = sc.slot_s
        start = sc.uav_start_m[0]
        dxy = np.linalg.norm(q_h[0:2, 0] - start[0:2])
        dz = q_h[2, 0] - start[2]
        fits = (dxy <= sc.v_level_mps * ts * (m - 1) * (1 + 1e-9)
                and -sc.v_descend_mps * ts * (m - 1) * (1 + 1e-9) <= dz <= sc.v_ascend_mps * ts * (m - 1) * (1 + 1e-9))
        assert not fits
