"""replication/bench_patience.py: where a stored loop history would stop at each patience (the loop
skeleton's rule), and the BENCHMARKS.md block rendered from stored numbers."""

from __future__ import annotations

import numpy as np
import pytest

from tpc.algorithms.loop import Point, Step, iterate
from tpc.core.records import IterationRecord

#: A loop's accepted true objectives (the start first): calm stretches (changes within 1e-4) that
#: speed up again, as the max-min loops do.
HISTORY = [0.0, 1.0, 1.00001, 1.00002, 1.01, 1.01001, 1.01002, 1.01003, 1.01004, 1.05, 1.05001, 1.05002,
           1.05003, 1.05004, 1.05005]


class _Block:  # what iterate uses of a Block
    def with_anchors(self, q):
        return q


class _Quiet:
    def iteration(self, *args):
        pass


def _skeleton_stop(history, patience, tol):
    """Where tpc.algorithms.loop.iterate ends a loop whose steps reach ``history``."""
    def step(it, cur):
        change = abs(history[it] - history[it - 1]) / max(abs(history[it - 1]), 1e-12)
        rec = IterationRecord(it, history[it], None, None, np.inf, "scripted", True, 0.0, 0.0, 0.0, None)
        return Step(rec, Point(cur.q, None, history[it]), change=change)

    _, it, _ = iterate(_Block(), Point(np.zeros(1), None, history[0]), step, [], stage="s", observer=_Quiet(),
                       tol=tol, iterations=range(1, len(history)), patience=patience)
    return it


@pytest.mark.parametrize("patience", [1, 2, 3, 4, 5, 6])
def test_stop_index_is_the_loop_skeletons_rule(patience):
    from replication.bench_patience import stop_index

    assert stop_index(HISTORY, patience, 1e-4) == _skeleton_stop(HISTORY, patience, 1e-4)


def test_patience_block_renders_gains_against_the_default_and_is_carried():
    """One row per shown patience up to the measured one: the loops' wall against the default's
    (prorated by steps), the mean and largest gain of the stage value and the layouts gaining more
    than GAIN; replication/bench.py's full render keeps the block as it stands."""
    from replication import bench, bench_patience as bp

    slow = {"stage": "objective", "outcome": "converged", "history": HISTORY, "wall_s": 14.0}
    flat = {"stage": "objective/tdma", "outcome": "converged", "history": [0.0, 1.06, 1.06, 1.06, 1.06, 1.06],
            "wall_s": 5.0}
    data = {"date": "2026-12-21", "load": [1.0, 1.0, 1.0], "code": {"layouts": "abcdef1234567890"},
            "layouts": {"patience_max": 5, "sca_tol": 1e-4, "default": 3,
                        "rows": [{"K": 2, "seed": 25001, "loops": [slow]},
                                 {"K": 2, "seed": 25002, "loops": [slow, flat]}]}}
    lines = bp.render_block(data)
    text = "\n".join(lines)
    assert lines[0] == bp.BEGIN and lines[-1] == bp.END
    # patience 3 stops the slow loop at step 7 (1.01003), 4 at step 8, 5 at the last (1.05005); the flat
    # run (1.06) is 25002's best at every patience
    assert "| 3 (default) | 1.00x |" in text
    gain5 = 1.05005 / 1.01003 - 1.0
    row5 = next(line for line in lines if line.startswith("| 5 |"))
    assert f"{gain5 / 2:+.3%}" in row5 and f"{gain5:+.3%} (25001)" in row5 and "| 1: 25001 |" in row5
    assert not any(line.startswith("| 6 ") for line in lines)  # beyond the measured patience
    doc = "# Benchmarks\n\nother\n\n" + text + "\n"
    assert bp.carried_block(doc)[1] == bp.BEGIN
    assert bench.render({}, doc).count(bp.BEGIN) == 1
    assert bp.render_block({})[-1] == bp.END  # not measured yet


def test_run_table_counts_wins_and_what_dropping_runs_would_lose():
    """Per run of the max-min stage (each start on each horizon), at a patience: on how many
    layouts it is the best, its share of the loops' wall, and the loss without it (or without both
    runs of a start or a horizon); the closing line is computed from the same numbers."""
    from replication.bench_patience import RUNS, run_lines

    def loop(stage, value, wall):  # a loop that stops at once (patience 1: one calm step)
        return {"stage": stage, "history": [value, value, value], "wall_s": wall}

    values = {"objective": (1.0, 1.0), "objective/whole": (1.02, 1.0), "objective/tdma": (0.99, 1.01),
              "objective/tdma/whole": (1.0, 1.03)}  # run -> (layout 1, layout 2)
    rows = [{"seed": seed, "loops": [loop(n, values[n][i], 2.0 if "whole" in n else 1.0) for n in RUNS]}
            for i, seed in enumerate((7, 8))]
    text = "\n".join(run_lines(rows, 1, 1e-4))
    # seed 7: the sum-rate answer's whole run wins 1.02, the next best 1.0 (-1.961%); seed 8: TDMA's
    # whole run 1.03, then 1.01 (-1.942%), and 1.0 without both TDMA runs (-2.913%)
    assert "| the sum-rate answer, whole horizon | 1 | 33% | -0.980% | -1.961% (7) | 1 |" in text
    assert "| TDMA's split, whole horizon | 1 | 33% | -0.971% | -1.942% (8) | 1 |" in text
    assert "| both runs from TDMA's split | - | 50% | -1.456% | -2.913% (8) | 1 |" in text
    assert "| both whole-horizon runs | - | 67% | -1.951% | -1.961% (7) | 2 |" in text
    assert "| both half-horizon runs | - | 33% | +0.000% | +0.000% (7) | 0 |" in text
    assert ("no layout has its best from the runs the sum-rate answer, half horizon; TDMA's split, half horizon"
            in text and "without both half-horizon runs (+0.000% mean at 33% of the wall)" in text)
