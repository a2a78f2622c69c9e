"""Reading a Rerun recording back (the ``.rrd`` files :class:`tpc.viz.recording.RerunRecorder`
writes): :func:`read_rrd` reads one with ``rerun.chunk.RrdReader`` (no ``catalog`` extra needed),
as rows per entity; :func:`read_properties` its recording property ``tpc``; :func:`blueprint_count`
how many blueprints it holds. The tests and the replication read recordings this way; the Rerun
SDK is imported only when a function here is called.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any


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
    """The recording property ``name`` written by :class:`tpc.viz.recording.RerunRecorder` (``{}`` if absent)."""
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
