"""The results table: ``DIR/results.parquet``, one row per task, rewritten atomically per row.

:class:`ResultTable` holds an output folder's table while a sweep runs: it takes the folder's
lock (``flock`` on ``DIR/.lock``, released by the kernel even on SIGKILL), reads the rows back,
and rewrites the whole table after every finished task with :func:`tpc.storage.write_atomic`, so
a reader sees the old table or the new one and a killed sweep loses no finished row.
:func:`read_table` reads a table as a pandas DataFrame. The columns: :data:`COLUMNS`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tpc.storage import TEMP_SUFFIX, write_atomic
from tpc.sweep.spec import SweepError, one_line

RESULTS_FILE = "results.parquet"
LOCK_FILE = ".lock"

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
    ("outcome", "string"),        # solving schemes: "ok" or "degraded" (a stage's solver failed; tpc.outcome)
    ("m", "int64"),               # flying slots of the pipeline (pipeline-based schemes)
    ("m_L", "int64"),
    ("pipeline_source", "string"),  # derived schemes: "cache" or "computed"
    ("timeout_s", "float64"),
    ("worker", "string"),         # host:pid of the worker that ran it
    ("finished_at", "string"),    # UTC, ISO 8601
    ("git_commit", "string"),     # of the client's tpc tree
)
COLUMN_NAMES = tuple(c for c, _ in COLUMNS)

def schema():
    """The table's pyarrow schema (:data:`COLUMNS`)."""
    import pyarrow as pa

    types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
    return pa.schema([(name, types[t]) for name, t in COLUMNS])


def read_table(out_dir: str | Path):
    """``DIR/results.parquet`` as a pandas DataFrame (empty with the columns if there is none).

    The file is read into memory with one open() and parsed from there: pyarrow opens a path
    more than once (footer, then pages), and a running sweep's os.replace between two opens
    gave a torn read ("Couldn't deserialize thrift") although each file is whole."""
    import io

    import pandas as pd

    path = Path(out_dir) / RESULTS_FILE
    if not path.is_file():
        return pd.DataFrame({c: pd.Series(dtype=object) for c in COLUMN_NAMES})
    return pd.read_parquet(io.BytesIO(path.read_bytes()))


class ResultTable:
    """The Parquet table of one output folder: locked, read at open, rewritten atomically per row."""

    def __init__(self, out_dir: str | Path):
        import fcntl

        import pyarrow.parquet as pq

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
        for stale in self.dir.glob(f".{RESULTS_FILE}.*{TEMP_SUFFIX}"):  # left by a killed sweep
            stale.unlink(missing_ok=True)
        self.path = self.dir / RESULTS_FILE
        self.rows: list[dict[str, Any]] = []
        if self.path.is_file():
            try:
                rows = pq.read_table(self.path).to_pylist()
            except Exception as exc:  # noqa: BLE001 - never overwrite a table we cannot read
                self.close()
                raise SweepError(f"results table '{self.path}': cannot be read ({one_line(exc)}); "
                                 "move it away to start afresh") from None
            self.rows = [{c: r.get(c) for c in COLUMN_NAMES} for r in rows]
        self._index = {r["task_id"]: i for i, r in enumerate(self.rows)}

    def row(self, tid: str) -> dict[str, Any] | None:
        i = self._index.get(tid)
        return None if i is None else self.rows[i]

    def put(self, row: dict[str, Any]) -> None:
        """Add (or replace, same task id) one row and rewrite the table atomically."""
        row = {c: row.get(c) for c in COLUMN_NAMES}
        i = self._index.get(row["task_id"])
        if i is None:
            self._index[row["task_id"]] = len(self.rows)
            self.rows.append(row)
        else:
            self.rows[i] = row
        self._write()

    def _write(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(self.rows, schema=schema())
        write_atomic(self.path, lambda tmp: pq.write_table(table, tmp))

    def close(self) -> None:
        if not self._lock.closed:
            self._lock.close()  # releases the flock

    def __enter__(self) -> "ResultTable":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["COLUMNS", "COLUMN_NAMES", "LOCK_FILE", "RESULTS_FILE", "ResultTable", "read_table", "schema"]
