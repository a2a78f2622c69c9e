"""Fig. 2: the optimised fly-hover-fly trajectory, hover points annotated with their coordinates; a
UAV that never transmits is named so in the legend (replication.captions.hover_words)."""

import numpy as np

from replication.captions import hover_words
from replication.common import FIGURES, load
from tpc.viz.plots import trajectory_figure


def main() -> None:
    run = load("seed-k4/pipeline")
    m = run.summary["m"]
    hover = np.asarray(run.q[:, :, m])
    trajectory_figure(run.scenario, run.q, "Fig. 2: optimised trajectory (seed-k4, fly-hover-fly SCA)",
                      FIGURES / "fig2_optimized_trajectory.png", hover=hover, m=m,
                      hover_words=hover_words(run.scenario, run.q, run.p, m))


if __name__ == "__main__":
    main()
