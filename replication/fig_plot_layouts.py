"""``tpc plot`` on a test layout for K = 2, 4, 8 and 16 UAVs: figures/plot_k2.png ... plot_k16.png.

The layout (:func:`layout`): the starts on a 30 m grid around the origin, the BSs on a circle of
220 m, 61 slots (81 for K = 16, which needs more slots to reach its hover points without
collisions). Each is solved with the ``pipeline`` scheme, one hover candidate and at most 10 SCA
iterations (a quick solve, not the replication's settings), cached in ``results/plot-layout/k<K>``
like every other solve of ``make replicate`` (about 20 s in all when nothing is cached, on two
cores), and drawn by :func:`tpc.viz.plots.result_figure`, what ``tpc plot`` draws. Run by
``make replicate`` (after the seed figures) and by ``make plot-figures``.
"""

from __future__ import annotations

import numpy as np

from replication.common import FIGURES, cached
from tpc.viz.plots import result_figure
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings

KS = (2, 4, 8, 16)
SETTINGS = Settings(hover_candidates=1, sca_max_iter=10)


def layout(K: int) -> Scenario:
    """The test layout with K UAVs (seed radio values, the band [100, 200] m)."""
    starts = [[30.0 * (k % 4) - 45.0, 30.0 * (k // 4) - 45.0, 100.0] for k in range(K)]
    angle = 2 * np.pi * np.arange(K) / K + 0.3
    bss = [[round(220.0 * float(np.cos(a)), 1), round(220.0 * float(np.sin(a)), 1), 0.0] for a in angle]
    return Scenario(name=f"plot-layout-k{K}", slots=61 if K <= 8 else 81, h_min_m=100.0, h_max_m=200.0,
                    v_level_mps=20.0, v_ascend_mps=5.0, v_descend_mps=5.0, d_min_m=20.0, p_max_w=1.0,
                    bandwidth_hz=1e7, noise_psd_dbm_per_hz=-160.0, gain_1m_db=-50.0,
                    uav_start_m=starts, bs_m=bss)


def main() -> None:
    from tpc import solve
    from tpc.model.checker import check

    print("plot layouts:")
    for K in KS:
        sc = layout(K)
        run = cached(f"plot-layout/k{K}", sc, SETTINGS, "pipeline", lambda sc=sc: solve(sc, SETTINGS, scheme="pipeline"))
        q, p, m = run.q, run.p, run.summary["m"]
        sbar = check(sc, q, p).average_sum_rate_bps_hz
        path = FIGURES / f"plot_k{K}.png"
        result_figure(sc, q, p, f"{sc.name} (pipeline scheme, quick settings): K = {K}, N = {sc.N}, S-bar {sbar:.4f} bit/s/Hz", path, m=m)
        print(f"  {path.name}: written")


if __name__ == "__main__":
    main()
