"""Fig. 4 (not in the seed): SCA convergence per stage, true objective and surrogate per iteration."""

from replication.common import FIGURES, load
from tpc.viz.plots import convergence_figure


def _series(loop: dict) -> tuple[list[float], list[float | None]]:
    acc = [r for r in loop["history"] if r["accepted"]]
    return [r["true_objective"] for r in acc], [r["surrogate_objective"] for r in acc]


def main() -> None:
    pipe = load("seed-k4/pipeline").summary
    bench = load("seed-k4/full-horizon").summary
    panels = []
    for stage, label in (("hover", "step 1: hover points"), ("flight_sca", "step 3: flight phase")):
        for loop in pipe["stages"][stage]["loops"]:
            if loop["stage"] in ("hover", "flight", "flight-back"):
                panels.append((f"{label} ({loop['stage']})", *_series(loop)))
    for loop in bench["stages"]["full_horizon_sca"]["loops"]:
        panels.append(("benchmark: full-horizon SCA", *_series(loop)))
    convergence_figure(panels, FIGURES / "fig4_sca_convergence.png")


if __name__ == "__main__":
    main()
