"""Issue 16: the segment-by-segment flight SCA, pair pruning and the red-black parallel schedule."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import assert_like_whole_flight, k4_flight, recorded_flight, tiny
from tpc.algorithms.pairs import prune_pairs, slot_distance_bound_m
from tpc.algorithms.sca import block_worst_residual
from tpc.algorithms.segments import SegmentTask, segment_bounds, segment_sca, segment_step, sub_block
from tpc.schemes.flight import flight_sca, use_jacobi, use_segments
from tpc.model.block import Block
from tpc.model.observe import Observer
from tpc.model.settings import Settings


@pytest.fixture(scope="module")
def flight():
    """The flight block of a K = 4, N = 121 layout, its straight-line start and full power."""
    return k4_flight(121)


@pytest.mark.parametrize("M,size,offset", [(1, 5, 0), (7, 3, 0), (40, 20, 10), (41, 20, 10), (20, 20, 0), (9, 4, 2)])
def test_segment_bounds_cover_the_block(M, size, offset):
    b = segment_bounds(M, size, offset)
    assert b[0][0] == 0 and b[-1][1] == M
    assert all(x[1] == y[0] for x, y in zip(b, b[1:]))
    assert all(0 < hi - lo <= size for lo, hi in b)


@pytest.mark.parametrize("schedule", ["sweep", "red-black"])
def test_segments_reach_whole_flight_objective_monotone_and_feasible(flight, schedule):
    """Segment method against the whole-flight SCA (same start, both with the power pass): within
    1% of its objective; every sweep's iterate passes the exact checks; the objective never falls."""
    block, q0, p0 = flight
    seg = assert_like_whole_flight(segment_sca, block, q0, p0, Settings(segment_slots=12, segment_schedule=schedule),
                                   max_iter=50)
    assert seg.history[1].segments and seg.history[1].kept_pairs is not None
    assert 0 <= seg.history[1].kept_pairs <= seg.history[1].pairs_total


def test_red_black_bit_identical_for_1_and_2_workers(flight):
    block, q0, p0 = flight
    out = []
    for workers in (1, 2):
        st_ = Settings(segment_slots=12, segment_schedule="red-black", segment_workers=workers)
        out.append(segment_sca(block, q0, p0, st_, stage="rb", tol=1e-4, max_iter=4, observer=Observer(),
                               power_pass=True))
    assert np.array_equal(out[0].q, out[1].q) and np.array_equal(out[0].p, out[1].p)
    assert out[0].objective_history() == out[1].objective_history()
    assert "2 processes" in out[1].history[1].segments and "serial" in out[0].history[1].segments


def test_red_black_on_a_dask_cluster_matches_local(flight):
    distributed = pytest.importorskip("distributed")
    block, q0, p0 = flight
    st_ = Settings(segment_slots=12, segment_schedule="red-black")
    local = segment_sca(block, q0, p0, st_, stage="rb", tol=1e-4, max_iter=2, observer=Observer(), power_pass=True)
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = segment_sca(block, q0, p0, st_.replace(segment_scheduler=cluster.scheduler_address), stage="rb",
                             tol=1e-4, max_iter=2, observer=Observer(), power_pass=True)
    assert np.array_equal(local.q, remote.q) and np.array_equal(local.p, remote.p)
    assert "dask" in remote.history[1].segments


def test_flight_mode_selection():
    sc16, sc8 = tiny(K=16, N=101, spacing=30.0), tiny(K=8, N=101)
    blk = lambda sc, M: Block(scenario=sc, M=M, left=sc.uav_start_m.T.copy(), right=None)  # noqa: E731
    auto = Settings(flight_mode="auto", parallel_min_k=16)
    assert use_jacobi(blk(sc16, 60), auto) and not use_jacobi(blk(sc8, 60), auto)
    assert use_jacobi(blk(sc8, 60), auto.replace(parallel_min_k=8))
    assert not use_segments(blk(sc16, 60), auto)  # auto never picks the segment method
    assert use_segments(blk(sc8, 60), Settings(flight_mode="segments"))
    assert not use_segments(blk(sc8, 20), Settings(flight_mode="segments"))  # one segment: the whole step
    assert not use_segments(blk(sc8, 60), Settings(flight_mode="whole"))
    assert not use_jacobi(blk(sc16, 60), Settings(flight_mode="whole"))


def test_segments_min_k_is_removed_with_a_pointer():
    from tpc.core.errors import SettingsError
    from tpc.model.settings import settings_from_table

    with pytest.raises(SettingsError, match="'segments_min_k' was removed: .*parallel_min_k"):
        settings_from_table({"segments_min_k": 8})


# ---- pair pruning --------------------------------------------------------------------------------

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


def test_flight_sca_falls_back_to_rate_sca_for_ablations(flight):
    block, q0, p0 = flight
    res = flight_sca(block, q0, p0, Settings(flight_mode="segments", segment_slots=12), stage="x", tol=1e-3,
                     max_iter=2, observer=Observer(), fix_power=True)
    assert res.history[-1].segments is None


def test_sub_block_anchors(flight):
    block, q0, _ = flight
    sub = sub_block(block, q0, 5, 9)
    assert sub.M == 4 and np.array_equal(sub.left, q0[:, :, 4]) and np.array_equal(sub.right, q0[:, :, 9])
    last = sub_block(block, q0, 9, block.M)
    assert last.right is block.right
    assert dataclasses.replace(sub, pairs=np.zeros((0, 2), int)).pair_index()[0].size == 0


def test_recording_of_a_segment_run_shows_the_segments(tmp_path):
    """A recorded segment run: per sweep the kept-pair count, the anchors between segments (K per
    cut) and a log line naming the sweep's segments."""
    pytest.importorskip("rerun")
    _, loop, slug, by = recorded_flight(tmp_path / "seg.rrd", flight_mode="segments", segment_slots=10)
    sweeps = [r for r in loop.history if r.segments]
    assert sweeps
    assert len(by[f"plots/{slug}/kept_pairs"]) == len(sweeps)
    anchors = by[f"world/{slug}/segment_anchors"]
    assert len(anchors) == len(sweeps)
    logs = [str(r.data) for r in by[f"logs/{slug}"]]
    assert sum("segments of <= 10 slots" in t for t in logs) == len(sweeps)


def test_unreachable_scheduler_is_a_one_line_settings_error(flight):
    from tpc.core.errors import SettingsError

    block, q0, p0 = flight
    st_ = Settings(segment_slots=12, segment_schedule="red-black", segment_scheduler="tcp://127.0.0.1:1")
    with pytest.raises(SettingsError) as err:
        flight_sca(block, q0, p0, st_.replace(flight_mode="segments"), stage="x", tol=1e-3, max_iter=1,
                   observer=Observer(), power_pass=True)
    assert "'segment_scheduler'" in str(err.value) and "\n" not in str(err.value)
