"""Rerun recordings of every SCA iteration (issue 4): watch a run in the Rerun viewer, read it back
in a test.

:class:`RerunRecorder` is an :class:`~tpc.model.observe.Observer` that writes one ``.rrd`` file::

    with RerunRecorder(scenario, "run.rrd") as rec:
        sol = solve(scenario, settings, rec)          # or Fanout(ProgressPrinter(), rec)
        rec.record_final(sol.q, sol.p, scenario.slot_s)

then ``rerun run.rrd`` opens it (``tpc solve SCENARIO --out DIR --record run.rrd`` does the same).
Nothing here is imported unless a recording is asked for: the solver's default observer is the
no-op :class:`~tpc.model.observe.Observer`, so recording off costs nothing.

The entities, timelines and the blueprint a recording is made of (its layout) are
:mod:`tpc.viz.rerun_layout`. Logging runs in Rerun's strict mode, scoped to the recorder's own
calls (:func:`_strict`): a logging mistake raises instead of warning.

Batched (issue 27, item 7): the recorder keeps what the observer calls bring in memory, one
column per entity and timeline (:class:`_Series`), and hands each column to Rerun in one
``send_columns`` call when it writes (bar charts, which Rerun cannot take as columns, one ``log``
each then), instead of one ``log`` call per entity per iteration. It writes when it closes, or
earlier once ``buffer_bytes`` of data wait (:data:`BUFFER_BYTES`). Until it first writes, this
module has not even imported the Rerun SDK: a solve's local workers (:mod:`tpc.run.pool`,
``start_method``) then still start by a cheap fork instead of a fork server (forking next to
Rerun's threads can hang), which was most of what ``--record`` cost (README, "Costs"). The shape
of every iterate is checked when it arrives, so a logging mistake still raises at its call. A
process killed (SIGKILL) mid-solve leaves only what was written before (with a stream, Rerun
had written part of the file); an interrupted solve's recorder is closed by ``tpc solve`` and
its file keeps the iterations so far. The file is flushed with a finite timeout (:data:`FLUSH_TIMEOUT_S`): a file
writer that stopped making progress makes :meth:`RerunRecorder.close` report a failed write
instead of waiting forever.

:func:`tpc.viz.rrd_reader.read_rrd` reads a recording back, as rows per entity.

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
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator

import numpy as np

# The Rerun SDK's own log lines (Rust, on stderr) about a failed file write would repeat, in
# several lines, what RerunRecorder.close reports in one (RerunRecorder.error); a RUST_LOG the
# user set is kept. Read once, when the bindings are first imported (:func:`_rerun`).
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off,re_sdk=off")

from tpc.model import rates as model  # noqa: E402
from tpc.model.observe import Observer  # noqa: E402
from tpc.model.scenario import Scenario  # noqa: E402
from tpc.viz.rerun_layout import (  # noqa: E402
    ANCHOR_RADIUS, CUT_RADIUS, FINAL_TIMELINE, SCALARS, SLOT_RADIUS, TRAJECTORY_RADIUS, build_blueprint, packed_colours,
    stage_slug, timeline_of, uav_colour,
)

if TYPE_CHECKING:  # pragma: no cover
    import rerun.blueprint as rrb

    from tpc.core.records import IterationRecord

APPLICATION_ID = "tpc"
#: Bytes of iterate data the recorder keeps before it writes them out (the cookbook's solve holds
#: about 2 MB; K = 16 with hundreds of slots and iterations can hold hundreds of MB).
BUFFER_BYTES = 256 * 2**20
#: Seconds :meth:`RerunRecorder.close` waits for the file writer to take everything; after that
#: the write counts as failed (:attr:`RerunRecorder.error`) instead of waiting forever.
FLUSH_TIMEOUT_S = 120.0
#: Seconds close() then gives Rerun to close the file; a writer that is stuck is left behind.
DISCONNECT_WAIT_S = 5.0


def _rerun():
    """The Rerun SDK, imported on first use (see the module docstring, "Batched")."""
    import rerun

    return rerun


@contextlib.contextmanager
def _strict() -> Iterator[None]:
    """Rerun's strict mode for this block only (thread-local): archetype construction and
    logging errors raise instead of being turned into warnings; the global mode is untouched."""
    from rerun.error_utils import catch_and_log_exceptions

    with catch_and_log_exceptions(context="tpc.viz.recording", strict=True):
        yield


class _OpenFailed(RuntimeError):
    """Rerun could not open the recording's file (its cause says why)."""


@dataclasses.dataclass
class _Series:
    """The rows of one temporal entity on one timeline, kept until written: ``kind`` "strip" (one
    line strip per row, [T, 3] float32), "points" ([n_i, 3] float32 and [n_i] uint32 colours per
    row), "scalar" (float), "text" ((text, level)) or "bar" ((values float64, colour uint32))."""

    kind: str
    timeline: str
    colour: int = 0  # uint32 0xRRGGBBAA: strips
    radius: float = 0.0  # strips and points
    sequence: list[int] = dataclasses.field(default_factory=list)
    rows: list[Any] = dataclasses.field(default_factory=list)

    def send(self, stream, entity: str) -> None:
        """Hand the rows to ``stream``: one ``send_columns`` (bar charts: one ``log`` per row)."""
        rr = _rerun()
        n = len(self.rows)
        index = [rr.TimeColumn(self.timeline, sequence=np.asarray(self.sequence, dtype=np.int64))]
        if self.kind == "bar":
            for seq, (values, colour) in zip(self.sequence, self.rows):
                stream.reset_time()
                stream.set_time(self.timeline, sequence=seq)
                stream.log(entity, rr.BarChart(values, color=int(colour)), strict=True)
            return
        if self.kind == "strip":
            columns = rr.LineStrips3D.columns(strips=self.rows, colors=np.full(n, self.colour, dtype=np.uint32),
                                              radii=np.full(n, self.radius, dtype=np.float32))
        elif self.kind == "points":
            sizes = [len(pos) for pos, _ in self.rows]
            columns = [*rr.Points3D.columns(positions=np.concatenate([pos for pos, _ in self.rows]).reshape(-1, 3),
                                            colors=np.concatenate([c for _, c in self.rows])).partition(sizes),
                       *rr.Points3D.columns(radii=np.full(n, self.radius, dtype=np.float32))]
        elif self.kind == "scalar":
            columns = rr.Scalars.columns(scalars=np.asarray(self.rows, dtype=np.float64))
        else:  # text
            columns = rr.TextLog.columns(text=[t for t, _ in self.rows], level=[lv for _, lv in self.rows])
        stream.send_columns(entity, indexes=index, columns=columns, strict=True)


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

    Keeps the iterates in memory and writes them in batches (module docstring, "Batched"): when
    ``buffer_bytes`` of them wait, and when it closes. Call :meth:`close` (or use it as a
    context manager) to write, send the blueprint and finalise the file. ``properties`` (str ->
    str) are stored as the recording property ``tpc`` (see :func:`tpc.viz.rrd_reader.read_properties`).
    ``flush_timeout_s``: how long close() waits for the file writer (:data:`FLUSH_TIMEOUT_S`).
    """

    def __init__(self, scenario: Scenario, path: str | Path, *, recording_id: str | None = None,
                 properties: dict[str, Any] | None = None, buffer_bytes: int = BUFFER_BYTES,
                 flush_timeout_s: float = FLUSH_TIMEOUT_S):
        self.scenario = scenario
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.buffer_bytes = int(buffer_bytes)
        self.flush_timeout_s = float(flush_timeout_s)
        self._stages: dict[str, _Stage] = {}  # slug -> stage
        self._current: dict[str, str] = {}  # stage name -> slug in use
        self._final = False
        self._closed = False
        #: None, or one line saying why the file could not be written (set by :meth:`close`).
        self.error: str | None = None
        self._colours = packed_colours(scenario.K)
        self._recording_id = recording_id or uuid.uuid4().hex
        self._properties = {"scenario": scenario.name, **{k: str(v) for k, v in (properties or {}).items()}}
        #: the Rerun stream, opened at the first write (None until then)
        self.rec = None
        self._series: dict[str, _Series] = {}  # entity -> its rows not yet written
        self._final_data: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None
        self._held = 0  # bytes in self._series
        self.writes = 0  # how many times the buffer was written out (close() included)

    # ---- context manager ----------------------------------------------------------------------

    def __enter__(self) -> "RerunRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Write what is held, send the blueprint, flush and finalise the file (idempotent).

        A file that could not be written (a full disk, a file-size limit: Rerun's file writer
        thread stops, and the flush reports it; a writer that has not taken everything within
        ``flush_timeout_s``) does not raise: the partial file is removed and :attr:`error` says
        what happened in one line, so that the caller keeps the solve's result (``tpc solve``
        writes it and exits 5). A logging mistake still raises."""
        if self._closed:
            return
        self._closed = True
        mistake: BaseException | None = None
        try:
            self._write()
            with _strict():
                self.rec.send_blueprint(self.blueprint())
        except _OpenFailed as exc:  # the file could not even be opened
            self._failed(exc.__cause__ or exc)
            return
        except Exception as exc:  # noqa: BLE001 - re-raised below unless the file itself failed
            mistake = exc
        failure = self._flush()
        try:
            self._disconnect(wait_s=None if failure is None else DISCONNECT_WAIT_S)
        except Exception as exc:  # noqa: BLE001
            failure = failure or exc
        if failure is not None:
            self._failed(failure)
        elif mistake is not None:
            raise mistake

    def _flush(self) -> BaseException | None:
        """Flush the stream within ``flush_timeout_s``; what went wrong, or None. In a thread of
        its own, joined with a bounded wait: Rerun 0.41's flush can block past its own timeout
        when the file writer died (a file-size limit; about 1 run in 16 of
        test_recording_that_cannot_be_written_keeps_the_result), and would hold this process
        forever."""
        import threading

        outcome: list[BaseException | None] = []

        def flush() -> None:
            try:
                self.rec.flush(timeout_sec=self.flush_timeout_s)
                outcome.append(None)
            except Exception as exc:  # noqa: BLE001 - any failure of the sink is a failed write
                outcome.append(exc)

        worker = threading.Thread(target=flush, name="tpc-recording-flush", daemon=True)
        worker.start()
        worker.join(self.flush_timeout_s + DISCONNECT_WAIT_S)
        if worker.is_alive() or "timed out" in str(outcome[0] if outcome else ""):
            return RuntimeError(f"its file writer took not everything within {self.flush_timeout_s:g} s")
        return outcome[0]

    def _disconnect(self, wait_s: float | None) -> None:
        """Write the footer and close the file; after a failed flush in a thread of its own, given
        ``wait_s`` seconds (a file writer that is stuck would block it, and this process, forever),
        and with Rerun's exit handler taken off (:func:`rerun.unregister_shutdown`)."""
        if wait_s is None:
            self.rec.disconnect()
            return
        import threading

        threading.Thread(target=self.rec.disconnect, name="tpc-recording-disconnect", daemon=True).start()
        _STUCK.append(self.rec)  # never collected here: its destructor would wait for the writer
        self.rec = None
        # nor flushed again at exit: Rerun's exit handler flushes and disconnects every stream, and
        # waited there for this one's writer for good (seen after a file-size limit)
        _rerun().unregister_shutdown()

    def _failed(self, exc: BaseException) -> None:
        """The file could not be written: remove what was written of it and set :attr:`error`."""
        reason = " ".join(str(exc).split()) or type(exc).__name__
        try:
            fs = os.statvfs(self.path.parent)
            room = f"; {fs.f_bavail * fs.f_frsize} bytes free on its file system"
        except OSError:
            room = ""
        try:
            self.path.unlink(missing_ok=True)
            removed = "the partial file was removed"
        except OSError as err:
            removed = f"the partial file could not be removed ({err.strerror or err})"
        self.error = (f"recording '{self.path}' could not be written (Rerun: {reason}{room}; a full disk or "
                      f"a file-size limit?); {removed}")

    # ---- writing ------------------------------------------------------------------------------

    def _open(self):
        """The Rerun stream of ``path``, opened (with the scene's static entities) on first use."""
        if self.rec is None:
            rr = _rerun()
            rec = rr.RecordingStream(application_id=APPLICATION_ID, recording_id=self._recording_id)
            try:
                rec.save(self.path)
            except Exception as exc:  # noqa: BLE001 - any failure of the sink is a failed write
                raise _OpenFailed(str(exc)) from exc
            rec.set_log_time_enabled(False)  # only the stage timelines: no wall-clock index
            self.rec = rec
            with _strict():
                rec.send_recording_name(f"tpc {self.scenario.name}")
                rec.send_property("tpc", rr.AnyValues(**self._properties))
                self._log_static()
        return self.rec

    def _write(self) -> None:
        """Hand everything held to the stream: each entity's rows as columns, then the final
        trajectory if it was recorded."""
        rec = self._open()
        series, self._series, self._held = self._series, {}, 0
        self.writes += 1
        with _strict():
            for entity, s in series.items():
                s.send(rec, entity)
            if self._final_data is not None:
                final, self._final_data = self._final_data, None
                self._send_final(*final)

    def _keep(self, entity: str, kind: str, timeline: str, sequence: int, row: Any, nbytes: int, **attrs) -> None:
        s = self._series.get(entity)
        if s is None:
            s = self._series[entity] = _Series(kind, timeline, **attrs)
        s.sequence.append(sequence)
        s.rows.append(row)
        self._held += nbytes

    def _log(self, path: str, *archetypes, static: bool = False) -> None:
        self.rec.log(path, *archetypes, static=static, strict=True)

    def _log_static(self) -> None:
        rr = _rerun()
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
        self._keep(f"logs/{st.slug}", "text", timeline_of(st.slug), sequence, (text, level), len(text) + 16)

    # ---- Observer -----------------------------------------------------------------------------

    def stage_started(self, stage: str, info: dict[str, Any]) -> None:
        self._current.pop(stage, None)  # a stage that starts again is recorded apart
        st = self._stage(stage)
        extra = ", ".join(f"{k}={v}" for k, v in info.items())
        self._text(st, 0, f"[{st.name}] start {extra}".rstrip())

    def iteration(self, stage: str, record: "IterationRecord", q: np.ndarray, p: np.ndarray | None) -> None:
        q = np.asarray(q)
        if q.ndim != 3 or q.shape[0] != 3:
            raise ValueError(f"recording stage '{stage}': q has shape {q.shape}, expected [3, K, T] (3-D points)")
        K, T = q.shape[1], q.shape[2]
        if p is not None:
            p = np.asarray(p, dtype=np.float64)
            if p.ndim != 2 or p.shape[0] != K:
                raise ValueError(f"recording stage '{stage}': p has shape {p.shape}, expected [{K}, slots]")
        st = self._stage(stage)
        st.iterations += 1
        st.last_iteration = seq = int(record.iteration)
        slug = st.slug
        tl = timeline_of(slug)
        colours = self._colours if K == len(self._colours) else packed_colours(K)
        pts = q.astype(np.float32)  # Rerun's Position3D
        for k in range(K):
            self._keep(f"world/{slug}/uav/{k + 1}/trajectory", "strip", tl, seq, np.ascontiguousarray(pts[:, k, :].T),
                       12 * T, colour=int(colours[k]), radius=TRAJECTORY_RADIUS)
        # every slot position of every UAV, [K*T, 3]
        self._keep(f"world/{slug}/slots", "points", tl, seq, (pts.reshape(3, K * T).T, np.repeat(colours, T)),
                   16 * K * T, radius=SLOT_RADIUS)
        ends = np.concatenate([pts[:, :, 0].T, pts[:, :, -1].T], axis=0)  # [2K, 3]
        self._keep(f"world/{slug}/anchors", "points", tl, seq, (ends, np.tile(colours, 2)), 32 * K,
                   radius=ANCHOR_RADIUS)
        if p is not None:
            st.has_power = True
            for k in range(K):
                self._keep(f"plots/{slug}/power/uav{k + 1}", "bar", tl, seq, (p[k].copy(), colours[k]), 8 * p.shape[1])
        for field, name in SCALARS.items():
            value = getattr(record, field)
            if value is None or not math.isfinite(value):
                continue
            if field == "slack_m2":
                st.has_slack = True
            self._keep(f"plots/{slug}/{name}", "scalar", tl, seq, float(value), 16)
        if record.kept_pairs is not None:  # a segment sweep (tpc.algorithms.segments)
            st.has_segments = True
            self._keep(f"plots/{slug}/kept_pairs", "scalar", tl, seq, float(record.kept_pairs), 16)
        if record.step_size is not None:  # a parallel (Jacobi) iteration (tpc.algorithms.jacobi)
            st.has_step_size = True
            self._keep(f"plots/{slug}/step_size", "scalar", tl, seq, float(record.step_size), 16)
        if record.segment_cuts is not None:  # the anchors between segments: q[:, :, a] precedes free slot a
            cuts = np.asarray(record.segment_cuts, dtype=int)
            cut_pts = pts[:, :, cuts].reshape(3, K * cuts.size).T if cuts.size else np.zeros((0, 3), np.float32)
            self._keep(f"world/{slug}/segment_anchors", "points", tl, seq, (cut_pts, np.repeat(colours, cuts.size)),
                       16 * K * cuts.size, radius=CUT_RADIUS)
        level = "INFO" if record.accepted else "WARN"
        self._text(st, seq, f"[{stage}] it {record.iteration}: {record.describe()}", level)
        if self._held >= self.buffer_bytes:
            self._write()

    def stage_finished(self, stage: str, outcome: str, info: dict[str, Any]) -> None:
        st = self._stage(stage)
        st.outcome = outcome
        extra = ", ".join(f"{k}={v}" for k, v in info.items())
        self._text(st, st.last_iteration, f"[{st.name}] {outcome} {extra}".rstrip(),
                   level="INFO" if outcome in ("converged", "feasible", "max_iter") else "WARN")

    # ---- the final trajectory -----------------------------------------------------------------

    def record_final(self, q: np.ndarray, p: np.ndarray, slot_s: float) -> None:
        """The assembled full-horizon solution, q [3, K, T] m and p [K, T] W (T = N+2 slots), on
        the ``time_s`` timeline (slot n at n * slot_s seconds) for playback (written with the
        rest, when the recorder closes)."""
        q = np.array(q, dtype=np.float64)
        p = np.array(p, dtype=np.float64)
        if q.ndim != 3 or q.shape[0] != 3:
            raise ValueError(f"record_final: q has shape {q.shape}, expected [3, K, T]")
        K, T = q.shape[1], q.shape[2]
        if p.shape != (K, T):
            raise ValueError(f"record_final: p has shape {p.shape}, expected {(K, T)} to match q {q.shape}")
        rates = model.rates_bps_hz(self.scenario, q, p)  # [K, T]
        self._final = True
        self._final_data = (q, p, rates, float(slot_s))

    def _send_final(self, q: np.ndarray, p: np.ndarray, rates: np.ndarray, slot_s: float) -> None:
        rr = _rerun()
        K, T = q.shape[1], q.shape[2]
        times = np.arange(T) * slot_s
        index = [rr.TimeColumn(FINAL_TIMELINE, duration=times)]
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

    def blueprint(self) -> "rrb.Blueprint":
        """One tab per stage and a playback tab for the final trajectory
        (:func:`tpc.viz.rerun_layout.build_blueprint`)."""
        return build_blueprint(list(self._stages.values()), self._final, self.scenario.K)


#: Streams whose file writer did not finish (:meth:`RerunRecorder._disconnect`): kept, so that
#: their destructor, which would wait for that writer, does not run while this process works on.
_STUCK: list = []
