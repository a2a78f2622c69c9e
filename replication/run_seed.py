"""The seed-k4 runs: the fly-hover-fly pipeline, the full-horizon SCA benchmark from the same start,
and the trajectory-only / power-only ablations. Writes results/seed-k4/<scheme>/."""

from __future__ import annotations

from replication.common import cached, seed_scenario
from tpc.pipeline import solve, solve_full_horizon
from tpc.settings import Settings

SETTINGS = Settings()


def main() -> None:
    sc = seed_scenario()
    print("seed-k4:")
    pipe = cached("seed-k4/pipeline", sc, SETTINGS, "pipeline", lambda: solve(sc, SETTINGS))

    def bench():
        return solve_full_horizon(sc, pipe.arrays["start_q"], pipe.arrays["start_p"], SETTINGS)

    cached("seed-k4/full-horizon", sc, SETTINGS, "full-horizon", bench)
    for scheme in ("trajectory-only", "power-only"):
        cached(f"seed-k4/{scheme}", sc, SETTINGS, scheme, lambda s=scheme: solve(sc, SETTINGS, scheme=s))


if __name__ == "__main__":
    main()
