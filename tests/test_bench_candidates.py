"""replication/bench_candidates.py: the BENCHMARKS.md candidate-pruning block rendered from its stored rows."""

from __future__ import annotations

import pytest


def test_candidates_bench_block_renders_from_its_json():
    """replication/bench_candidates.py: the BENCHMARKS.md block's figures (third candidate's gain,
    the margin each layout needs, the loss and wall ratio with the rule) come from the stored
    rows; re-rendering replaces the block and keeps the rest of the document."""
    from replication import bench_candidates as bc

    def cand(i, flight, sbar, pruned=""):
        return {"candidate": i, "on": [1, 0], "hover_sbar": 9.0, "m": 10, "ok": True, "error": "",
                "flight_sbar": flight, "assembled_sbar": sbar, "sbar": sbar, "refined": False, "pruned": pruned,
                "times_s": {"first_flight": 1.0}}

    full = {"sbar": 10.0, "ok": True, "wall_s": 4.0, "chosen": 3,
            "candidates": [cand(1, 9.9, 9.9), cand(2, 9.0, 9.95), cand(3, 9.8, 10.0)]}
    pruned = {"sbar": 9.95, "ok": True, "wall_s": 3.0, "chosen": 2,
              "candidates": [cand(1, 9.9, 9.9), cand(2, 9.0, 9.95), cand(3, 9.8, 10.0, pruned="pruned ...")]}
    row = {"family": "quality", "K": 2, "seed": 1, "slots": 41, "rule": 0.01, "full": full, "pruned": pruned,
           "identical": False}
    assert bc.third_gain(row) == pytest.approx(0.05 / 9.95)
    assert bc.needed_margin(row) == pytest.approx(0.1 / 9.9)
    text = "\n".join(bc.render_block({"date": "2026-12-20", "layouts": [row]}))
    assert "| quality 1 | 2 |" in text and "9.8000*x" in text and "10.000000 / 9.950000 | 4.0 / 3.0 |" in text
    assert "worst -5.0e-03 relative (NOT within the issue's 0.0001 relative" in text
    assert "seed-k4 not measured" in text and "the 1 layouts 3.0 s / 4.0 s = 0.75" in text
    doc = "# Benchmarks\n\nother text\n\n" + text + "\n\ntail\n"
    assert bc.strip(doc).count("other text") == 1 and bc.BEGIN not in bc.strip(doc)
    assert bc.carried_block(doc)[1] == bc.BEGIN
    from replication import bench

    assert bench.render({}, doc).count(bc.BEGIN) == 1  # make bench's own render keeps the block
