"""replication/bench_scale_default.py: the BENCHMARKS.md block of the default settings at large K,
rendered from its rows and held against the issue-16 block (moved from tests/test_auto_workers.py:
a renderer's tests sit beside its module's name, issue 28)."""

from __future__ import annotations


def test_scale_block_reports_distance_and_load():
    """The default-settings block: a row over its target says by how much and where the time
    went; every row carries its load; the bench rows are held against the large-swarm S-bar."""
    from replication import bench_scale_default as b

    res = b.resolved(32)
    row = {"family": "bench", "K": 32, "wall_s": 150.0, "sbar": 17.90, "m": 135, "feasible": True,
           "peak_rss_mib": 300.0, "stage_wall_s": {"hover": 20.0, "flight_sca": 100.0},
           "load_before": [2.5, 2, 2], "load_after": [3.25, 2, 2], "resolved": res, "swarm_resolved": res}
    side = dict(row, family="one-side", wall_s=100.0)
    text = "\n".join(b.render_block({"k32": {"rows": {"bench": row, "one-side": side}, "swarm_sbar_bench": 17.9251}}))
    bench_line = next(line for line in text.splitlines() if "| 32, 401 | bench |" in line)
    assert "| no |" in bench_line and "30 s over (1.2x)" in bench_line and "flight_sca 100 s" in bench_line
    assert "-0.14% vs large-swarm 17.9251" in bench_line and "2.5 / 3.2" in bench_line
    side_line = next(line for line in text.splitlines() if "| 32, 401 | one-side |" in line)
    assert "| time: yes |" in side_line and "load average 2.5 before, 3.2 after on 2 usable cores" in bench_line
    slow = dict(row, cpu_s=250.0, usable_cores=2)
    measured, met, why = b._row_text(slow, 32, 17.9251)
    assert met == "no" and "(250 s CPU)" in measured and "need at least 125 s of wall even on an idle machine" in why
    stopped = {"family": "one-side", "K": 64, "timed_out_s": 1500.0, "load_before": [8.0], "load_after": [9.0]}
    assert b._row_text(stopped, 64, None)[1:] == ("no", "at least 1.7x the time; load average 8.0 before, 9.0 after "
                                                  "on 2 usable cores (up to 4.5 runnable jobs per core: the machine "
                                                  "was shared)")
    assert "not measured" in next(line for line in text.splitlines() if line.startswith("| 16, 401"))
    again = {"rows": {"bench": dict(row, wall_s=90.0)}}  # a one-family re-run replaces that row only
    text = "\n".join(b.render_block({"k32": {"rows": {"bench": row, "one-side": side}}, "k32-bench": again}))
    assert "| 32, 401 | bench | <= 120 s, S-bar >= -0.3% | 90 s" in text and "| 32, 401 | one-side |" in text


def test_large_swarm_figures_are_read_from_the_issue16_block():
    """The rows are held against the issue-16 block's large-swarm runs of the same bench layouts,
    read from BENCHMARKS.md (never typed): every K of the block, each S-bar as written there."""
    from replication import bench_scale_default as b
    from replication.bench_scale import BEGIN, END
    from tests.helpers import REPO_ROOT

    doc = (REPO_ROOT / "BENCHMARKS.md").read_text()
    rows = b.swarm_rows(doc)
    assert set(rows) == {16, 32, 64}
    block = doc[doc.index(BEGIN):doc.index(END)]
    assert all(f"{r['wall_s']:.0f} s" in block and f"S-bar {r['sbar']:.4f}" in block for r in rows.values())
    assert b.swarm_rows("no block here") == {}


def test_a_run_without_arguments_measures_each_size_once_and_supersedes_its_re_runs(tmp_path, monkeypatch):
    """Without arguments the module measures the sizes and the large-swarm figures, not the
    one-family re-runs as well; a size measured whole clears its older re-runs, so the block renders
    the new rows and not a re-run's older ones."""
    import json

    from replication import bench_scale_default as bsd

    assert set(bsd.DEFAULT_SECTIONS) == set(bsd.SIZES) | {"large_swarm"}
    path = tmp_path / "issue26-scale.json"
    old_row = {"rows": {"bench": {"old": True}}}
    path.write_text(json.dumps({"k16-bench": old_row, "k32-bench": old_row}))
    ran = []
    sections = {name: (lambda name=name: ran.append(name) or {"rows": {}}) for name in bsd.SECTIONS}
    monkeypatch.setattr(bsd, "SECTIONS", sections)
    monkeypatch.setattr(bsd, "JSON", path)
    monkeypatch.setattr(bsd, "write_document", lambda data: None)
    monkeypatch.setattr("sys.argv", ["bench_scale_default", "k16"])
    bsd.main()
    data = json.loads(path.read_text())
    assert ran == ["k16"] and data["k16-bench"] is None and data["k32-bench"] == old_row
    ran.clear()
    monkeypatch.setattr("sys.argv", ["bench_scale_default"])
    bsd.main()
    assert ran == list(bsd.DEFAULT_SECTIONS)
