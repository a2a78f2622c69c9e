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
from tpc.algorithms.segments import (SegmentTask, flight_sca, segment_bounds, segment_sca, segment_step, sub_block, use_parallel,
                                     use_segments)
from tpc.block import Block
from tpc.observe import Observer
from tpc.settings import Settings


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
    assert use_parallel(blk(sc16, 60), auto) and not use_parallel(blk(sc8, 60), auto)
    assert use_parallel(blk(sc8, 60), auto.replace(parallel_min_k=8))
    assert not use_segments(blk(sc16, 60), auto)  # auto never picks the segment method
    assert use_segments(blk(sc8, 60), Settings(flight_mode="segments"))
    assert not use_segments(blk(sc8, 20), Settings(flight_mode="segments"))  # one segment: the whole step
    assert not use_segments(blk(sc8, 60), Settings(flight_mode="whole"))
    assert not use_parallel(blk(sc16, 60), Settings(flight_mode="whole"))


def test_segments_min_k_is_removed_with_a_pointer():
    from tpc.errors import SettingsError
    from tpc.settings import settings_from_table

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


def test_bench_block_judges_targets_and_survives_a_rerender():
    """The BENCHMARKS.md block of replication/bench_scale.py: a target is "yes" only when the
    measured numbers meet it, and replication.bench's renderer keeps the block."""
    from replication import bench, bench_scale

    run = {"wall_s": 50.0, "sbar": 10.0, "m": 140, "stage_wall_s": {"hover": 1.0}, "peak_rss_mib": 100.0}
    slow = dict(run, wall_s=61.0)
    for seg, want in ((run, "| yes |"), (slow, "| no |"), (dict(run, sbar=9.9), "| no |")):
        block = bench_scale.render_block({"k16_whole": dict(run, wall_s=200.0), "k16_segments": seg})
        row = next(line for line in block if line.startswith("| K=16, N=401 end to end <= 60 s"))
        assert want in row, row
    # the quality row: met only when both new modes are within 0.5% in median S-bar
    def q_rows(seg, par):
        return {"rows": [{"K": 4, "seed": i, "whole": {"sbar": 10.0, "wall_s": 1.0, "feasible": True},
                          "segments": {"sbar": 10.0 * (1 + seg / 100), "wall_s": 1.0, "feasible": True},
                          "parallel": {"sbar": 10.0 * (1 + par / 100), "wall_s": 2.0, "feasible": True}}
                         for i in range(3)]}
    for seg, par, want in ((-0.1, 0.2, "| yes |"), (-0.6, 0.0, "| no |"), (0.0, -0.7, "| no |")):
        block = bench_scale.render_block({"quality": q_rows(seg, par)})
        row = next(line for line in block if line.startswith("| 20-layout quality table"))
        assert want in row, row
    # the closing paragraph names the default the code has
    where = bench_scale._where({"k16_whole": dict(run, wall_s=200.0), "k16_parallel": dict(run, sbar=9.0)})
    assert f'`flight_mode = "{Settings().flight_mode}"`' in where and "-10.00%" in where
    assert ("parallel_min_k" in where) == (Settings().flight_mode == "auto")
    doc = "# Benchmarks\n\ntext\n\n" + "\n".join(bench_scale.render_block({})) + "\n"
    assert bench_scale.carried_block(doc)[1] == bench_scale.BEGIN
    assert bench_scale.BEGIN not in bench_scale.strip(doc) and "text" in bench_scale.strip(doc)
    kept = bench.render({}, doc)
    assert kept.count(bench_scale.BEGIN) == 1


def test_bench_block_judges_the_large_swarm_rows():
    """The K = 32 and K = 64 rows: "yes" only within the time and memory limits and feasible; a
    stopped run says so; an unmeasured one names the section that measures it."""
    from replication import bench_scale

    run = {"wall_s": 100.0, "sbar": 10.0, "m": 70, "feasible": True, "stage_wall_s": {"hover": 1.0},
           "peak_rss_mib": 100.0, "settings": {"flight_mode": "parallel"}}
    cases = ((run, "| yes |"), (dict(run, wall_s=901.0), "| no |"), (dict(run, peak_rss_mib=9000.0), "| no |"),
             (dict(run, feasible=False), "| no |"), ({"timed_out_s": 2700.0, "settings": {}}, "not finished"))
    for r, want in cases:
        row = next(line for line in bench_scale.render_block({"k64": r}) if line.startswith("| K=64"))
        assert want in row, row
    row = next(line for line in bench_scale.render_block({"k32": dict(run, wall_s=121.0)}) if line.startswith("| K=32"))
    assert "| no |" in row and "1.0x the time" in row
    row = next(line for line in bench_scale.render_block({}) if line.startswith("| K=64"))
    assert "bench_scale k64" in row and "| no |" in row
    # the K = 32 group-count table compares every row with the first (one UAV per group)
    kg = {"flight_slots": 134, "runs": {"32 groups": {"wall_s": 100.0, "iterations": 20, "objective": 10.0},
                                        "8 groups": {"wall_s": 50.0, "iterations": 10, "objective": 9.9}}}
    row = next(line for line in bench_scale.render_block({"k32_groups": kg}) if line.startswith("| 8 groups"))
    assert "-1.00%" in row and "0.50x" in row


def test_bench_block_counts_the_candidate_winners():
    """The hover-candidate table: the summary counts the layouts the first candidate won and the
    S-bar of one candidate against three, from the rows."""
    from replication import bench_scale

    def row(won, s1):
        table = [{"candidate": i, "hover_sum_rate": 1.0, "sbar": 10.0, "chosen": i == won} for i in (1, 2, 3)]
        return {"K": 4, "seed": 1, "3": {"sbar": 10.0, "wall_s": 3.0, "feasible": True, "table": table},
                "1": {"sbar": s1, "wall_s": 1.0, "feasible": True, "table": table[:1]}}
    data = {"rows": [row(1, 10.0), row(2, 9.0), row(1, 10.0)]}
    cs = bench_scale._candidates_summary(data)
    assert cs["first_won"] == 2 and cs["below"] == 1 and cs["min"] == pytest.approx(-10.0)
    assert cs["wall_ratio_total"] == pytest.approx(1 / 3)
    text = "\n".join(bench_scale.render_block({"candidates": data}))
    assert "The first candidate won on 2 of 3 layouts" in text and "| 2 of 3 |" in text
    # the detour table: the same pairing, keys "on" / "off", with the flight loops of each run
    det = {"rows": [{"K": 4, "seed": i, "on": {"sbar": 10.0, "wall_s": 2.0, "feasible": True, "flight_iterations": [5, 2]},
                     "off": {"sbar": s1, "wall_s": 1.0, "feasible": True, "flight_iterations": [5]}}
                    for i, s1 in enumerate((10.0, 9.9, 10.1))]}
    ds = bench_scale._paired_summary(det, "on", "off")
    assert ds["min"] == pytest.approx(-1.0) and ds["max"] == pytest.approx(1.0) and ds["below"] == 1
    text = "\n".join(bench_scale.render_block({"detours": det}))
    assert "| 5, 2 |" in text and "total wall 0.50x" in text


def test_bench_block_renders_the_group_step_tables():
    """The group-step tables: the flight-phase rows compare with the fast surrogate run of their
    layout, and the S-bar pairing of the linearised step against the surrogate one."""
    from replication import bench_scale

    run = lambda wall, obj: {"wall_s": wall, "iterations": 10, "objective": obj}  # noqa: E731
    gs = {"16": {"flight_slots": 139, "runs": {"surrogate, accurate solves": run(120.0, 100.0),
                                               "surrogate": run(80.0, 100.0), "linearised": run(40.0, 99.0)}},
          "32": {"flight_slots": 134, "runs": {"surrogate": run(200.0, 50.0), "linearised": run(150.0, 51.0)}}}
    text = bench_scale.render_block({"group_steps": gs})
    assert any(line.startswith("| 16 | 139 | linearised | 40 |") and "-1.00%" in line and "0.50x" in line for line in text)
    assert any(line.startswith("| 32 | 134 | linearised | 150 |") and "+2.00%" in line and "0.75x" in line for line in text)
    gq = {"rows": [{"K": 4, "seed": i, "surrogate": {"sbar": 10.0, "wall_s": 2.0, "feasible": True, "flight_iterations": [5]},
                    "linearised": {"sbar": s1, "wall_s": 1.0, "feasible": True, "flight_iterations": [4]}}
                   for i, s1 in enumerate((10.0, 9.9, 10.2))]}
    text = "\n".join(bench_scale.render_block({"group_step_quality": gq}))
    assert "Linearised: median +0.00% in S-bar (worst -1.00%, best +2.00%, 1 of 3 more than 0.5% below)" in text
    assert "| 4 | 1 | 10.0000 | 9.9000 | -1.00% | 2.0 / 1.0 |" in text


def test_bench_end_to_end_peak_rss_is_its_own():
    """bench_scale measures each end-to-end run in a fresh process: a larger child finished
    before it does not show up in its peak RSS (RUSAGE_CHILDREN keeps the largest for good)."""
    import subprocess
    import sys

    from replication import bench, bench_scale

    subprocess.run([sys.executable, "-c", "b = bytearray(600 * 2**20); b[::4096] = b'x' * len(b[::4096])"],
                   check=True)
    r = bench_scale._end_to_end(bench.random_scenario(2, 41, 1), Settings(hover_candidates=1))
    assert r["feasible"] and 0 < r["peak_rss_mib"] < 600, r["peak_rss_mib"]
    # nor does this process's own size when the run's process is started (a fork inherits the mark)
    big = bytearray(700 * 2**20)
    big[::4096] = b"x" * len(big[::4096])
    inherited = subprocess.run([sys.executable, "-c", "import resource; print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"],
                               capture_output=True, text=True, check=True)
    assert int(inherited.stdout) / 1024 > 600  # ru_maxrss of a child started now carries this process's mark
    r = bench_scale._end_to_end(bench.random_scenario(2, 41, 1), Settings(hover_candidates=1))
    del big
    assert r["feasible"] and 0 < r["peak_rss_mib"] < 600, r["peak_rss_mib"]


def test_unreachable_scheduler_is_a_one_line_settings_error(flight):
    from tpc.errors import SettingsError

    block, q0, p0 = flight
    st_ = Settings(segment_slots=12, segment_schedule="red-black", segment_scheduler="tcp://127.0.0.1:1")
    with pytest.raises(SettingsError) as err:
        flight_sca(block, q0, p0, st_.replace(flight_mode="segments"), stage="x", tol=1e-3, max_iter=1,
                   observer=Observer(), power_pass=True)
    assert "'segment_scheduler'" in str(err.value) and "\n" not in str(err.value)
