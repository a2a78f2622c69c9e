"""What a Rerun recording of :class:`tpc.viz.recording.RerunRecorder` is made of: its entities,
timelines, colours and the blueprint the viewer opens on.

Layout (``<stage>`` is the stage name made entity- and timeline-safe by :func:`stage_slug`, e.g.
``fpp/m=101`` -> ``fpp_m101``; UAVs are numbered 1..K as in the figures, so ``uav/1`` is
``q[:, 0]``; colours are :data:`tpc.viz.palette.UAV_COLOURS`, those of the figures):

static (logged once)
    ``world`` (view coordinates, z up), ``world/bs`` (labelled BSs), ``world/start`` (labelled
    start points), ``world/altitude_band`` (two rectangles at h_min and h_max around the scene).
timeline ``iter_<stage>`` (sequence = ``IterationRecord.iteration``), one row per observer call
    ``world/<stage>/uav/<k>/trajectory`` (line strip through every column of the iterate, anchors
    included), ``world/<stage>/slots`` (every slot position of every UAV), ``world/<stage>/anchors``
    (the block's fixed first and last columns: the start and, for a leg, the hover point; in the
    ``hover`` stage the hover point is the one free column), ``plots/<stage>/power/uav<k>`` (bar
    chart of the per-slot power, rate stages only), scalars ``plots/<stage>/true_objective``,
    ``surrogate_objective``, ``fpp_slack_m2``, ``min_separation_m``, ``solve_time_s``,
    ``wall_time_s`` (a scalar whose record value is ``None`` or not finite is not logged at that
    iteration), and the text log ``logs/<stage>``. For a rejected iterate the trajectory and power
    are the previous accepted iterate (what the solver passes), the scalars are the record's.
timeline ``time_s`` (duration, one step per slot), from :meth:`tpc.viz.recording.RerunRecorder.record_final`
    ``world/final/uav/<k>/position`` (the UAV moving along), ``world/final/uav/<k>/path`` (static,
    the whole path), ``plots/final/power/uav<k>``, ``plots/final/rate/uav<k>``,
    ``plots/final/sum_rate_bps_hz`` and ``plots/final/average_rate_bps_hz`` (a bar per UAV: who is served).

A stage that starts again under a name already recorded gets its own slug (``hover_2``, ...).
Positions are stored as float32 (Rerun's ``Position3D``), scalars and powers as float64. A blueprint
(one tab per stage: the 3-D view beside its plots, and a playback tab; time panel on
``iter_flight``) is sent when the recorder closes, so the viewer opens on it.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

import numpy as np

from tpc.viz.palette import UAV_COLOURS  # not tpc.viz.plots: no matplotlib

if TYPE_CHECKING:  # pragma: no cover
    import rerun.blueprint as rrb

FINAL_TIMELINE = "time_s"
#: IterationRecord field -> scalar entity name under ``plots/<stage>/``.
SCALARS = {
    "true_objective": "true_objective",
    "surrogate_objective": "surrogate_objective",
    "slack_m2": "fpp_slack_m2",
    "min_separation_m": "min_separation_m",
    "solve_time_s": "solve_time_s",
    "wall_time_s": "wall_time_s",
}
STATIC_ENTITIES = ("world", "world/bs", "world/start", "world/altitude_band")
#: point radii (Rerun's UI points are negative radii)
TRAJECTORY_RADIUS, SLOT_RADIUS, ANCHOR_RADIUS, CUT_RADIUS = -1.5, -2.5, -5.0, -4.0


def stage_slug(stage: str) -> str:
    """``"fpp/m=101"`` -> ``"fpp_m101"``, ``"flight-back"`` -> ``"flight_back"``: one entity-path
    part and a timeline-name suffix."""
    s = re.sub(r"[^0-9A-Za-z]+", "_", stage.replace("=", "")).strip("_")
    return s or "stage"


def timeline_of(slug: str) -> str:
    return f"iter_{slug}"


def uav_colour(k: int) -> tuple[int, int, int]:
    return UAV_COLOURS[k % len(UAV_COLOURS)]


def packed_colours(K: int) -> np.ndarray:
    """[K] uint32 0xRRGGBBAA of UAVs 0..K-1: Rerun's fast path (no per-call colour parsing)."""
    return np.array([(r << 24) | (g << 16) | (b << 8) | 0xFF for r, g, b in map(uav_colour, range(K))],
                    dtype=np.uint32)


def build_blueprint(stages: list, final: bool, K: int) -> "rrb.Blueprint":
    """One tab per stage (3-D view | objective, slack, separation, timing, power, log) and a
    playback tab for the final trajectory (``final``: one was recorded); opens on the flight SCA
    (else the last stage). ``stages``: the recorder's stages in the order they were recorded, each
    with its ``name``, ``slug`` and ``has_power`` / ``has_slack`` / ``has_segments`` /
    ``has_step_size`` flags (:meth:`tpc.viz.recording.RerunRecorder.blueprint`); ``K`` UAVs."""
    import rerun.blueprint as rrb

    statics = ["+ $origin", "+ $origin/bs", "+ $origin/start", "+ $origin/altitude_band"]
    tabs = []
    for st in stages:
        s = st.slug
        plots = [rrb.TimeSeriesView(origin=f"plots/{s}", name="objective (bit/s/Hz, block sum)",
                                    contents=["+ $origin/true_objective", "+ $origin/surrogate_objective"])]
        if st.has_slack:
            plots.append(rrb.TimeSeriesView(origin=f"plots/{s}", name="FPP slack sum (m^2)",
                                            contents=["+ $origin/fpp_slack_m2"]))
        plots.append(rrb.TimeSeriesView(origin=f"plots/{s}", name="min pairwise separation (m)",
                                        contents=["+ $origin/min_separation_m"]))
        plots.append(rrb.TimeSeriesView(origin=f"plots/{s}", name="solver / wall time (s)",
                                        contents=["+ $origin/solve_time_s", "+ $origin/wall_time_s"]))
        if st.has_segments:
            plots.append(rrb.TimeSeriesView(origin=f"plots/{s}", name="separation pairs kept per sweep",
                                            contents=["+ $origin/kept_pairs"]))
        if st.has_step_size:
            plots.append(rrb.TimeSeriesView(origin=f"plots/{s}", name="parallel mode: step length kept",
                                            contents=["+ $origin/step_size"]))
        if st.has_power:
            plots.append(rrb.Horizontal(*[
                rrb.BarChartView(origin=f"plots/{s}/power/uav{k + 1}", name=f"UAV {k + 1} power (W)")
                for k in range(K)]))
        plots.append(rrb.TextLogView(origin=f"logs/{s}", name="log"))
        view3d = rrb.Spatial3DView(origin="world", name=f"{st.name} trajectories",
                                   contents=statics + [f"+ $origin/{s}/**"])
        tabs.append(rrb.Horizontal(view3d, rrb.Vertical(*plots), column_shares=[3, 2], name=st.name))
    if final:
        view3d = rrb.Spatial3DView(origin="world", name="final trajectory", contents=statics + ["+ $origin/final/**"])
        plots = rrb.Vertical(
            rrb.TimeSeriesView(origin="plots/final", name="sum rate (bit/s/Hz)", contents=["+ $origin/sum_rate_bps_hz"]),
            rrb.TimeSeriesView(origin="plots/final/rate", name="rate per UAV (bit/s/Hz)"),
            rrb.TimeSeriesView(origin="plots/final/power", name="power (W)"),
            rrb.BarChartView(origin="plots/final/average_rate_bps_hz", name="average rate per UAV 1..K (bit/s/Hz)"),
        )
        tabs.append(rrb.Horizontal(view3d, plots, column_shares=[3, 2], name="final (playback)"))
    if not tabs:
        return rrb.Blueprint(rrb.Spatial3DView(origin="world", name="scenario"), collapse_panels=False)
    names = [st.name for st in stages]
    active = names.index("flight") if "flight" in names else len(names) - 1 if names else 0
    slugs = [st.slug for st in stages]
    timeline = timeline_of(slugs[active]) if slugs else FINAL_TIMELINE
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=active), rrb.TimePanel(timeline=timeline),
                         rrb.SelectionPanel(state="collapsed"))
