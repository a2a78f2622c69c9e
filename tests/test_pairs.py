"""tpc.algorithms.pairs: the slot-distance bound and the pair pruning it justifies (issue 16)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import tiny
from tpc.algorithms.pairs import prune_pairs, slot_distance_bound_m
from tpc.algorithms.sca import block_worst_residual
from tpc.algorithms.segments import SegmentTask, segment_step
from tpc.model.block import Block
from tpc.model.settings import Settings


@settings(max_examples=60)
@given(seed=st.integers(0, 2**31 - 1), M=st.integers(1, 12), K=st.integers(2, 5), right=st.booleans())
def test_distance_bound_holds_on_every_feasible_path(seed, M, K, right):
    """The proof's premise, tested directly: for random paths obeying the exact speed limits and
    the altitude band, the true distance of every pair at every free slot is >= the bound."""
    rng = np.random.default_rng(seed)
    sc = tiny(K=K, N=2 * M + 4)
    vl, va, vd = sc.v_level_mps * sc.slot_s, sc.v_ascend_mps * sc.slot_s, sc.v_descend_mps * sc.slot_s
    T = M + 1 + (1 if right else 0)
    q = np.empty((3, K, T + 1))
    q[0:2, :, 0] = rng.uniform(-150, 150, (2, K))
    q[2, :, 0] = rng.uniform(sc.h_min_m, sc.h_max_m, K)
    for t in range(T):
        ang, r = rng.uniform(0, 2 * np.pi, K), vl * np.sqrt(rng.uniform(0, 1, K))
        q[0, :, t + 1] = q[0, :, t] + r * np.cos(ang)
        q[1, :, t + 1] = q[1, :, t] + r * np.sin(ang)
        q[2, :, t + 1] = np.clip(q[2, :, t] + rng.uniform(-vd, va, K), sc.h_min_m, sc.h_max_m)
    block = Block(scenario=sc, M=M, left=q[:, :, 0], right=q[:, :, M + 1] if right else None)
    bound = slot_distance_bound_m(block, 0.0)
    j, k = np.triu_indices(K, 1)
    true = np.linalg.norm(q[:, j, 1:M + 1] - q[:, k, 1:M + 1], axis=0)
    assert np.all(true >= bound - 1e-9)


@settings(max_examples=6)
@given(seed=st.integers(0, 2**31 - 1))
def test_pruned_step_never_violates_separation(seed):
    """Hypothesis: a segment step with the pruned pair set returns a point that passes the exact
    separation check, on layouts built to tempt the pruned solver: each UAV's BS sits under
    another UAV, some pairs start 25 m apart and some far away."""
    rng = np.random.default_rng(seed)
    K, M = 4, 6
    pos = np.array([[0.0, 0.0], [25.0, 0.0], [400.0, 0.0], [400.0, 25.0]]) + rng.uniform(-3, 3, (4, 2))
    z = np.full(K, 120.0) + rng.uniform(0, 2, K)
    bs = [[pos[(k + 1) % 2 + (k // 2) * 2][0], pos[(k + 1) % 2 + (k // 2) * 2][1], 0.0] for k in range(K)]
    sc = tiny(K=K, N=20, uav_start_m=[[*pos[k], z[k]] for k in range(K)], bs_m=bs)
    start = sc.uav_start_m.T.copy()
    q = np.repeat(start[:, :, None], M, axis=2)
    p = np.full((K, M), sc.p_max_w)
    block = Block(scenario=sc, M=M, left=start, right=start.copy())
    st_ = Settings()
    pairs = prune_pairs(block, st_)
    assert 0 < len(pairs) < K * (K - 1) // 2  # something was pruned, something kept
    r = segment_step(SegmentTask(block, 0, M, q, p, st_, True, False))
    assert r.kept_pairs == len(pairs)
    assert r.status != "rejected_check"
    assert block_worst_residual(block, r.q, r.p) <= st_.check_tol
    assert r.after >= r.before
