"""The seed-k4 runs: the fly-hover-fly pipeline (the seed's method), the full-horizon SCA benchmark
from the same start and from three asymmetric starts (claim 12), the pipeline at N = LONG_SLOTS (claim
14), the default scheme ``joint``, the trajectory-only / power-only ablations, and the default scheme
under the max-min and proportional-fairness objectives (the price of fairness). Writes results/seed-k4/<scheme>/.

Also writes ``recordings/seed-k4.rrd``, a Rerun recording of every SCA iteration of the pipeline run
(:mod:`tpc.viz.recording`; open it with ``rerun recordings/seed-k4.rrd``). Per-iteration trajectories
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
from tpc.model.objective import Objective
from tpc.schemes.pipeline import solve, solve_full_horizon
from tpc.model.settings import Settings
from tpc.core.durable import write_atomic

SETTINGS = Settings()
#: The seed's algorithm with none of this package's additions: hover SCA from P_max only, flight
#: SCA expanded at the current iterate, no power polish.
BARE = Settings(hover_on_off_starts=False, power_polish_steps=0, extrapolate=False)
RECORDING = RECORDINGS / "seed-k4.rrd"
#: Feasible starts of the full-horizon SCA that do not impose Lemma 1's symmetry (claim 12): names
#: and what each is, built by :func:`asymmetric_starts` from the pipeline's run.
ASYMMETRIC_STARTS = {
    "start-out-final-back": "out leg the pipeline's SCA start (FPP-SCA path at P_max), return leg the "
                            "pipeline's optimised out leg mirrored, hover at the pipeline's hover powers",
    "final-out-trajectory-only-back": "out leg the pipeline's optimised one, return leg the trajectory-only "
                                      "ablation's optimised out leg mirrored (same hover points and m), at its P_max",
    "start-half-power-back": "the pipeline's SCA start (symmetric in q), every power at P_max on the out leg "
                             "and the hover, P_max / 2 on the return leg",
}
#: A horizon long enough for the seed's N >> M (claim 14), run with the seed's method only.
LONG_SLOTS = 2201
#: The objectives besides the sum that REPLICATION.md's "price of fairness" compares (model §10).
FAIR_OBJECTIVES = ("max-min", "proportional")


def record_pipeline(sc, key: str):
    """Solve the pipeline with a RerunRecorder attached; the file appears only when complete
    (:func:`tpc.core.durable.write_atomic`)."""
    from tpc.viz.recording import RerunRecorder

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


def asymmetric_starts(pipe, traj) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The starts :data:`ASYMMETRIC_STARTS` names, (q [3, K, N+2] m, p [K, N+2] W) each, from the
    cached pipeline and trajectory-only runs ``pipe``, ``traj`` (replication.common.Run). Each
    joins two legs that end at the same hover points, so each is feasible when those runs are
    (the full-horizon SCA checks it); none is symmetric."""
    from tpc.algorithms.assembly import assemble

    sc, m = pipe.scenario, pipe.summary["m"]
    sq, sp, fq, fp = pipe.arrays["start_q"], pipe.arrays["start_p"], pipe.q, pipe.p
    q_h, p_h = fq[:, :, m], fp[:, m]
    out = {
        "start-out-final-back": assemble(sc, sq[:, :, 1:m], sp[:, 1:m], q_h, p_h, m, fq[:, :, 1:m], fp[:, 1:m]),
    }
    if traj.summary["m"] == m and np.allclose(traj.q[:, :, m], q_h):
        out["final-out-trajectory-only-back"] = assemble(sc, fq[:, :, 1:m], fp[:, 1:m], q_h, p_h, m,
                                                         traj.q[:, :, 1:m], traj.p[:, 1:m])
    p_half = np.full_like(sp, sc.p_max_w)
    p_half[:, sc.slots + 2 - m:] *= 0.5
    p_half[:, [0, -1]] = 0.0
    out["start-half-power-back"] = (sq.copy(), p_half)
    return out


def recording_key() -> str | None:
    from tpc.viz.rrd_reader import read_properties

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
    ablations = {scheme: cached(f"seed-k4/{scheme}", sc, SETTINGS, scheme, lambda s=scheme: solve(sc, SETTINGS, scheme=s))
                 for scheme in ("trajectory-only", "power-only")}
    for name, (q0, p0) in asymmetric_starts(pipe, ablations["trajectory-only"]).items():  # claim 12
        cached(f"seed-k4/full-horizon-from-{name}", sc, SETTINGS, f"full-horizon+start={name}",
               lambda q0=q0, p0=p0: solve_full_horizon(sc, q0, p0, SETTINGS))
    long = sc.replace(slots=LONG_SLOTS)  # claim 14: N >> M at a horizon where it can hold
    cached(f"seed-k4/pipeline-n{LONG_SLOTS}", long, SETTINGS, "pipeline", lambda: solve(long, SETTINGS, scheme="pipeline"))
    for kind in FAIR_OBJECTIVES:  # the price of fairness (model §10): the default scheme, other objectives
        cached(f"seed-k4/joint-{kind}", sc, SETTINGS, f"joint+{kind}",
               lambda k=kind: solve(sc, SETTINGS, scheme="joint", objective=Objective(k)))


if __name__ == "__main__":
    main()
