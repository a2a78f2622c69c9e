"""replication/bench_jump.py: the BENCHMARKS.md block of the max-min jump rendered from stored
numbers (gains of the better answer, never negative; the jump's own answer where it ends below;
the control beside it) and kept by make bench's own render."""

from __future__ import annotations


def _data():
    def row(seed, value, wall, jumps, control):
        return {"K": 2, "seed": seed, "value": value, "kept": "sum/whole", "wall_s": wall,
                "jumps": {k: {"value": v, "kept": max(v, value), "wall_s": w} for k, (v, w) in jumps.items()},
                "control": {"value": control, "wall_s": 1.0}}

    return {"date": "2026-12-22", "load": [1.0, 1.0, 1.0], "code": {"layouts": "abcdef1234567890"},
            "layouts": {"deltas": [0.005, 0.02], "control_patience": 12, "patience": 3,
                        "rows": [row(25001, 1.0, 10.0, {"0.005": (1.01, 2.0), "0.02": (0.99, 3.0)}, 1.0005),
                                 row(25002, 2.0, 10.0, {"0.005": (2.0, 2.0), "0.02": (2.004, 5.0)}, 1.99)]}}


def test_jump_block_renders_the_better_answers_gain_and_the_control():
    from replication import bench_jump as bj

    lines = bj.render_block(_data())
    assert lines[0] == bj.BEGIN and lines[-1] == bj.END
    text = "\n".join(lines)
    # delta 0.005: gains +1% and 0; wall (10 + 2 + 10 + 2) / 20
    assert "| jump, delta = 0.005 | 1.20x | +0.500% | +1.000% (25001) | 1: 25001 | 0 |" in text
    # delta 0.02: its own answer below on 25001 (kept: the stage's, gain 0), +0.2% on 25002
    assert "| jump, delta = 0.02 | 1.40x | +0.100% | +0.200% (25002) | 1: 25002 | 1 |" in text
    assert "| control: max-min at patience 12 | 1.10x | +0.025% | +0.050% (25001) | 0 |" in text
    assert "| every jump above, the best kept | 1.60x | +0.600% | +1.000% (25001) | 2: 25001, 25002 |" in text
    assert "| 2 | 25001 | 1.00000 (sum/whole) | 10.0 | +1.000% | -1.000% | +0.050% |" in text


def test_jump_block_before_any_measurement_and_carried_by_make_bench(tmp_path):
    from replication import bench, bench_jump as bj

    assert "Not measured yet" in "\n".join(bj.render_block({}))
    doc = tmp_path / "BENCHMARKS.md"
    doc.write_text("# Benchmarks\n")
    bj.write_document(_data(), doc)
    assert bench.render({}, doc.read_text()).count(bj.BEGIN) == 1


def test_losses_lines_count_the_layouts_the_jump_lifts_above_ipopt():
    """The objectives bench's losses re-run with the jump: each delta's count is the stored wins
    plus the re-run layouts where the jump's kept value is at or above IPOPT's; the stage's re-run
    value is shown against the stored one."""
    from replication import bench_jump as bj

    m = {"layouts": 20, "wins": 18, "code": "0877b0e30ea0aaaa",
         "rows": [{"K": 2, "seed": 24002, "value": 2.5, "stored": 2.5, "ipopt": 2.506,
                   "jumps": {"0.005": {"kept": 2.5, "wall_s": 1.0}, "0.02": {"kept": 2.5, "wall_s": 1.0},
                             "0.05": {"kept": 2.51, "wall_s": 1.0}}},
                  {"K": 8, "seed": 24017, "value": 0.68, "stored": 0.6801, "ipopt": 0.69,
                   "jumps": {"0.005": {"kept": 0.685, "wall_s": 9.0}, "0.02": {"kept": 0.70, "wall_s": 9.0},
                             "0.05": {"kept": 0.70, "wall_s": 9.0}}}]}
    text = "\n".join(bj.losses_lines(m))
    assert "at or above IPOPT: delta = 0.005: 18/20; delta = 0.02: 19/20; delta = 0.05: 20/20." in text
    assert "| 2 | 24002 | 2.50000 (same) | 2.50600 |" in text and "(stored 0.68010)" in text
    data = _data()
    data["losses"] = m
    assert "delta = 0.02: 19/20" in "\n".join(bj.render_block(data))
