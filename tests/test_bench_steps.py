"""replication/bench_steps.py: the BENCHMARKS.md issue-26 steps block rendered from stored numbers."""

from __future__ import annotations


def test_bench_steps_block_renders_the_rules_and_is_carried():
    """BENCHMARKS.md's issue-26 steps block from stored numbers: one row per configuration with the
    wall against today's, the IPM iterations per attempt and the S-bar rule's verdict per layout;
    replication/bench.py's full render keeps the block as it stands."""
    from replication import bench, bench_steps as bs

    def r(sbar, wall, it=20.0, n=10):
        return {"sbar": sbar, "ok": True, "wall_s": wall, "solver_s": wall / 2, "attempts": n, "ipm_per_attempt": it}

    data = {"date": "2026-12-20", "load": [3.0, 3.0, 3.0],
            "seed_k4": {"rows": [{"scenario": "seed-k4", "today": r(11.944866, 8.0, 40.0), "power": r(11.944866, 7.0),
                                  "inexact": r(11.9451, 6.0, 30.0), "reuse": r(11.9451, 6.4)}],
                        "configs": {c: {} for c in bs.CONFIGS if c not in bs.PROBE_ONLY}},
            "quality": {"of": 20, "configs": {c: {} for c in bs.QUALITY_CONFIGS},
                        "rows": [{"K": 2, "seed": 9001, "today": r(5.0, 10.0), "inexact": r(5.0001, 8.0),
                                  "reuse": r(4.99, 9.0)}]},
            "probe": {"rows": [{"scenario": "seed-k4", "today": r(11.944866, 8.0, 40.0, 96),
                                "inexact-1e-6": r(11.944915, 7.0, 21.8, 93)}]},
            "moved_slots": {"passes": 30, "slots": 3000, "unmoved": 21}}
    lines = bs.render_block(data)
    text = "\n".join(lines)
    assert lines[0] == bs.BEGIN and lines[-1] == bs.END
    assert "| seed-k4 (walls: median of 1 rounds) | `inexact` | 6.0 s (0.75x) | 3.0 s | 300 (30.0) | 10 | 11.945100 | +2.34e-04 | 1/1 pass |" in text
    assert "| 1 of 20 quality layouts" in text
    assert "- `inexact`: seed-k4 holds (11.945100); every one of 1 layouts holds" in text
    assert "- `reuse`: seed-k4 holds (11.945100); 1 of 1 layouts below: seeds 9001" in text
    assert "- `power`: seed-k4 holds (11.944866)" in text
    assert "`power`" not in text.split("1 of 20 quality layouts")[1].split("Rules")[0]  # not run there
    assert "seed-k4: today 3840 it, 11.944866, inexact-1e-6 2027 it, 11.944915" in text
    assert "21 of 3000 slots (0.70%) kept their positions" in text
    doc = "# Benchmarks\n\nother\n\n" + text + "\n"
    assert bs.carried_block(doc)[1] == bs.BEGIN
    assert bench.render({}, doc).count(bs.BEGIN) == 1
