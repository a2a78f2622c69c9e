"""tpc.conic.scaling: the interference rescaling of a rate step (on only for extreme radio values)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import SEED_K4_SCENARIO as SC
from tests.helpers import box_points as points
from tpc.conic.step_solver import solve_rate_step
from tpc.model.block import Block
from tpc.model.settings import Settings

K = SC.K


@given(points(T=3), st.integers(0, 2**32 - 1), st.integers(0, 3))
@settings(max_examples=15)
def test_interference_rescaling_keeps_the_optimum(monkeypatch_module, x, seed, n_silent):
    """Property: the rewritten rate step (tpc.conic.scaling.interference_scaling, forced here on ordinary
    data by a threshold of 0: V_hat = coef V, silent links' a fixed to 0 and their cones replaced by
    ell >= 0) has the same optimal surrogate value and powers as the original program (1e-5
    relative), in the direct assembly and the CVXPY reference alike."""
    import tpc.conic.scaling as scaling

    qb, ab = x
    rng = np.random.default_rng(seed)
    sc = SC.replace(d_min_m=1.0, slot_s=0.02)
    block = Block(scenario=sc, M=1, left=qb[:, :, 0].copy(), right=qb[:, :, -1].copy(),
                  left_steps=10**6, right_steps=10**6)
    q_bar = qb[:, :, 1:2] + rng.normal(0, 1.0, (3, K, 1))
    q_bar[2] = np.clip(q_bar[2], 101.0, 199.0)
    p_bar = np.maximum(ab[:, 1:2], 0.05) ** 2
    p_bar[:n_silent] = 0.0  # exactly silent links at the expansion point
    ref = solve_rate_step(block, q_bar, p_bar, Settings())
    assert ref.ok, ref.info.status
    with monkeypatch_module.context() as m:
        m.setattr(scaling, "INTERFERENCE_COEF_MAX", 0.0)
        for backend in ("clarabel", "cvxpy"):
            step = solve_rate_step(block, q_bar, p_bar, Settings(backend=backend))
            p = step.p
            assert step.ok, (backend, step.info.status)
            assert step.objective == pytest.approx(ref.objective, rel=1e-5, abs=1e-6)
            np.testing.assert_allclose(p, ref.p, atol=1e-4)
            assert np.all(p[:n_silent] <= 1e-12 * sc.p_max_w)  # fixed to 0 (CVXPY's equality: to ~1e-18 in a)


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as m:
        yield m


def test_rescaling_is_off_for_ordinary_data():
    """gamma_hat = 1e3 for the seed's radio values: no interference coefficient reaches the
    threshold, so ordinary programs are the original ones, bit for bit."""
    from tpc.conic.scaling import INTERFERENCE_COEF_MAX, Scaled, interference_scaling

    block = Block(scenario=SC, M=1, left=SC.uav_start_m.T.copy(), right=SC.uav_start_m.T.copy())
    s = Scaled.from_block(block, Settings())
    assert s.gamma < INTERFERENCE_COEF_MAX
    q = SC.uav_start_m.T[:, :, None] / Settings().length_scale_m
    for a in (np.ones((K, 1)), np.zeros((K, 1)), np.eye(K)[:, :1]):
        assert not interference_scaling(s, q, a).rewritten
    big = Scaled.from_block(Block(scenario=SC.replace(p_max_w=1e10), M=1, left=block.left, right=block.right), Settings())
    assert interference_scaling(big, q, np.eye(K)[:, :1]).rewritten
