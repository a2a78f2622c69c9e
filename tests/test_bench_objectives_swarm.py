"""replication/bench_objectives_swarm.py: the BENCHMARKS.md block of the objective stage at K = 16
(group steps against whole-block steps) rendered from stored numbers."""

from __future__ import annotations

from replication import bench_objectives_swarm as bo


def _run(value, wall, grouped):
    return {"value": value, "min_rate": 0.1, "sbar": 5.0, "feasible": True, "wall_s": wall,
            "loops": [{"stage": "objective/max-min", "steps": 9, "grouped": False, "wall_s": wall / 2},
                      {"stage": "objective", "steps": 20, "grouped": grouped, "wall_s": wall / 2}]}


def test_the_block_shows_both_ways_and_their_difference_from_the_json():
    data = {"date": "2026-12-21", "code": {"k16": "abc"}, "load": [1.0, 1.0, 1.0], "k16": {"rows": {"bench": {
        "start_wall_s": 30.0, "start_sbar": 4.5, "objectives": {"proportional": {
            "default (whole-block steps)": _run(-13.0, 200.0, False), "objective_group_steps": _run(-13.1, 50.0, True)}}}}}}
    lines = bo.render_block(data)
    assert lines[0] == bo.BEGIN and lines[-1] == bo.END
    rows = [ln for ln in lines if ln.startswith("| bench |")]
    assert len(rows) == 2 and "main (groups) 20 steps 25 s" in rows[1] and "(groups)" not in rows[0]
    assert "bench proportional, objective_group_steps: value -0.1000 (+0.77%), stage wall 0.25x" in "\n".join(lines)


def test_the_block_says_when_nothing_was_measured():
    assert any("Not measured yet" in ln for ln in bo.render_block({}))
