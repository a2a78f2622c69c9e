"""tpc.schemes.joint_candidate: one hover candidate of the joint scheme, its block weights and its
detour searches."""

from __future__ import annotations

import numpy as np

from tests.helpers import tiny
from tests.helpers import JOINT_FAST as FAST
from tests.helpers import JOINT_LAYOUTS as SMALL
from tests.helpers import solved_flight as _solved_flight
from tpc.algorithms.assembly import mirror_half
from tpc.schemes.joint_candidate import half_horizon_weights, hover_block_weights


def test_weights_and_mirror_follow_lemmas_1_and_2():
    """The hover-slot weight makes 2 * block objective the full objective; the half-horizon
    mirror reproduces slots N+1-n from n and keeps the middle slot of an odd N once."""
    sc = tiny(K=2, N=9)
    w = hover_block_weights(sc, 3)
    assert w.tolist() == [1.0, 1.0, (9 + 2 - 6) / 2.0]
    hw = half_horizon_weights(sc)
    assert hw.shape == (5,) and hw[-1] == 0.5 and 2 * hw.sum() == 9
    rng = np.random.default_rng(0)
    qh = rng.uniform(100, 200, (3, 2, 5))
    ph = rng.uniform(0, 1, (2, 5))
    q, p = mirror_half(sc, qh, ph)
    for n in range(1, 5):
        assert np.array_equal(q[:, :, 10 - n], q[:, :, n]) and np.array_equal(p[:, 10 - n], p[:, n])
    assert np.array_equal(q[:, :, 5], qh[:, :, 4])


def test_detour_searches_on_workers_are_the_serial_ones():
    """tpc.schemes.joint_candidate: with parallel_workers = 2 the silent UAVs' detour searches run on worker
    processes and return the same detours, in the same order, as one after the other."""
    from tpc.schemes.joint_candidate import DetourTask, _detour_runner, _detour_task

    K, seed = SMALL[-1]
    block, q, p, f = _solved_flight(K, seed)
    tasks = [DetourTask(block, q, p, k, f) for k in range(K)]
    with _detour_runner(FAST.replace(parallel_workers=2), False, K) as runner:
        assert runner.pool is not None
        par = runner.map(_detour_task, tasks)
    ser = [_detour_task(t) for t in tasks]
    assert [d is None for d in par] == [d is None for d in ser]
    for a, b in zip(par, ser):
        if a is not None:
            assert a.objective == b.objective and np.array_equal(a.q, b.q) and np.array_equal(a.p, b.p)
