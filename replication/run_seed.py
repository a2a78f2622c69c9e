"""The seed-k4 runs: the fly-hover-fly pipeline (the seed's method), the full-horizon SCA benchmark
from the same start, the default scheme ``joint``, the trajectory-only / power-only ablations, and the default scheme
under the max-min and proportional-fairness objectives (the price of fairness). Writes results/seed-k4/<scheme>/.

Also writes ``recordings/seed-k4.rrd``, a Rerun recording of every SCA iteration of the pipeline run
(:mod:`tpc.recording`; open it with ``rerun recordings/seed-k4.rrd``). Per-iteration trajectories
are not part of the cached result, so the recorder rides along with the pipeline's compute step:
a fresh solve writes the recording at no extra solve. The recording carries the run's cache key
(recording property ``tpc.cache_key``); when the result is cached but the recording is missing or
has another key, the pipeline is solved once more with the recorder attached (deterministic,
about 25 s) and the cached result is left untouched.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from replication.common import RECORDINGS, cache_key, cached, seed_scenario
from tpc.objective import Objective
from tpc.pipeline import solve, solve_full_horizon
from tpc.settings import Settings
from tpc.storage import write_atomic

SETTINGS = Settings()
#: The seed's algorithm with none of this package's additions: hover SCA from P_max only, flight
#: SCA expanded at the current iterate, no power polish.
BARE = Settings(hover_on_off_starts=False, power_polish_steps=0, extrapolate=False)
RECORDING = RECORDINGS / "seed-k4.rrd"
#: The objectives besides the sum that REPLICATION.md's "price of fairness" compares (model §10).
FAIR_OBJECTIVES = ("max-min", "proportional")


def record_pipeline(sc, key: str):
    """Solve the pipeline with a RerunRecorder attached; the file appears only when complete
    (:func:`tpc.storage.write_atomic`)."""
    from tpc.recording import RerunRecorder

    solved = []

    def fill(tmp: Path) -> None:
        with RerunRecorder(sc, tmp, properties={"cache_key": key, "scheme": "pipeline"}) as rec:
            sol = solve(sc, SETTINGS, rec, scheme="pipeline")
            rec.record_final(sol.q, sol.p, sc.slot_s)
        if rec.error is not None:  # close() reports a failed write instead of raising
            raise OSError(rec.error)
        solved.append(sol)

    RECORDING.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(RECORDING, fill)
    return solved[0]


def recording_key() -> str | None:
    from tpc.recording import read_properties

    try:
        return read_properties(RECORDING).get("cache_key") if RECORDING.is_file() else None
    except Exception:  # an unreadable recording is re-made
        return None


def main() -> None:
    sc = seed_scenario()
    print("seed-k4:")
    key = cache_key(sc, SETTINGS, "pipeline")
    pipe = cached("seed-k4/pipeline", sc, SETTINGS, "pipeline", lambda: record_pipeline(sc, key))
    if recording_key() != pipe.meta["key"]:
        print("  recordings/seed-k4.rrd: solving the pipeline again with the recorder ...", flush=True)
        sol = record_pipeline(sc, pipe.meta["key"])
        if not (np.array_equal(sol.q, pipe.q) and np.array_equal(sol.p, pipe.p)):
            print("  recordings/seed-k4.rrd: WARNING: the recorded solve differs from the cached result")
    print(f"  recordings/seed-k4.rrd: {RECORDING.stat().st_size / 1e6:.1f} MB")

    def bench():
        return solve_full_horizon(sc, pipe.arrays["start_q"], pipe.arrays["start_p"], SETTINGS)

    cached("seed-k4/full-horizon", sc, SETTINGS, "full-horizon", bench)
    cached("seed-k4/joint", sc, SETTINGS, "joint", lambda: solve(sc, SETTINGS, scheme="joint"))
    cached("seed-k4/pipeline-bare", sc, BARE, "pipeline", lambda: solve(sc, BARE, scheme="pipeline"))
    for scheme in ("trajectory-only", "power-only"):
        cached(f"seed-k4/{scheme}", sc, SETTINGS, scheme, lambda s=scheme: solve(sc, SETTINGS, scheme=s))
    for kind in FAIR_OBJECTIVES:  # the price of fairness (model §10): the default scheme, other objectives
        cached(f"seed-k4/joint-{kind}", sc, SETTINGS, f"joint+{kind}",
               lambda k=kind: solve(sc, SETTINGS, scheme="joint", objective=Objective(k)))


if __name__ == "__main__":
    main()
