"""What a recording costs (pytest-benchmark; with the project's ``--benchmark-disable`` this runs
once as a plain test).

A solve with no observer and the same solve with a :class:`~tpc.viz.recording.RerunRecorder` that
really writes every iteration to an ``.rrd`` file are timed side by side in one run, interleaved,
medians of a few rounds. The recorder must have written the iterations (else the comparison would
be of two identical code paths), and may cost something but not dominate: the ratio's bound is
wide (5x) so machine noise never fails it, while a recorder that re-sends the scene every
iteration or blocks on its sink would.
"""

from __future__ import annotations

import statistics
import time

import pytest

from tests.helpers import tiny
from tpc.schemes.pipeline import solve
from tpc.model.settings import Settings

SETTINGS = Settings(sca_max_iter=10, hover_max_iter=20)
ROUNDS = 3
#: Recorded solve / plain solve, medians; measured about 1.5-2 on this kind of scenario.
RECORDER_RATIO_LIMIT = 5.0


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def test_a_writing_recorder_costs_less_than_the_bound(benchmark, tmp_path):
    pytest.importorskip("rerun")
    from tpc.viz.recording import RerunRecorder
    from tpc.viz.rrd_reader import read_rrd

    sc = tiny(K=3, N=21)  # ~0.25 s a solve: long enough that timer noise stays small

    def recorded(i):
        path = tmp_path / f"run{i}.rrd"
        with RerunRecorder(sc, path) as rec:
            sol = solve(sc, SETTINGS, rec, scheme="pipeline")
            rec.record_final(sol.q, sol.p, sc.slot_s)
        return sol, path

    # warm-up: CVXPY/Clarabel first compilations, and the Rerun SDK's one-time start (~0.25 s)
    recorded("warm-up")

    times: dict[str, list[float]] = {"none": [], "recorder": []}
    for i in range(ROUNDS):  # interleaved, so drift in machine load hits both alike
        plain, t = _timed(lambda: solve(sc, SETTINGS, None, scheme="pipeline"))
        times["none"].append(t)
        (sol, path), t = _timed(lambda i=i: recorded(i))
        times["recorder"].append(t)
    # the recorder really wrote: one timeline per SCA stage, and the same answer as without it
    timelines = {name for row in read_rrd(path) for name in row.times}
    assert {"iter_hover", "iter_flight"} <= timelines, timelines
    assert path.stat().st_size > 10_000
    assert sol.average_sum_rate_bps_hz == plain.average_sum_rate_bps_hz
    med = {k: statistics.median(v) for k, v in times.items()}
    ratio = med["recorder"] / med["none"]
    benchmark.extra_info.update({"median_s": med, "recorder_ratio": ratio})
    print(f"\nsolve medians over {ROUNDS} rounds: no observer {med['none']:.3f} s, "
          f"RerunRecorder {med['recorder']:.3f} s (x{ratio:.3f})")
    benchmark.pedantic(solve, args=(sc, SETTINGS, None), kwargs={"scheme": "pipeline"}, rounds=1, iterations=1)
    assert ratio < RECORDER_RATIO_LIMIT, f"recording costs x{ratio:.2f} (bound {RECORDER_RATIO_LIMIT})"
