"""Rerun recordings of every SCA iteration (issue 4): watch a run in the Rerun viewer, read it back
in a test.

:class:`RerunRecorder` is an :class:`~tpc.observe.Observer` that writes one ``.rrd`` file::

    with RerunRecorder(scenario, "run.rrd") as rec:
        sol = solve(scenario, settings, rec)          # or Fanout(ProgressPrinter(), rec)
        rec.record_final(sol.q, sol.p, scenario.slot_s)

then ``rerun run.rrd`` opens it (``tpc solve SCENARIO --out DIR --record run.rrd`` does the same).
Nothing here is imported unless a recording is asked for: the solver's default observer is the
no-op :class:`~tpc.observe.Observer`, so recording off costs nothing.

Layout (``<stage>`` is the stage name made entity- and timeline-safe by :func:`stage_slug`, e.g.
``fpp/m=101`` -> ``fpp_m101``; UAVs are numbered 1..K as in the figures, so ``uav/1`` is
``q[:, 0]``; colours are :data:`tpc.plots.UAV_COLOURS`):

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
timeline ``time_s`` (duration, one step per slot), from :meth:`RerunRecorder.record_final`
    ``world/final/uav/<k>/position`` (the UAV moving along), ``world/final/uav/<k>/path`` (static,
    the whole path), ``plots/final/power/uav<k>``, ``plots/final/rate/uav<k>``,
    ``plots/final/sum_rate_bps_hz`` and ``plots/final/average_rate_bps_hz`` (a bar per UAV: who is served).

A stage that starts again under a name already recorded gets its own slug (``hover_2``, ...).
Positions are stored as float32 (Rerun's ``Position3D``), scalars and powers as float64. A blueprint
(one tab per stage: the 3-D view beside its plots, and a playback tab; time panel on
``iter_flight``) is sent when the recorder closes, so the viewer opens on it. Logging runs in Rerun's strict mode, scoped to the recorder's own
calls (:func:`_strict`): a logging mistake raises instead of warning.

:func:`read_rrd` reads a recording back with ``rerun.chunk.RrdReader`` (no ``catalog`` extra
needed), as rows per entity.

With the replication cache (``replication/run_seed.py``): per-iteration iterates are not stored in a
result folder, so a recording cannot be rebuilt from ``summary.json``; the recorder is attached to
the pipeline's compute step, and when the result is cached but the recording is missing or was made
for another cache key (the recording property ``tpc.cache_key``), the pipeline is solved again
with the recorder attached (deterministic).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator

import numpy as np

# The Rerun SDK's own log lines (Rust, on stderr) about a failed file write would repeat, in
# several lines, what RerunRecorder.close reports in one (RerunRecorder.error); a RUST_LOG the
# user set is kept. Read once, when the bindings are first imported.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off,re_sdk=off")

import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402
from rerun.error_utils import catch_and_log_exceptions  # noqa: E402

from tpc import model  # noqa: E402
from tpc.observe import Observer  # noqa: E402
from tpc.plots import UAV_COLOURS  # noqa: E402
from tpc.scenario import Scenario  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    from tpc.records import IterationRecord

APPLICATION_ID = "tpc"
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


@contextlib.contextmanager
def _strict() -> Iterator[None]:
    """Rerun's strict mode for this block only (thread-local): archetype construction and
    logging errors raise instead of being turned into warnings; the global mode is untouched."""
    with catch_and_log_exceptions(context="tpc.recording", strict=True):
        yield


@dataclasses.dataclass
class _Stage:
    name: str
    slug: str
    has_power: bool = False
    has_slack: bool = False
    has_segments: bool = False
    has_step_size: bool = False
    iterations: int = 0
    last_iteration: int = 0
    outcome: str | None = None


class RerunRecorder(Observer):
    """Records every stage and iteration of a solve to ``path`` (a Rerun ``.rrd`` file).

    Uses its own (non-global) ``rr.RecordingStream``; call :meth:`close` (or use it as a context
    manager) to send the blueprint and finalise the file. ``properties`` (str -> str) are stored
    as the recording property ``tpc`` (see :func:`read_properties`).
    """

    def __init__(self, scenario: Scenario, path: str | Path, *, recording_id: str | None = None,
                 properties: dict[str, Any] | None = None):
        self.scenario = scenario
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stages: dict[str, _Stage] = {}  # slug -> stage
        self._current: dict[str, str] = {}  # stage name -> slug in use
        self._final = False
        self._closed = False
        #: None, or one line saying why the file could not be written (set by :meth:`close`).
        self.error: str | None = None
        self._colours = packed_colours(scenario.K)
        self.rec = rr.RecordingStream(application_id=APPLICATION_ID,
                                      recording_id=recording_id or uuid.uuid4().hex)
        self.rec.save(self.path)
        self.rec.set_log_time_enabled(False)  # only the stage timelines: no wall-clock index
        with _strict():
            self.rec.send_recording_name(f"tpc {scenario.name}")
            props = {"scenario": scenario.name, **{k: str(v) for k, v in (properties or {}).items()}}
            self.rec.send_property("tpc", rr.AnyValues(**props))
            self._log_static()

    # ---- context manager ----------------------------------------------------------------------

    def __enter__(self) -> "RerunRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Send the blueprint, flush and finalise the file (idempotent).

        A file that could not be written (a full disk, a file-size limit: Rerun's file writer
        thread stops, and the flush reports it) does not raise: the partial file is removed and
        :attr:`error` says what happened in one line, so that the caller keeps the solve's
        result (``tpc solve`` writes it and exits 5). A logging mistake still raises."""
        if self._closed:
            return
        self._closed = True
        mistake: BaseException | None = None
        try:
            with _strict():
                self.rec.send_blueprint(self.blueprint())
        except Exception as exc:  # noqa: BLE001 - re-raised below unless the file itself failed
            mistake = exc
        failure: BaseException | None = None
        for step in (self.rec.flush, self.rec.disconnect):  # disconnect: writes the footer, closes the file
            try:
                step()
            except Exception as exc:  # noqa: BLE001 - any failure of the sink is a failed write
                failure = failure or exc
        if failure is not None:
            self._failed(failure)
        elif mistake is not None:
            raise mistake

    def _failed(self, exc: BaseException) -> None:
        """The file could not be written: remove what was written of it and set :attr:`error`."""
        reason = " ".join(str(exc).split()) or type(exc).__name__
        try:
            free = os.statvfs(self.path.parent)
            room = f"; {free.f_bavail * free.f_frsize} bytes free on its file system"
        except OSError:
            room = ""
        try:
            self.path.unlink(missing_ok=True)
            removed = "the partial file was removed"
        except OSError as err:
            removed = f"the partial file could not be removed ({err.strerror or err})"
        self.error = (f"recording '{self.path}' could not be written (Rerun: {reason}{room}; a full disk or "
                      f"a file-size limit?); {removed}")

    # ---- logging helpers ----------------------------------------------------------------------

    def _log(self, path: str, *archetypes, static: bool = False) -> None:
        self.rec.log(path, *archetypes, static=static, strict=True)

    def _log_static(self) -> None:
        sc = self.scenario
        K = sc.K
        colours = [uav_colour(k) for k in range(K)]
        self._log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log("world/bs", rr.Points3D(sc.bs_m, colors=colours, labels=[f"BS {k + 1}" for k in range(K)],
                                          radii=rr.Radius.ui_points(6.0)), static=True)
        self._log("world/start", rr.Points3D(sc.uav_start_m, colors=colours,
                                             labels=[f"UAV {k + 1} start" for k in range(K)],
                                             radii=rr.Radius.ui_points(5.0)), static=True)
        pts = np.concatenate([sc.bs_m[:, :2], sc.uav_start_m[:, :2]], axis=0)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = max(0.1 * float(np.max(hi - lo)), 2.0 * sc.d_min_m)
        (x0, y0), (x1, y1) = lo - pad, hi + pad
        strips = [[[x0, y0, h], [x1, y0, h], [x1, y1, h], [x0, y1, h], [x0, y0, h]]
                  for h in (sc.h_min_m, sc.h_max_m)]
        self._log("world/altitude_band", rr.LineStrips3D(
            strips, colors=[(150, 150, 150)], radii=rr.Radius.ui_points(1.0),
            labels=[f"h_min = {sc.h_min_m:g} m", f"h_max = {sc.h_max_m:g} m"]), static=True)

    def _stage(self, stage: str) -> _Stage:
        slug = self._current.get(stage)
        if slug is None:
            slug, n = stage_slug(stage), 2
            while slug in self._stages:  # a repeated or colliding stage name gets its own timeline
                slug, n = f"{stage_slug(stage)}_{n}", n + 1
            self._stages[slug] = _Stage(stage, slug)
            self._current[stage] = slug
        return self._stages[slug]

    def _text(self, st: _Stage, sequence: int, text: str, level: str = "INFO") -> None:
        self.rec.reset_time()
        self.rec.set_time(timeline_of(st.slug), sequence=sequence)
        self._log(f"logs/{st.slug}", rr.TextLog(f"[{st.name}] {text}", level=level))

    # ---- Observer -----------------------------------------------------------------------------

    def stage_started(self, stage: str, info: dict[str, Any]) -> None:
        self._current.pop(stage, None)  # a stage that starts again is recorded apart
        st = self._stage(stage)
        extra = ", ".join(f"{k}={v}" for k, v in info.items())
        with _strict():
            self._text(st, 0, f"start {extra}".rstrip())

    def iteration(self, stage: str, record: "IterationRecord", q: np.ndarray, p: np.ndarray | None) -> None:
        st = self._stage(stage)
        st.iterations += 1
        st.last_iteration = int(record.iteration)
        slug = st.slug
        K, T = q.shape[1], q.shape[2]
        colours = self._colours if K == len(self._colours) else packed_colours(K)
        with _strict():
            self.rec.reset_time()
            self.rec.set_time(timeline_of(slug), sequence=int(record.iteration))
            for k in range(K):
                self._log(f"world/{slug}/uav/{k + 1}/trajectory",
                          rr.LineStrips3D([q[:, k, :].T], colors=colours[k:k + 1], radii=rr.Radius.ui_points(1.5)))
            self._log(f"world/{slug}/slots",  # every slot position of every UAV, [K*T, 3]
                      rr.Points3D(q.reshape(3, K * T).T, colors=np.repeat(colours, T), radii=rr.Radius.ui_points(2.5)))
            ends = np.concatenate([q[:, :, 0].T, q[:, :, -1].T], axis=0)  # [2K, 3]
            self._log(f"world/{slug}/anchors",
                      rr.Points3D(ends, colors=np.tile(colours, 2), radii=rr.Radius.ui_points(5.0)))
            if p is not None:
                st.has_power = True
                for k in range(K):
                    self._log(f"plots/{slug}/power/uav{k + 1}",
                              rr.BarChart(np.asarray(p[k], dtype=np.float64), color=int(colours[k])))
            for field, name in SCALARS.items():
                value = getattr(record, field)
                if value is None or not math.isfinite(value):
                    continue
                if field == "slack_m2":
                    st.has_slack = True
                self._log(f"plots/{slug}/{name}", rr.Scalars(float(value)))
            if record.kept_pairs is not None:  # a segment sweep (tpc.algorithms.segments)
                st.has_segments = True
                self._log(f"plots/{slug}/kept_pairs", rr.Scalars(float(record.kept_pairs)))
            if record.step_size is not None:  # a parallel (Jacobi) iteration (tpc.algorithms.jacobi)
                st.has_step_size = True
                self._log(f"plots/{slug}/step_size", rr.Scalars(float(record.step_size)))
            if record.segment_cuts is not None:  # the anchors between segments: q[:, :, a] precedes free slot a
                cuts = np.asarray(record.segment_cuts, dtype=int)
                pts = q[:, :, cuts].reshape(3, K * cuts.size).T if cuts.size else np.zeros((0, 3))
                self._log(f"world/{slug}/segment_anchors",
                          rr.Points3D(pts, colors=np.repeat(colours, cuts.size), radii=rr.Radius.ui_points(4.0)))
            level = "INFO" if record.accepted else "WARN"
            self._log(f"logs/{slug}", rr.TextLog(f"[{stage}] it {record.iteration}: {record.describe()}",
                                                 level=level))

    def stage_finished(self, stage: str, outcome: str, info: dict[str, Any]) -> None:
        st = self._stage(stage)
        st.outcome = outcome
        extra = ", ".join(f"{k}={v}" for k, v in info.items())
        with _strict():
            self._text(st, st.last_iteration, f"{outcome} {extra}".rstrip(),
                       level="INFO" if outcome in ("converged", "feasible", "max_iter") else "WARN")

    # ---- the final trajectory -----------------------------------------------------------------

    def record_final(self, q: np.ndarray, p: np.ndarray, slot_s: float) -> None:
        """The assembled full-horizon solution, q [3, K, T] m and p [K, T] W (T = N+2 slots), on
        the ``time_s`` timeline (slot n at n * slot_s seconds) for playback."""
        q = np.asarray(q, dtype=np.float64)
        p = np.asarray(p, dtype=np.float64)
        K, T = q.shape[1], q.shape[2]
        if p.shape != (K, T):
            raise ValueError(f"record_final: p has shape {p.shape}, expected {(K, T)} to match q {q.shape}")
        rates = model.rates_bps_hz(self.scenario, q, p)  # [K, T]
        times = np.arange(T) * float(slot_s)
        index = [rr.TimeColumn(FINAL_TIMELINE, duration=times)]
        self._final = True
        with _strict():
            self.rec.reset_time()
            for k in range(K):
                colour, label = uav_colour(k), f"UAV {k + 1}"
                base = f"world/final/uav/{k + 1}"
                self._log(f"{base}/path", rr.LineStrips3D([q[:, k, :].T], colors=[colour],
                                                           radii=rr.Radius.ui_points(1.0)), static=True)
                self._log(f"{base}/position", rr.Points3D.from_fields(colors=[colour], labels=[label],
                                                                      radii=rr.Radius.ui_points(8.0)),
                          static=True)
                self.rec.send_columns(f"{base}/position", indexes=index,
                                      columns=rr.Points3D.columns(positions=q[:, k, :].T), strict=True)
                for kind, values in (("power", p[k]), ("rate", rates[k])):
                    self._log(f"plots/final/{kind}/uav{k + 1}", rr.SeriesLines(colors=[colour], names=[label]),
                              static=True)
                    self.rec.send_columns(f"plots/final/{kind}/uav{k + 1}", indexes=index,
                                          columns=rr.Scalars.columns(scalars=values), strict=True)
            # who is served (model §10): each UAV's average rate over the decision slots 1..N
            self._log("plots/final/average_rate_bps_hz",
                      rr.BarChart(rates[:, 1:T - 1].mean(axis=1).astype(np.float64)), static=True)
            self._log("plots/final/sum_rate_bps_hz", rr.SeriesLines(colors=[(0, 0, 0)], names=["sum rate"]),
                      static=True)
            self.rec.send_columns("plots/final/sum_rate_bps_hz", indexes=index,
                                  columns=rr.Scalars.columns(scalars=rates.sum(axis=0)), strict=True)

    # ---- blueprint ----------------------------------------------------------------------------

    @property
    def stages(self) -> list[str]:
        """Stage names in the order they were recorded (a repeated name appears again)."""
        return [st.name for st in self._stages.values()]

    def blueprint(self) -> rrb.Blueprint:
        """One tab per stage (3-D view | objective, slack, separation, timing, power, log) and a
        playback tab for the final trajectory; opens on the flight SCA (else the last stage)."""
        statics = ["+ $origin", "+ $origin/bs", "+ $origin/start", "+ $origin/altitude_band"]
        tabs = []
        for st in self._stages.values():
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
                    for k in range(self.scenario.K)]))
            plots.append(rrb.TextLogView(origin=f"logs/{s}", name="log"))
            view3d = rrb.Spatial3DView(origin="world", name=f"{st.name} trajectories",
                                       contents=statics + [f"+ $origin/{s}/**"])
            tabs.append(rrb.Horizontal(view3d, rrb.Vertical(*plots), column_shares=[3, 2], name=st.name))
        if self._final:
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
        names = [st.name for st in self._stages.values()]
        active = names.index("flight") if "flight" in names else len(names) - 1 if names else 0
        slugs = list(self._stages)
        timeline = timeline_of(slugs[active]) if slugs else FINAL_TIMELINE
        return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=active), rrb.TimePanel(timeline=timeline),
                             rrb.SelectionPanel(state="collapsed"))


# ---- reading back -----------------------------------------------------------------------------------


@dataclasses.dataclass
class Row:
    """One logged row: its entity (no leading slash), whether it is static, its index values
    (sequence number, or nanoseconds for a duration timeline) and its component values."""

    entity: str
    static: bool
    times: dict[str, int]
    data: dict[str, Any]
    row_id: bytes


def read_rrd(path: str | Path, *, blueprint: bool = False) -> list[Row]:
    """Every row of the (first) recording store in ``path`` (or of its blueprint store), in
    logging order (by row id)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    store = None
    if blueprint:
        stores = reader.blueprints()
        if not stores:
            return []
        store = stores[0]
    rows: list[Row] = []
    for chunk in reader.stream(store=store):
        rb = chunk.to_record_batch()
        entity = chunk.entity_path.lstrip("/")
        index, data, ids = {}, {}, None
        for i, field in enumerate(rb.schema):
            kind = (field.metadata or {}).get(b"rerun:kind", b"").decode()
            col = rb.column(i)
            if kind == "control":
                ids = col.to_pylist()
            elif kind == "index":
                if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
                    col = col.cast(pa.int64())
                index[field.name] = col.to_pylist()
            elif kind == "data":
                data[field.name] = col.to_pylist()
        for r in range(rb.num_rows):
            rows.append(Row(entity, chunk.is_static,
                            {t: v[r] for t, v in index.items() if v[r] is not None},
                            {c: v[r] for c, v in data.items() if v[r] is not None},
                            ids[r] if ids is not None else b""))
    rows.sort(key=lambda row: row.row_id)
    return rows


def read_properties(path: str | Path, name: str = "tpc") -> dict[str, str]:
    """The recording property ``name`` written by :class:`RerunRecorder` (``{}`` if absent)."""
    out: dict[str, str] = {}
    for row in read_rrd(path):
        if row.entity == f"__properties/{name}":
            out.update({k.split(":")[-1]: (v[0] if isinstance(v, list) and len(v) == 1 else v)
                        for k, v in row.data.items()})
    return out


def blueprint_count(path: str | Path) -> int:
    """How many blueprint stores ``path`` holds."""
    from rerun.chunk import RrdReader

    return len(RrdReader(path).blueprints())
