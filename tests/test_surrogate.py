"""The concave surrogate and the linearised separation (model §4), against the true functions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tests.helpers import SEED_K4_SCENARIO as SC
from tests.helpers import box_points as points
from tpc.model import rates as model
from tpc.model.block import Block
from tpc.conic.cvxpy_backend import linearised_separation_m2, surrogate_rates_nats
from tpc.model.settings import Settings
from tpc.conic.step_solver import solve_rate_step

G0 = SC.gamma0_per_w
BS = SC.bs_m
K = SC.K


def true_nats(q, a):
    return model.rates_nats(q, a**2, G0, BS)


@given(points(), points())
def test_surrogate_is_a_lower_bound(x, xbar):
    """Property: R_tilde(a, q; a_bar, q_bar) <= R(a, q) wherever R_tilde is defined (model §4)."""
    (q, a), (qb, ab) = x, xbar
    ab = np.maximum(ab, 1e-3)  # expansion points with some power (a_bar = 0 is a fixed point)
    sur = surrogate_rates_nats(q, a, qb, ab, G0, BS)
    ok = np.isfinite(sur)
    tru = true_nats(q, a)
    assert np.all(sur[ok] <= tru[ok] + 1e-9 * np.maximum(1.0, np.abs(tru[ok])))


@given(points())
@example((np.array([[[0.0], [30.0], [0.0], [30.0]], [[0.0], [0.0], [30.0], [30.0]],
                    [[100.0], [100.0], [100.0], [100.0]]]), np.ones((4, 1))))
def test_surrogate_is_tight_at_expansion_point(x):
    """Property: R_tilde(a_bar, q_bar; a_bar, q_bar) = R(a_bar, q_bar)."""
    q, a = x
    a = np.maximum(a, 1e-3)
    np.testing.assert_allclose(surrogate_rates_nats(q, a, q, a, G0, BS), true_nats(q, a), rtol=1e-10, atol=1e-12)


@given(points(T=1))
def test_surrogate_has_the_true_gradient_at_expansion_point(x):
    """Property: grad R_tilde = grad R at (a_bar, q_bar), by central differences in every
    coordinate of every UAV (first-order tightness, which makes SCA converge to KKT points)."""
    qb, ab = x
    ab = np.clip(ab, 0.05, 1.0)
    h_q, h_a = 1e-3, 1e-6
    for k in range(K):
        for c in range(4):
            def f(fun, t):
                q, a = qb.copy(), ab.copy()
                if c < 3:
                    q[c, k, 0] += t
                else:
                    a[k, 0] += t
                return fun(q, a)
            h = h_q if c < 3 else h_a
            sur = lambda q, a: surrogate_rates_nats(q, a, qb, ab, G0, BS)  # noqa: E731
            g_sur = (f(sur, h) - f(sur, -h)) / (2 * h)
            g_tru = (f(true_nats, h) - f(true_nats, -h)) / (2 * h)
            scale = np.maximum(np.abs(g_tru), 1e-6 if c < 3 else 1e-3)
            assert np.all(np.abs(g_sur - g_tru) <= 1e-4 * scale + 1e-9), (k, c, g_sur, g_tru)


@given(points(), points())
def test_linearised_separation_implies_true_separation(x, xbar):
    """Property: the linearised separation (eq. 17) is a lower bound of ||q_k - q_j||^2, so
    satisfying it with d_min^2 implies (3); equality at q = q_bar (tightness)."""
    (q, _), (qb, _) = x, xbar
    lin = linearised_separation_m2(q, qb)  # [pairs, T]
    j, k = np.triu_indices(K, 1)
    true = np.sum((q[:, k, :] - q[:, j, :]) ** 2, axis=0)
    assert np.all(lin <= true + 1e-9 * np.maximum(1.0, true))
    np.testing.assert_allclose(linearised_separation_m2(qb, qb), np.sum((qb[:, k] - qb[:, j]) ** 2, axis=0),
                               rtol=1e-12)


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_step_surrogate_value_matches_numpy_reference(backend):
    """Under either backend (the direct Clarabel assembly, the default, and the CVXPY form) the
    step's optimal value equals the NumPy surrogate at its optimiser (the epigraph variables are
    tight), and it is <= the true rate there: one hover step of seed-k4."""
    c = SC.half_slots
    start = SC.uav_start_m.T.copy()
    block = Block(scenario=SC, M=1, left=start, right=start, left_steps=c, right_steps=c)
    qb = SC.bs_m.T.copy()[:, :, None]
    qb[2] = 120.0
    pb = np.full((K, 1), 0.7)
    step = solve_rate_step(block, qb, pb, Settings(backend=backend))
    q, p, info = step.q, step.p, step.info
    assert info.status == "optimal"
    ref = surrogate_rates_nats(q, np.sqrt(p), qb, np.sqrt(pb), G0, BS).sum() / np.log(2)
    assert abs(info.objective - ref) <= 1e-5 * abs(ref)
    assert model.sum_rate_bps_hz(SC, q, p).sum() >= ref - 1e-6
    # and the step improved the true objective (the minorise-maximise property)
    assert model.sum_rate_bps_hz(SC, q, p).sum() > model.sum_rate_bps_hz(SC, qb, pb).sum()


@given(points(T=3), st.integers(0, 2**32 - 1))
@settings(max_examples=15)
def test_direct_clarabel_assembly_matches_cvxpy(x, seed):
    """Property: the directly assembled cone program (tpc.conic.clarabel_direct) and the CVXPY reference
    reach the same optimal surrogate value and points (tolerance 1e-5 relative) on a flight block."""
    qb, ab = x
    rng = np.random.default_rng(seed)
    sc = SC.replace(d_min_m=1.0, slot_s=0.02)  # loose separation so random expansion points are feasible-ish
    start = qb[:, :, 0].copy()
    end = qb[:, :, -1].copy()
    block = Block(scenario=sc, M=1, left=start, right=end, left_steps=10**6, right_steps=10**6)
    q_bar = qb[:, :, 1:2] + rng.normal(0, 1.0, (3, K, 1))
    q_bar[2] = np.clip(q_bar[2], 101.0, 199.0)
    p_bar = np.maximum(ab[:, 1:2], 0.05) ** 2
    r1 = solve_rate_step(block, q_bar, p_bar, Settings(backend="cvxpy"))
    r2 = solve_rate_step(block, q_bar, p_bar, Settings(backend="clarabel"))
    assert r1.ok and r2.ok, (r1.info.status, r2.info.status)
    assert r2.objective == pytest.approx(r1.objective, rel=1e-5, abs=1e-6)
    np.testing.assert_allclose(r2.p, r1.p, atol=1e-4)
