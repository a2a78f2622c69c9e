"""replication/bench_quality.py: the quality block's issue-26 row (no layout's default wall above
2x its pipeline wall) judged from the stored walls."""

from __future__ import annotations

from replication import bench_quality as bq


def _row(K, seed, joint_s, pipe_s, count=3):
    return {"K": K, "seed": seed, "joint": {"wall_s": joint_s, "candidates": {"count": count, "pruned": 1}},
            "pipeline": {"wall_s": pipe_s}}


def test_the_pipeline_wall_row_names_every_layout_above_the_target_worst_first():
    L = [_row(2, 1, 1.0, 1.0), _row(4, 2, 6.0, 2.0), _row(8, 3, 25.0, 10.0), _row(6, 4, 4.0, 2.0)]
    ((name, measured, met, why),) = bq._pipeline_wall_rows(L)
    assert "2x its pipeline wall" in name and not met
    assert measured.startswith("2 of 4 above; largest 3.00x (K=4 seed 2)")
    assert why.index("K=4 seed 2 3.0x") < why.index("K=8 seed 3 2.5x")
    assert "K=6 seed 4" not in why  # exactly 2x is not above
    assert "(3 hover candidates, 1 pruned)" in why


def test_the_pipeline_wall_row_is_met_when_no_layout_is_above():
    ((_, measured, met, _),) = bq._pipeline_wall_rows([_row(2, 1, 1.5, 1.0), _row(3, 2, 2.0, 1.0)])
    assert met and measured.startswith("0 of 2 above")
    assert bq._pipeline_wall_rows([{"K": 2, "seed": 1, "joint": {"error": "x"}, "pipeline": {}}]) == []
