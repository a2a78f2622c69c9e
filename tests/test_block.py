"""The neutral block of free slots (tpc.model.block): every pair in triu order, the pair list
validated with an error naming ``Block.pairs``, anchors, transitions and weights."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.helpers import tiny
from tpc.model.block import Block, SolveInfo, all_pairs


@pytest.mark.parametrize("K", [1, 2, 3, 6])
def test_all_pairs_are_every_j_below_k_in_triu_order(K):
    pairs = all_pairs(K)
    assert pairs.dtype == np.intp and pairs.shape == (K * (K - 1) // 2, 2)
    assert [tuple(p) for p in pairs.tolist()] == list(itertools.combinations(range(K), 2))


def _block(M=3, K=3, right=True, **kw) -> Block:
    sc = tiny(K=K, N=2 * M + 1)
    start = sc.uav_start_m.T  # [3, K]
    return Block(scenario=sc, M=M, left=start, right=start + 1.0 if right else None, **kw)


@pytest.mark.parametrize("pairs, needle", [
    (np.array([0, 1]), "shape [P, 2]"),
    (np.array([[0.0, 1.0]]), "integer array"),
    (np.array([[1, 0]]), "0 <= j < k < K = 3"),
    (np.array([[0, 3]]), "0 <= j < k < K = 3"),
    (np.array([[-1, 2]]), "0 <= j < k < K = 3"),
    (np.array([[0, 1], [0, 1]]), "a pair is listed twice"),
])
def test_bad_pairs_are_refused_naming_the_field(pairs, needle):
    with pytest.raises(ValueError) as err:
        _block(pairs=pairs)
    assert str(err.value).startswith("Block.pairs:") and needle in str(err.value)


def test_pair_index_is_the_given_pairs_or_all_of_them():
    j, k = _block(K=4).pair_index()
    np.testing.assert_array_equal(np.column_stack([j, k]), all_pairs(4))
    kept = _block(K=4, pairs=[[1, 3], [0, 2]])
    assert kept.pairs.dtype == np.intp
    j, k = kept.pair_index()
    assert j.tolist() == [1, 0] and k.tolist() == [3, 2]
    assert _block(K=4, pairs=np.zeros((0, 2), dtype=int)).pair_index()[0].size == 0  # none kept


def test_weights_default_to_one_per_free_slot():
    np.testing.assert_array_equal(_block(M=4).w(), np.ones(4))
    w = _block(M=3, weights=[1, 2, 5]).w()
    assert w.dtype == float and w.tolist() == [1.0, 2.0, 5.0]


def test_anchors_attach_around_the_free_slots():
    b = _block(M=3, K=2)
    q_free = np.arange(3 * 2 * 3, dtype=float).reshape(3, 2, 3)
    q = b.with_anchors(q_free)
    assert q.shape == (3, 2, 5)
    np.testing.assert_array_equal(q[:, :, 0], b.left)
    np.testing.assert_array_equal(q[:, :, -1], b.right)
    np.testing.assert_array_equal(q[:, :, b.free_slice()], q_free)
    open_right = _block(M=3, K=2, right=False)
    assert open_right.with_anchors(q_free).shape == (3, 2, 4)
    np.testing.assert_array_equal(open_right.with_anchors(q_free)[:, :, open_right.free_slice()], q_free)


def test_transitions_take_the_anchor_steps_at_the_ends():
    assert _block(M=3, left_steps=2, right_steps=4).steps().tolist() == [2, 1, 1, 4]
    assert _block(M=3, left_steps=2, right=False).steps().tolist() == [2, 1, 1]
    # no free slot: the one transition from anchor to anchor may take the longer of the two
    assert _block(M=0, left_steps=2, right_steps=5).steps().tolist() == [5]


def test_blocks_and_solve_infos_are_frozen_values():
    b = _block()
    with pytest.raises(AttributeError):
        b.M = 4
    fields = dict(status="optimal", objective=1.5, solve_time_s=0.1, compile_time_s=0.0, wall_time_s=0.2,
                  solver_iterations=7)
    first, second = SolveInfo(**fields), SolveInfo(**fields)
    assert first.retries == [] and first.solver is None
    first.retries.append({"attempt": "clarabel", "status": "solver_error"})
    assert second.retries == []  # each step its own list of retries
