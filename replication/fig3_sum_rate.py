"""Fig. 3: per-UAV and aggregate rate (bit/s/Hz) versus slot, initial versus optimised; the initial
panel says when the layered path is not collision-free (replication.captions.fig3_initial_label)."""

from replication.captions import fig3_initial_label
from replication.common import FIGURES, load
from tpc.viz.plots import rate_figure


def main() -> None:
    run = load("seed-k4/pipeline")
    rate_figure(run.scenario, [
        (fig3_initial_label(run.scenario, run.arrays["initial_q"]), run.arrays["initial_q"], run.arrays["initial_p"]),
        ("optimised (fly-hover-fly SCA)", run.q, run.p),
    ], FIGURES / "fig3_sum_rate.png")


if __name__ == "__main__":
    main()
