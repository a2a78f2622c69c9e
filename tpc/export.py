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
    the UAV's own achievable rate R_k[n] (model §3, :func:`tpc.model.rates_bps_hz`) in bit/s/Hz,
    interference from every other UAV included; empty (NaN, JSON null) at slots 0 and N+1, which
    are not part of the objective. Per decision slot the rows of all UAVs sum to S[n], and the
    mean of S[n] over n = 1..N, ``df[df.decision].groupby("slot").rate_bps_hz.sum().mean()``, is
    the S-bar that ``tpc solve`` prints.

CSV and JSON carry every float at full precision (they read back to the same numbers).

``--out FILE`` is written by :class:`tpc.outputs.OutputFile` (a new or regular file atomically, a
FIFO or character device streamed into, never replaced; never inside a result folder); standard
output by :func:`tpc.outputs.write_stdout` (every byte, or an error).
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from tpc import model
from tpc.errors import InputError
from tpc.scenario import Scenario

#: Output formats of :func:`write_table`.
FORMATS = ("csv", "parquet", "json")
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
    and ``silent`` (average rate below :data:`tpc.checker.SILENT_RATE_BPS_HZ`)."""
    import pandas as pd

    from tpc.checker import SILENT_RATE_BPS_HZ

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


def write_table(df, path: str | Path, fmt: str, *, reading: tuple[Path, ...] = ()) -> Path:
    """Write ``df`` as ``fmt`` (one of :data:`FORMATS`) to ``path``
    (:class:`tpc.outputs.OutputFile`: atomically, or streamed into a FIFO or device; never into
    a result folder or over a file in ``reading``); returns ``path``."""
    from tpc.outputs import OutputFile

    if fmt not in FORMATS:
        raise InputError(f"export format '{fmt}': must be one of {', '.join(FORMATS)}")
    out = OutputFile(path, reading=reading)
    return out.write(table_bytes(df, fmt))


def table_bytes(df, fmt: str) -> bytes:
    """The content of ``df`` as ``fmt`` (one of :data:`FORMATS`): a Parquet file, or
    :func:`to_text` as UTF-8."""
    if fmt == "parquet":
        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        return buf.getvalue()
    return to_text(df, fmt).encode("utf-8")


def to_text(df, fmt: str) -> str:
    """CSV (full float precision, NaN as an empty field) or JSON (a list of row objects, NaN as
    null) text of ``df``."""
    if fmt == "csv":
        return df.to_csv(index=False, float_format="%.17g", lineterminator="\n")
    if fmt == "json":
        columns = {c: [None if isinstance(v, float) and math.isnan(v) else v for v in df[c].tolist()]
                   for c in df.columns}
        rows = [dict(zip(columns, values)) for values in zip(*columns.values())]
        return json.dumps(rows, allow_nan=False) + "\n"
    raise InputError(f"export format '{fmt}': has no text form (use --out FILE for parquet)")
