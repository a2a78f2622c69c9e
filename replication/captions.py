"""Captions of Figs. 2-4 in REPLICATION.md, computed from the runs the figures are drawn from, and
the legend words of Fig. 2 (:func:`hover_words`), so that the figure and its caption say the same
thing about a UAV that never transmits; and (:func:`facts`) the values that REPLICATION.md's prose
states outside the tables (thresholds, run counts), taken from the code that applies them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from replication import measures as M
from tpc.model import rates as model

#: A UAV "holds" a point when it moves at most this far (m) over the hover slots m..N+1-m.
HOLD_M = 0.01


def hover_words(sc, q: np.ndarray, p: np.ndarray, m: int) -> list[str]:
    """Per UAV, what its point at slot m is: "hover" for a UAV that transmits, and for one that
    transmits in none of the N slots "never transmits; held at" (it stays within HOLD_M over the
    hover slots) or "never transmits; at slot m" (it moves)."""
    tx = M.transmit_slots(sc, p)
    hold = q[:, :, m:sc.N + 2 - m]
    moved = np.linalg.norm(hold - hold[:, :, :1], axis=0).max(axis=1)  # [K] m
    return ["hover" if tx[k] else ("never transmits; held at" if moved[k] <= HOLD_M else "never transmits; at slot m")
            for k in range(sc.K)]


def _uavs(ks: list[int]) -> str:
    names = [str(k) for k in ks]
    return "UAV " + names[0] if len(names) == 1 else "UAVs " + ", ".join(names[:-1]) + " and " + names[-1]


def compute() -> dict[str, Any]:
    """The captions (Markdown sentences) of Figs. 2, 3 and 4, from results/seed-k4/pipeline and
    results/seed-k4/full-horizon."""
    from replication.common import load

    run = load("seed-k4/pipeline")
    sc, q, p, m = run.scenario, run.q, run.p, run.summary["m"]
    tx = M.transmit_slots(sc, p)
    words = hover_words(sc, q, p, m)
    silent = [k + 1 for k in range(sc.K) if tx[k] == 0]
    fig2 = (f"Fig. 2 is the seed's method's answer on seed-k4 (the points at the hover slot m = {m} in the "
            "legend).")
    if silent:
        held = all(words[k - 1].endswith("held at") for k in silent)
        fig2 += (f" {_uavs(silent)} transmit{'s' if len(silent) == 1 else ''} in none of the {sc.N} slots, so "
                 f"{'its' if len(silent) == 1 else 'their'} point in the legend is no hover of a link but where "
                 + ("it is held" if len(silent) == 1 else "they are held") + (" (still to within "
                 f"{HOLD_M:g} m over the hover slots)" if held else "") + "; the legend says so.")
    iq = run.arrays["initial_q"]
    sep = float(np.min(model.min_separation_m(iq[:, :, 1:-1])))
    fig3 = (f"Fig. 3: the rates per slot of the layered initial path at P_max (left) and of the optimised "
            f"trajectory (right). The initial path violates d_min = {sc.d_min_m:g} m (closest pair {sep:.1f} m), "
            "so its panel is not a feasible point of (6) and not where the SCA starts; it is drawn because it is "
            "the seed's Fig. 1 construction.")
    if sep >= sc.d_min_m:
        fig3 = ("Fig. 3: the rates per slot of the layered initial path at P_max (left; collision-free, closest "
                f"pair {sep:.1f} m) and of the optimised trajectory (right).")
    hover_stage = run.summary["stages"]["hover"]
    loops = [lp for lp in hover_stage["loops"] if lp["stage"] == "hover" or lp["stage"].startswith("hover/on-off")]
    shown = [lp for lp in loops if lp["stage"] == "hover"]
    kept = "the one kept" if hover_stage.get("on_off_start") is None else "not the one kept: an on/off start was"
    finals = ", ".join(f"`{lp['stage']}` {lp['objective_history'][-1]:.4f}" for lp in loops)
    fig4 = (f"Fig. 4 (not in the seed): true objective and surrogate per accepted SCA iteration. Step 1 ran "
            f"{len(loops)} hover start{'s' if len(loops) != 1 else ''}; the panel shows "
            + (f"one of them, `hover` (the SCA from the initial guess at P_max, {len(shown[0]['history'])} "
               f"iterations; {kept})"
               if shown and len(loops) > 1 else "it")
            + f". Final sum rates at the hover slot (bit/s/Hz): {finals}.")
    return {"fig2": fig2, "fig3": fig3, "fig4": fig4, "fig3_initial_min_separation_m": sep,
            "hover_starts": len(loops), "silent": silent}


def fig3_initial_label(sc, q_initial: np.ndarray) -> str:
    """Fig. 3's label of the initial panel, saying when the path is not collision-free."""
    sep = float(np.min(model.min_separation_m(q_initial[:, :, 1:-1])))
    if sep < sc.d_min_m:
        return f"initial (layered, P_max; violates d_min: closest pair {sep:.1f} m)"
    return "initial (layered, P_max)"


def facts(n: dict[str, Any]) -> dict[str, Any]:
    """Values and sentences of REPLICATION.md's prose, from the code that applies them: the fairness
    table's "silent" threshold, the fewest timing runs, and whether the pipeline's rows of the
    later sweep equal the earlier ones. ``n`` is numbers.json so far."""
    from replication.timings import MIN_RUNS
    from tpc.model.checker import SILENT_RATE_BPS_HZ

    j = n["sweep"].get("joint_vs_seed") or {}
    same, of = j.get("pipeline_rows_unchanged"), j.get("pipeline_rows_compared")
    if not of:
        rows = "No pipeline rows are common to the two sweeps, so whether its code path changed is not known"
    elif same == of:
        rows = (f"The pipeline's rows of the later sweep equal the earlier ones ({same} of {of}, below), so its "
                "code path did not change in between")
    else:
        rows = (f"The pipeline's rows of the later sweep differ from the earlier ones on {of - same} of {of} "
                "layouts, so its code path changed in between")
    return {"silent_rate_bps_hz": SILENT_RATE_BPS_HZ, "timing_min_runs": MIN_RUNS, "sweep_pipeline_rows": rows}
