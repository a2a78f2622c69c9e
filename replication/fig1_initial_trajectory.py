"""Fig. 1: the layered full-power initial trajectory (3-D with the BSs, and altitude vs slot).

This is the seed's §V.B initial route. It is not collision-free, so it is not where the SCA starts
(the FPP-SCA path is); the title says so, with the closest pair computed from the trajectory.
"""

import numpy as np

from replication.common import FIGURES, load
from tpc import model
from tpc.plots import trajectory_figure


def main() -> None:
    run = load("seed-k4/pipeline")
    q = run.arrays["initial_q"]
    closest = float(np.min(model.min_separation_m(q[:, :, 1:-1])))
    sc = run.scenario
    note = (f"violates d_min (closest pair {closest:.1f} m < {sc.d_min_m:g} m); not the SCA start"
            if closest < sc.d_min_m * (1 - 1e-6) else "collision-free")
    trajectory_figure(sc, q, f"Fig. 1: layered initial trajectory at P_max (seed-k4)\n{note}",
                      FIGURES / "fig1_initial_trajectory.png", m=run.summary["m"])


if __name__ == "__main__":
    main()
