"""The BENCHMARKS.md block of replication/bench_scale.py (issue 16): its renderer judges the
targets from the measured numbers, and replication.bench's renderer keeps the block (moved here
from tests/test_segments.py: a renderer's tests sit beside their module's name, issue 28)."""

from __future__ import annotations

import pytest

from tpc.model.settings import Settings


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
