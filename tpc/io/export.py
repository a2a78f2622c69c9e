"""Export a result as a table: one row per UAV and slot, for pandas, R, a spreadsheet or GIS.

``tpc export RESULT --format csv|parquet|json [--out FILE]`` writes :func:`trajectory_table`.
Columns (:data:`COLUMNS`), SI units in the names:

``uav``
    1..K (UAV k is ``q[:, k-1]`` in the arrays; k also numbers its BS).
``slot``
    0..N+1 as in the arrays: 0 is the start, 1..N the decision slots, N+1 the end (= start).
``time_s``
    slot * slot_s, the time at which the UAV is at that position.
``decision``
    True for slots 1..N.
``x_m``, ``y_m``, ``z_m``
    position in metres.
``power_w``
    transmit power in watts (at slots 0 and N+1 it is not a decision; the stored value).
``rate_bps_hz``
    the UAV's own achievable rate R_k[n] (model §3, :func:`tpc.model.rates.rates_bps_hz`) in bit/s/Hz,
    interference from every other UAV included; empty (NaN, JSON null) at slots 0 and N+1, which
    are not part of the objective. Per decision slot the rows of all UAVs sum to S[n], and the
    mean of S[n] over n = 1..N, ``df[df.decision].groupby("slot").rate_bps_hz.sum().mean()``, is
    the S-bar that ``tpc solve`` prints.

CSV and JSON carry every float at full precision (they read back to the same numbers); a float
column is written with a decimal point or exponent in every field (``0.0``, ``1.0``), so a CSV
reader never takes an all-integral column such as ``power_w`` at 0 or 1 W for integers.

The format follows the suffix of ``--out`` (:func:`export_format`: ``.csv``, ``.parquet`` or
``.pq``, ``.json``); ``--format`` is needed only for another suffix, and a ``--format`` that
contradicts the suffix is refused. Provenance (:func:`provenance`: the scenario's name and
fingerprint, scheme, objective, settings and the tpc version) travels with the table: in a
Parquet file as schema metadata (key ``tpc``, JSON; also ``DataFrame.attrs["tpc"]`` after
``pd.read_parquet``), beside a CSV file as a JSON sidecar ``FILE.csv-metadata.json`` (the name
the W3C's CSV on the Web metadata uses), so that the CSV stays plain for every reader: a header
comment would break ``pd.read_csv(FILE)`` as written (it needs ``comment="#"``), R's ``read.csv``
and spreadsheets. JSON and standard output carry no metadata.

``--out FILE`` is written by :class:`tpc.io.output_file.OutputFile` (a new or regular file atomically, a
FIFO or character device streamed into, never replaced; never inside a result folder); standard
output by :func:`tpc.io.output_file.write_stdout` (every byte, or an error).
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from tpc.model import rates as model
from tpc.core.errors import InputError
from tpc.model.scenario import Scenario

#: Output formats of :func:`write_table`.
FORMATS = ("csv", "parquet", "json")
#: ``--out`` suffix (lower case) -> the format it means (:func:`export_format`).
SUFFIX_FORMATS = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".json": "json"}
#: Appended to a CSV file's name for its JSON sidecar of :func:`provenance`.
CSV_METADATA_SUFFIX = "-metadata.json"
#: Key of :func:`provenance` in a Parquet file's schema metadata (and in ``DataFrame.attrs``).
PARQUET_METADATA_KEY = "tpc"
#: Column names of :func:`trajectory_table`, in order.
COLUMNS = ("uav", "slot", "time_s", "decision", "x_m", "y_m", "z_m", "power_w", "rate_bps_hz")


def trajectory_table(scenario: Scenario, q: np.ndarray, p: np.ndarray):
    """A pandas DataFrame with one row per (UAV, slot), UAV-major; see the module docstring.

    q: [3, K, N+2] metres, p: [K, N+2] watts (as in ``result.npz``)."""
    import pandas as pd

    K, T = p.shape
    N = T - 2
    rate = np.full((K, T), np.nan)  # [K, N+2]
    with np.errstate(divide="ignore", invalid="ignore"):
        rate[:, 1:N + 1] = model.rates_bps_hz(scenario, q[:, :, 1:N + 1], p[:, 1:N + 1])
    slot = np.tile(np.arange(T), K)  # [K*T]
    return pd.DataFrame({
        "uav": np.repeat(np.arange(1, K + 1), T),
        "slot": slot,
        "time_s": slot * scenario.slot_s,
        "decision": (slot >= 1) & (slot <= N),
        "x_m": q[0].reshape(-1),
        "y_m": q[1].reshape(-1),
        "z_m": q[2].reshape(-1),
        "power_w": p.reshape(-1),
        "rate_bps_hz": rate.reshape(-1),
    }, columns=list(COLUMNS))


#: Column names of :func:`uav_table` (``tpc export --per-uav``), in order.
UAV_COLUMNS = ("uav", "average_rate_bps_hz", "transmit_share", "mean_power_w", "silent")


def uav_table(scenario: Scenario, q: np.ndarray, p: np.ndarray):
    """Who is served (model §10): one row per UAV with its average rate over the N decision slots
    (bit/s/Hz, exact), the share of decision slots it transmits in (p > 0), its mean power (W)
    and ``silent`` (average rate below :data:`tpc.model.checker.SILENT_RATE_BPS_HZ`)."""
    import pandas as pd

    from tpc.model.checker import SILENT_RATE_BPS_HZ

    K, T = p.shape
    N = T - 2
    rate = model.rates_bps_hz(scenario, q[:, :, 1:N + 1], p[:, 1:N + 1])  # [K, N]
    avg = rate.mean(axis=1)
    return pd.DataFrame({
        "uav": np.arange(1, K + 1),
        "average_rate_bps_hz": avg,
        "transmit_share": (p[:, 1:N + 1] > 0).mean(axis=1),
        "mean_power_w": p[:, 1:N + 1].mean(axis=1),
        "silent": avg < SILENT_RATE_BPS_HZ,
    }, columns=list(UAV_COLUMNS))


def export_format(out: str | Path | None, fmt: str | None) -> str:
    """The format of an export to ``out`` (None: standard output) given ``--format fmt`` (None:
    not given): the one the suffix of ``out`` names (:data:`SUFFIX_FORMATS`), else ``fmt``, else
    ``csv``. A ``fmt`` that contradicts the suffix is one :class:`InputError` line."""
    if fmt is not None and fmt not in FORMATS:
        raise InputError(f"export format '{fmt}': must be one of {', '.join(FORMATS)}")
    implied = None if out is None else SUFFIX_FORMATS.get(Path(out).suffix.lower())
    if implied is not None and fmt is not None and fmt != implied:
        raise InputError(f"option '--format {fmt}': contradicts --out '{out}', whose suffix "
                         f"'{Path(out).suffix}' means {implied}; drop --format or rename the file")
    return implied or fmt or "csv"


def csv_metadata_path(path: str | Path) -> Path:
    """The JSON sidecar of a CSV file: ``FILE.csv`` -> ``FILE.csv-metadata.json``."""
    path = Path(path)
    return path.with_name(path.name + CSV_METADATA_SUFFIX)


def provenance(result, table: str = "trajectory") -> dict:
    """Where an exported table comes from: ``table`` (``trajectory`` or ``per-uav``), the result
    path, the scenario's name and fingerprint, and from the result's ``summary.json`` (None for a
    bare npz) the scheme, objective (kind, weights, minimum rates), settings, outcome, git commit
    and the versions it was solved with; ``tpc_version`` is the exporting package's.

    ``result``: a :class:`tpc.io.result_folder.LoadedResult`."""
    from tpc.io.result_file import scenario_fingerprint
    from tpc.core.version import package_version

    summary = result.summary or {}
    objective = summary.get("objective")
    if isinstance(objective, dict):
        objective = {k: objective.get(k) for k in ("kind", "weights", "min_rates_bps_hz") if k in objective}
    return {
        "table": table,
        "tpc_version": package_version(),
        "result": str(Path(result.npz).resolve()),
        "scenario": result.scenario.name,
        "scenario_fingerprint": scenario_fingerprint(result.scenario),
        "scheme": summary.get("scheme"),
        "objective": objective,
        "settings": summary.get("settings"),
        "outcome": summary.get("outcome"),
        "git_commit": summary.get("git_commit"),
        "solved_with": summary.get("versions"),
    }


def write_table(df, path: str | Path, fmt: str | None = None, *, reading: tuple[Path, ...] = (),
                metadata: dict | None = None, overwrite: bool = True) -> Path:
    """Write ``df`` as ``fmt`` (one of :data:`FORMATS`; None: from the suffix, :func:`export_format`)
    to ``path`` (:class:`tpc.io.output_file.OutputFile`: atomically, or streamed into a FIFO or device;
    never into a result folder or over a file in ``reading``), with ``metadata`` (e.g.
    :func:`provenance`) in a Parquet file's schema, or, for a CSV written to a file, in its
    sidecar :func:`csv_metadata_path` (atomically too); returns ``path``. ``overwrite``: existing
    files with content may be replaced (``tpc export`` passes its ``--overwrite``)."""
    from tpc.io.output_file import OutputFile

    fmt = export_format(path, fmt)
    out = OutputFile(path, reading=reading, overwrite=overwrite)
    sidecar = None
    if metadata is not None and fmt == "csv" and out.kind != "stream":
        sidecar = OutputFile(csv_metadata_path(path), what="metadata file", reading=reading, overwrite=overwrite)
    written = out.write(table_bytes(df, fmt, metadata=metadata))
    if sidecar is not None:
        sidecar.write((json.dumps(metadata, indent=2, allow_nan=False) + "\n").encode("utf-8"))
    return written


def table_bytes(df, fmt: str, *, metadata: dict | None = None) -> bytes:
    """The content of ``df`` as ``fmt`` (one of :data:`FORMATS`): a Parquet file (``metadata``, if
    given, as JSON under the schema metadata key :data:`PARQUET_METADATA_KEY` and in the frame's
    ``attrs``, which ``pd.read_parquet`` restores), or :func:`to_text` as UTF-8."""
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        df = df.copy()
        df.attrs = {} if metadata is None else {PARQUET_METADATA_KEY: metadata}
        buf = io.BytesIO()
        df.to_parquet(buf, index=False)  # pandas writes attrs into the schema metadata
        if metadata is None:
            return buf.getvalue()
        table = pq.read_table(pa.BufferReader(buf.getvalue()))
        extra = {PARQUET_METADATA_KEY.encode(): json.dumps(metadata, allow_nan=False).encode("utf-8")}
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **extra})
        out = io.BytesIO()
        pq.write_table(table, out)
        return out.getvalue()
    return to_text(df, fmt).encode("utf-8")


def _float_text(value: float) -> str:
    """A float as CSV text: empty for NaN, else the shortest text that reads back to it, always
    with a decimal point or exponent (``repr``: ``0.0``, ``1e-07``)."""
    return "" if math.isnan(value) else repr(float(value))


def to_text(df, fmt: str) -> str:
    """CSV (full float precision, every float with a decimal point or exponent, NaN as an empty
    field) or JSON (a list of row objects, NaN as null) text of ``df``."""
    if fmt == "csv":
        text = df.copy()
        for column in text.columns:
            if text[column].dtype.kind == "f":
                text[column] = [_float_text(v) for v in text[column].tolist()]
        return text.to_csv(index=False, lineterminator="\n")
    if fmt == "json":
        columns = {c: [None if isinstance(v, float) and math.isnan(v) else v for v in df[c].tolist()]
                   for c in df.columns}
        rows = [dict(zip(columns, values)) for values in zip(*columns.values())]
        return json.dumps(rows, allow_nan=False) + "\n"
    raise InputError(f"export format '{fmt}': has no text form (use --out FILE for parquet)")
