"""Fig. 1: the layered full-power initial trajectory (3-D with the BSs, and altitude vs slot)."""

from replication.common import FIGURES, load
from tpc.plots import trajectory_figure


def main() -> None:
    run = load("seed-k4/pipeline")
    trajectory_figure(run.scenario, run.arrays["initial_q"],
                      "Fig. 1: layered initial trajectory at P_max (seed-k4)",
                      FIGURES / "fig1_initial_trajectory.png", m=run.summary["m"])


if __name__ == "__main__":
    main()
