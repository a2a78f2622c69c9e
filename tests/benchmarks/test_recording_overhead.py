"""Overhead of the observer hook (pytest-benchmark; with the project's ``--benchmark-disable`` this
runs once as a plain test).

Recording off must cost nothing: the pipeline's default (``observer=None``) and an explicit no-op
``Observer()`` are timed side by side in one run, interleaved, medians of a few rounds; the ratio
gets a wide margin so machine noise never fails it. The ratio with a RerunRecorder attached is
reported (benchmark ``extra_info`` and stdout), not asserted tightly.
"""

from __future__ import annotations

import statistics
import time

import pytest

from tests.helpers import tiny
from tpc.observe import Observer
from tpc.pipeline import solve
from tpc.settings import Settings

SETTINGS = Settings(sca_max_iter=10, hover_max_iter=20)
ROUNDS = 5


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def test_recording_off_costs_nothing(benchmark, tmp_path):
    pytest.importorskip("rerun")
    from tpc.recording import RerunRecorder

    sc = tiny(K=3, N=21)  # ~0.25 s a solve: long enough that timer noise stays small

    def recorded(i):
        with RerunRecorder(sc, tmp_path / f"run{i}.rrd") as rec:
            sol = solve(sc, SETTINGS, rec, scheme="pipeline")
            rec.record_final(sol.q, sol.p, sc.slot_s)

    # warm-up: CVXPY/Clarabel first compilations, and the Rerun SDK's one-time start (~0.25 s)
    recorded("warm-up")

    times = {"none": [], "observer": [], "recorder": []}
    for i in range(ROUNDS):  # interleaved, so drift in machine load hits all three alike
        times["none"].append(_timed(lambda: solve(sc, SETTINGS, None, scheme="pipeline")))
        times["observer"].append(_timed(lambda: solve(sc, SETTINGS, Observer(), scheme="pipeline")))
        times["recorder"].append(_timed(lambda i=i: recorded(i)))
    med = {k: statistics.median(v) for k, v in times.items()}
    off_ratio = med["observer"] / med["none"]
    on_ratio = med["recorder"] / med["none"]
    benchmark.extra_info.update({"median_s": med, "off_ratio": off_ratio, "recorder_ratio": on_ratio})
    print(f"\nsolve medians over {ROUNDS} rounds: default {med['none']:.3f} s, Observer() "
          f"{med['observer']:.3f} s (x{off_ratio:.3f}), RerunRecorder {med['recorder']:.3f} s (x{on_ratio:.3f})")
    benchmark.pedantic(solve, args=(sc, SETTINGS, Observer()), rounds=1, iterations=1)
    assert off_ratio < 1.5
    assert on_ratio < 5.0  # loose: recording is allowed to cost something, not to dominate
