"""Fig. 1: the layered full-power initial trajectory (3-D with the BSs, and altitude vs slot).

This is the seed's §V.B initial route read as its text says: every UAV first ascends to its own
layer, then heads straight to its hover point (measures.ascend_initial; the solver's slot search
starts from the same construction with the lowest layer at H_min). It is not collision-free, so
it is not where the SCA starts (the FPP-SCA path is); the title says so, with the closest pair
computed from the trajectory.
"""

import numpy as np

from replication.common import FIGURES, load
from replication.measures import ascend_initial
from tpc.model import rates as model
from tpc.viz.plots import trajectory_figure


def main() -> None:
    run = load("seed-k4/pipeline")
    q, _ = ascend_initial(run.scenario, run.arrays["initial_q"], run.summary["m"])
    closest = float(np.min(model.min_separation_m(q[:, :, 1:-1])))
    sc = run.scenario
    note = (f"violates d_min (closest pair {closest:.1f} m < {sc.d_min_m:g} m); not the SCA start"
            if closest < sc.d_min_m * (1 - 1e-6) else "collision-free")
    trajectory_figure(sc, q, f"Fig. 1: layered initial trajectory at P_max, every UAV first ascends (seed-k4)\n{note}",
                      FIGURES / "fig1_initial_trajectory.png", m=run.summary["m"])


if __name__ == "__main__":
    main()
