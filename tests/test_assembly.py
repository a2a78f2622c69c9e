"""tpc.algorithms.assembly: the half-horizon mirror (model §5, Lemma 1) on hand-built trajectories."""

from __future__ import annotations

import numpy as np

from tests.helpers import hover_at_start, tiny
from tpc.algorithms.assembly import mirror_better_half


def test_lemma1_n1_is_identity():
    sc = tiny(K=2, N=1)
    q, p = hover_at_start(sc)
    q[2, 0, 1] += 1.0
    q2, p2 = mirror_better_half(sc, q, p)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(p2, p)
    assert q2 is not q


def test_mirror_overwrites_the_worse_half():
    """With power only in the second half, the second half is kept and mirrored onto the first."""
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    q[0, 0, 1:5] += [1.0, 2.0, 3.0, 4.0]
    p[:, 1:3] = 0.0  # first half silent
    q0, p0 = q.copy(), p.copy()
    q2, p2 = mirror_better_half(sc, q, p)
    np.testing.assert_array_equal(q2[0, 0, 1:5], q[0, 0, 1:5][[3, 2, 2, 3]])
    np.testing.assert_array_equal(p2[:, 1:3], p[:, [4, 3]])
    np.testing.assert_array_equal(q, q0)  # inputs untouched
    np.testing.assert_array_equal(p, p0)
