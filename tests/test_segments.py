"""Issue 16: the segment-by-segment flight SCA (tpc.algorithms.segments) and the red-black parallel
schedule. Pair pruning is tested in tests/test_pairs.py, the flight-mode choice in tests/test_flight.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.helpers import assert_like_whole_flight, recorded_flight
from tpc.algorithms.segments import segment_bounds, segment_sca, sub_block
from tpc.model.observe import Observer
from tpc.model.settings import Settings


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


def test_segments_min_k_is_removed_with_a_pointer():
    from tpc.core.errors import SettingsError
    from tpc.model.settings import settings_from_table

    with pytest.raises(SettingsError, match="'segments_min_k' was removed: .*parallel_min_k"):
        settings_from_table({"segments_min_k": 8})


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
