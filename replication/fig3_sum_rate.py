"""Fig. 3: per-UAV and aggregate rate (bit/s/Hz) versus slot, initial versus optimised."""

from replication.common import FIGURES, load
from tpc.plots import rate_figure


def main() -> None:
    run = load("seed-k4/pipeline")
    rate_figure(run.scenario, [
        ("initial (layered, P_max)", run.arrays["initial_q"], run.arrays["initial_p"]),
        ("optimised (fly-hover-fly SCA)", run.q, run.p),
    ], FIGURES / "fig3_sum_rate.png")


if __name__ == "__main__":
    main()
