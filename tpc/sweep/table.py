"""The results table: ``DIR/results.parquet``, one row per task; finished rows appended as parts.

:class:`ResultTable` holds an output folder's table while a sweep runs: it takes the folder's
lock (``flock`` on ``DIR/.lock``, released by the kernel even on SIGKILL), checks that the table
is one this package writes (its columns and their types, :data:`COLUMNS`; at most
:data:`MAX_TABLE_ROWS` rows; unique task ids) and reads back only the columns resuming needs
(:data:`RESUME_COLUMNS`), streamed, before any task runs. A table it did not write is refused
(:class:`SweepError`, exit 2) and never rewritten.

Each finished row is written at once as a one-row part file ``DIR/.results-parts/NNNNNNNNNNNN.parquet``
(:func:`tpc.core.durable.write_atomic`), so a killed sweep loses no finished row, and costs the same
whatever the size of the table. The parts are merged into ``results.parquet`` in one streamed,
atomic rewrite (a reader sees the old table or the new one; memory bounded by
:data:`MERGE_BATCH_ROWS` rows) every :data:`MERGE_EVERY_ROWS` rows, no sooner than
:data:`MERGE_TIME_FACTOR` times the last merge took, when the table is closed (the sweep ends or is interrupted) and when a
folder with parts left by a killed sweep is opened. A later part replaces an earlier row of the
same task id, in place. :func:`read_table` reads a table with its parts as a pandas DataFrame.
"""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any, Iterator

from tpc.core.durable import TEMP_SUFFIX, fsync_dir, write_atomic
from tpc.sweep.spec import SweepError, one_line

RESULTS_FILE = "results.parquet"
LOCK_FILE = ".lock"
#: Folder (in DIR) of the finished rows not yet merged into results.parquet, one file per row.
PARTS_DIR = ".results-parts"
#: A results table with more rows than this is refused (start a new --out): five sweeps of
#: tpc.sweep.MAX_TASKS tasks. Resuming keeps about 100 bytes per row in memory.
MAX_TABLE_ROWS = 1_000_000
#: The columns read back when a table is opened (the rest stay on disk). ``settings_json`` says
#: which settings a row was computed with (a resumed sweep compares it with its own, so that rows
#: of an older default are not kept silently: :func:`tpc.sweep.driver.run_sweep`); a sweep has few
#: distinct values, each held once.
RESUME_COLUMNS = ("task_id", "status", "outcome", "settings_json")
#: The parts are merged into results.parquet every this many finished rows (and at close).
MERGE_EVERY_ROWS = 64
#: ... and no sooner after the last merge than this many times as long as it took (a merge of a
#: large table is a rewrite of it: at most about a tenth of the sweep's time goes to merging).
MERGE_TIME_FACTOR = 10.0
#: Rows per batch of the streamed merge (and per row group of the table it writes).
MERGE_BATCH_ROWS = 4096
_PART = re.compile(r"[0-9]{12}\.parquet")

#: (column, pyarrow type name) of the results table, in order.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("task_id", "string"),        # 16 hex digits, see the module docstring
    ("sweep", "string"),          # [sweep] name
    ("draw", "int64"),            # draw index (0 for the base layout)
    ("layout", "string"),         # "drawn" or "base"
    ("grid_json", "string"),      # this task's [grid] values, JSON object
    ("scheme", "string"),
    ("status", "string"),         # "ok", "failed" or "timeout"
    ("error", "string"),          # one line; null when ok
    ("scenario_name", "string"),
    ("K", "int64"),
    ("N", "int64"),
    ("slot_s", "float64"),
    ("horizon_s", "float64"),
    ("p_max_w", "float64"),
    ("d_min_m", "float64"),
    ("h_min_m", "float64"),
    ("h_max_m", "float64"),
    ("v_level_mps", "float64"),
    ("v_ascend_mps", "float64"),
    ("v_descend_mps", "float64"),
    ("bandwidth_hz", "float64"),
    ("noise_psd_dbm_per_hz", "float64"),
    ("gain_1m_db", "float64"),
    ("bs_m_json", "string"),      # [[x, y, z], ...] metres, JSON
    ("uav_start_m_json", "string"),
    ("scenario_json", "string"),  # Scenario.to_dict(), JSON: Scenario(**json.loads(...)) rebuilds it
    ("settings_json", "string"),  # Settings.to_dict(), JSON
    ("sbar_bps_hz", "float64"),   # S-bar: average sum rate over the N slots, bit/s/Hz
    ("check_ok", "bool"),         # the exact checker's verdict on the scheme's trajectory
    ("worst_violation", "float64"),  # checker's worst relative violation (<= 0: satisfied)
    ("min_separation_m", "float64"),
    ("wall_time_s", "float64"),   # the scheme's own compute time (see SCHEMES in the docstring)
    ("solver_time_s", "float64"),  # Clarabel time within it
    ("iterations", "int64"),      # convex subproblems solved within it
    ("task_wall_time_s", "float64"),  # the whole task process, prerequisites included
    ("stages_json", "string"),    # {stage: {outcome, iterations, wall_time_s, solver_time_s}}
    ("outcome", "string"),        # solving schemes and orthogonal (the pipeline's, whose trajectory it uses):
                                  # "ok" or "degraded" (a stage's solver failed; tpc.core.run_outcome); initial: null
    ("m", "int64"),               # flying slots of the pipeline (pipeline-based schemes)
    ("m_L", "int64"),
    ("pipeline_source", "string"),  # derived schemes: "cache" or "computed"
    ("timeout_s", "float64"),
    ("worker", "string"),         # host:pid of the worker that ran it
    ("finished_at", "string"),    # UTC, ISO 8601
    ("git_commit", "string"),     # of the client's tpc tree
    ("objective", "string"),      # the task's objective kind ([sweep] objectives; model §10)
    ("objective_value", "float64"),  # its exact value (tpc.model.objective.Objective.value; sum: S-bar)
    ("min_rate_bps_hz", "float64"),  # the smallest UAV average rate, bit/s/Hz
    ("silent_uavs", "int64"),     # UAVs with an average rate below tpc.model.checker.SILENT_RATE_BPS_HZ
)
COLUMN_NAMES = tuple(c for c, _ in COLUMNS)

def schema():
    """The table's pyarrow schema (:data:`COLUMNS`)."""
    import pyarrow as pa

    types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
    return pa.schema([(name, types[t]) for name, t in COLUMNS])


def _types():
    import pyarrow as pa

    return {"string": (pa.string(), pa.large_string()), "int64": (pa.int64(),), "float64": (pa.float64(),),
            "bool": (pa.bool_(),)}


def check_schema(arrow_schema, what: str) -> None:
    """A :class:`SweepError` unless ``arrow_schema`` is that of a table this package writes: every
    column one of :data:`COLUMNS` with its type (or all-null), each once, ``task_id`` and ``status``
    among them. Columns of an older tpc's table may be missing (they read as nulls); none is ever
    dropped, so a table with any other column is refused rather than rewritten without it."""
    import pyarrow as pa

    expected = dict(COLUMNS)
    types = _types()
    names = list(arrow_schema.names)
    problem = None
    for name in names:
        if names.count(name) > 1:
            problem = f"column {name!r} appears {names.count(name)} times"
        elif name not in expected:
            problem = f"column {name!r} is not a column of a tpc sweep table (tpc.sweep.COLUMNS)"
        else:
            typ = arrow_schema.field(name).type
            if typ not in types[expected[name]] and typ != pa.null():
                problem = f"column {name!r} is {typ}, not {expected[name]}"
        if problem:
            break
    if problem is None:
        missing = [c for c in ("task_id", "status") if c not in names]
        if missing:
            problem = f"it has no {' and no '.join(repr(c) for c in missing)} column"
    if problem is not None:
        raise SweepError(f"{what}: not a results table of tpc sweep ({one_line(problem)}); it is not "
                         "rewritten: move it away or pick another --out")


def _conform(table):
    """``table`` (columns a subset of COLUMNS, checked) in the columns, order and types of
    :func:`schema`, missing columns as nulls."""
    import pyarrow as pa

    sch = schema()
    cols = []
    for field in sch:
        if field.name in table.column_names:
            cols.append(table.column(field.name).cast(field.type))
        else:
            cols.append(pa.nulls(table.num_rows, field.type))
    return pa.Table.from_arrays(cols, schema=sch)


def _part_files(parts_dir: Path) -> list[Path]:
    """The part files of ``parts_dir`` in the order they were written (other names ignored)."""
    if not parts_dir.is_dir():
        return []
    return sorted(p for p in parts_dir.iterdir() if _PART.fullmatch(p.name))


def _read_part(path: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    check_schema(table.schema, f"results part '{path}'")
    return _conform(table).to_pylist()


def _decoded(column) -> list:
    """A dictionary-encoded column as a list of its values, each distinct value one object."""
    values = column.dictionary.to_pylist()
    return [None if i is None else values[i] for i in column.indices.to_pylist()]


def _parts_rows(parts_dir: Path) -> dict[str, dict[str, Any]]:
    """task id -> row of the part files (a later part wins)."""
    rows: dict[str, dict[str, Any]] = {}
    for part in _part_files(parts_dir):
        for row in _read_part(part):
            rows[row["task_id"]] = row
    return rows


def read_table(out_dir: str | Path):
    """``DIR/results.parquet`` with the rows of its unmerged parts, as a pandas DataFrame (empty
    with the columns if there is none).

    The file is read into memory with one open() and parsed from there: pyarrow opens a path
    more than once (footer, then pages), and a running sweep's os.replace between two opens
    gave a torn read ("Couldn't deserialize thrift") although each file is whole. The parts are
    read first: a merge that lands in between leaves their rows in the table read after them."""
    import io

    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(out_dir)
    for attempt in range(5):
        try:
            parts = _parts_rows(folder / PARTS_DIR)
            path = folder / RESULTS_FILE
            main = pq.read_table(io.BytesIO(path.read_bytes())) if path.is_file() else None
            break
        except FileNotFoundError:  # a part merged and removed between the listing and its read
            if attempt == 4:
                raise
    if not parts:
        return main.to_pandas() if main is not None else pd.DataFrame(
            {c: pd.Series(dtype=object) for c in COLUMN_NAMES})
    new = pa.Table.from_pylist(list(parts.values()), schema=schema())
    old = _conform(main) if main is not None else new.slice(0, 0)
    slot = {tid: old.num_rows + i for i, tid in enumerate(new.column("task_id").to_pylist())}
    ids = old.column("task_id").to_pylist()
    order = [slot.pop(tid, i) for i, tid in enumerate(ids)] + list(slot.values())  # as merge() writes it
    return pa.concat_tables([old, new]).take(pa.array(order, type=pa.int64())).to_pandas()


class ResultTable:
    """The Parquet table of one output folder: locked, checked and read (resume columns only) at
    open, each finished row written as a part, the parts merged in batches (module docstring)."""

    def __init__(self, out_dir: str | Path):
        import fcntl

        self.dir = Path(out_dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise SweepError(f"output folder '{self.dir}': exists and is not a folder")
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            self._lock = open(self.dir / LOCK_FILE, "a+")
        except OSError as exc:
            raise SweepError(f"output folder '{self.dir}': cannot be created or written ({exc.strerror or exc})") from None
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise SweepError(f"output folder '{self.dir}': another sweep is writing to it (lock {LOCK_FILE})") from None
        self.path = self.dir / RESULTS_FILE
        self.parts_dir = self.dir / PARTS_DIR
        self._index: dict[str, tuple[str | None, str | None, str | None]] = {}  # task id -> (status, outcome, settings_json)
        self._pairs: dict[tuple, tuple] = {}
        self._pending = 0  # parts written since the last merge
        self._next = 0  # the next part's number
        self._merge_s = 0.0  # how long the last merge took
        self._merged_at = time.monotonic()
        try:
            self._open()
        except BaseException:
            self.close(merge=False)
            raise

    def _open(self) -> None:
        for folder, name in ((self.dir, f".{RESULTS_FILE}.*{TEMP_SUFFIX}"), (self.parts_dir, f".*{TEMP_SUFFIX}")):
            if folder.is_dir():
                for stale in folder.glob(name):  # left by a killed sweep
                    stale.unlink(missing_ok=True)
        if self.path.is_symlink() or (self.path.exists() and not self.path.is_file()):
            raise SweepError(f"results table '{self.path}': is not a regular file; it is not replaced: move it "
                             "away or pick another --out")
        if self.parts_dir.is_symlink() or (self.parts_dir.exists() and not self.parts_dir.is_dir()):
            raise SweepError(f"results parts '{self.parts_dir}': is not a folder; move it away or pick another --out")
        if self.path.is_file():
            self._read_index()
        parts = _part_files(self.parts_dir)
        try:
            for part in parts:
                for row in _read_part(part):
                    self._index[row["task_id"]] = self._pair(row["status"], row["outcome"], row.get("settings_json"))
        except SweepError:
            raise
        except Exception as exc:  # noqa: BLE001 - never merge parts we cannot read
            raise SweepError(f"results parts in '{self.parts_dir}': cannot be read ({one_line(exc)}); "
                             "move the folder away to drop its rows") from None
        if parts:
            self._next = int(parts[-1].name[:12]) + 1
            self._pending = len(parts)
            self.merge()  # the rows a killed sweep left as parts

    def _read_index(self) -> None:
        """Check the table (schema, size, ids) and read its resume columns, streamed."""
        import pyarrow.parquet as pq

        try:
            with pq.ParquetFile(self.path) as f:
                check_schema(f.schema_arrow, f"results table '{self.path}'")
                rows = f.metadata.num_rows
                if rows > MAX_TABLE_ROWS:
                    raise SweepError(f"results table '{self.path}': {rows} rows, more than the {MAX_TABLE_ROWS} a "
                                     "sweep resumes; start a new --out (the table is not touched)")
                columns = [c for c in RESUME_COLUMNS if c in f.schema_arrow.names]
            # settings_json read as a dictionary: its few distinct values once, an index per row
            with pq.ParquetFile(self.path, read_dictionary=[c for c in columns if c == "settings_json"]) as f:
                for batch in f.iter_batches(batch_size=65536, columns=columns):
                    ids = batch.column("task_id").to_pylist()
                    status = batch.column("status").to_pylist()
                    outcome = batch.column("outcome").to_pylist() if "outcome" in columns else [None] * len(ids)
                    settings = _decoded(batch.column("settings_json")) if "settings_json" in columns else [None] * len(ids)
                    for tid, st, oc, sj in zip(ids, status, outcome, settings):
                        if not isinstance(tid, str) or not tid:
                            raise SweepError(f"results table '{self.path}': a row has no task_id; not a results "
                                             "table of tpc sweep, it is not rewritten: move it away or pick another --out")
                        if tid in self._index:
                            raise SweepError(f"results table '{self.path}': task_id {tid[:40]!r} appears twice; not "
                                             "a results table of tpc sweep, it is not rewritten: move it away or "
                                             "pick another --out")
                        self._index[tid] = self._pair(st, oc, sj)
        except SweepError:
            raise
        except Exception as exc:  # noqa: BLE001 - never overwrite a table we cannot read
            raise SweepError(f"results table '{self.path}': cannot be read ({one_line(exc)}); "
                             "move it away to start afresh") from None

    def _pair(self, status: str | None, outcome: str | None,
              settings_json: str | None) -> tuple[str | None, str | None, str | None]:
        """One shared (status, outcome, settings_json) tuple per distinct triple (a million rows
        resume in about 100 MB)."""
        key = (status, outcome, settings_json)
        return self._pairs.setdefault(key, key)

    def __len__(self) -> int:
        return len(self._index)

    def row(self, tid: str) -> dict[str, Any] | None:
        """The resume columns (:data:`RESUME_COLUMNS`) of task ``tid``'s row, or None if it has none."""
        got = self._index.get(tid)
        return None if got is None else {"task_id": tid, "status": got[0], "outcome": got[1], "settings_json": got[2]}

    def put(self, row: dict[str, Any]) -> None:
        """Add (or replace, same task id) one row: written at once as a part file; the parts are
        merged into the table every :data:`MERGE_EVERY_ROWS` rows (module docstring)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        row = {c: row.get(c) for c in COLUMN_NAMES}
        table = pa.Table.from_pylist([row], schema=schema())
        part = self.parts_dir / f"{self._next:012d}.parquet"
        try:
            self.parts_dir.mkdir(exist_ok=True)
            write_atomic(part, lambda tmp: pq.write_table(table, tmp))
        except OSError as exc:
            raise SweepError(f"results table in '{self.dir}': the row of task {row['task_id']} cannot be written "
                             f"({exc.strerror or exc}); the rows before it are kept") from None
        self._next += 1
        self._pending += 1
        self._index[row["task_id"]] = self._pair(row["status"], row["outcome"], row.get("settings_json"))
        if self._pending >= MERGE_EVERY_ROWS and time.monotonic() - self._merged_at >= MERGE_TIME_FACTOR * self._merge_s:
            self.merge()

    def merge(self) -> None:
        """Merge the part files into ``results.parquet`` (one streamed atomic rewrite), then remove them."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = _part_files(self.parts_dir)
        if not parts:
            self._pending = 0
            return
        t0 = time.monotonic()
        new: dict[str, dict[str, Any]] = {}
        for part in parts:
            for r in _read_part(part):
                new[r["task_id"]] = r

        def batches() -> Iterator[Any]:
            todo = dict(new)
            if self.path.is_file():
                with pq.ParquetFile(self.path) as f:
                    for batch in f.iter_batches(batch_size=MERGE_BATCH_ROWS):
                        table = _conform(pa.Table.from_batches([batch]))
                        ids = table.column("task_id").to_pylist()
                        if any(i in todo for i in ids):  # replaced rows keep their place
                            rows = [todo.pop(r["task_id"]) if r["task_id"] in todo else r for r in table.to_pylist()]
                            table = pa.Table.from_pylist(rows, schema=schema())
                        yield table
            if todo:
                yield pa.Table.from_pylist(list(todo.values()), schema=schema())

        def fill(tmp: Path) -> None:
            with pq.ParquetWriter(tmp, schema()) as writer:
                for table in batches():
                    writer.write_table(table, row_group_size=MERGE_BATCH_ROWS)

        try:
            write_atomic(self.path, fill)
        except OSError as exc:
            raise SweepError(f"results table '{self.path}': cannot be rewritten ({exc.strerror or exc}); the "
                             f"finished rows are kept in {self.parts_dir} and merged by the next sweep") from None
        for part in parts:  # after the table that holds them is durable; merged again if killed here
            part.unlink(missing_ok=True)
        fsync_dir(self.parts_dir)
        self._pending = 0
        self._merged_at = time.monotonic()
        self._merge_s = self._merged_at - t0

    def close(self, merge: bool = True) -> None:
        """Merge the parts (``merge``) and release the lock (idempotent)."""
        if self._lock.closed:
            return
        try:
            if merge and self._pending:
                self.merge()
        finally:
            self._lock.close()  # releases the flock

    def __enter__(self) -> "ResultTable":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        try:  # interrupted or failed: still merge what finished, but never hide the first error
            self.close()
        except Exception:  # noqa: BLE001 - the rows stay in the parts, merged by the next sweep
            self.close(merge=False)


__all__ = ["COLUMNS", "COLUMN_NAMES", "LOCK_FILE", "MAX_TABLE_ROWS", "MERGE_BATCH_ROWS", "MERGE_EVERY_ROWS",
           "MERGE_TIME_FACTOR", "PARTS_DIR", "RESULTS_FILE", "RESUME_COLUMNS", "ResultTable", "check_schema", "read_table", "schema"]
