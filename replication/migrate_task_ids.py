"""Migrate the task ids of sweep tables to the current rule (:func:`tpc.sweep.task_id`).

    .venv/bin/python -m replication.migrate_task_ids [TABLE.parquet ...]

Until issue 14 a task id hashed the FULL settings and scenario dicts, so adding any setting
changed every id and a resumed ``make sweep`` reran every task. The id now hashes only the fields
that differ from their defaults. This script rewrites the ``task_id`` column of each table
(default: ``replication/sweep-results.parquet`` and ``results/sweep/results.parquet`` when it
exists) from each row's own ``sweep``, ``scheme``, ``scenario_json`` and ``settings_json``; every
other column is kept as it is (a stored field that Settings or Scenario no longer has is ignored). It is re-runnable: a row whose id already follows the current rule
is left alone, and a table with nothing to change is not rewritten. A row whose id follows
neither rule (nor the pre-issue-14 one, recomputed here to prove the row is read right) stops the
script before anything is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from pathlib import Path

from replication.common import REPO, RESULTS
from tpc.scenario import Scenario
from tpc.settings import Settings
from tpc.storage import write_atomic
from tpc.sweep import RESULTS_FILE, task_id

TABLES = (REPO / "replication" / "sweep-results.parquet", RESULTS / "sweep" / RESULTS_FILE)


def legacy_task_id(sweep: str, scenario: dict, scheme: str, settings: dict) -> str:
    """The id rule before issue 14: sha256 of the compact JSON of the full dicts, 16 hex digits."""
    blob = json.dumps({"sweep": sweep, "scenario": scenario, "scheme": scheme, "settings": settings},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _known(cls, values: dict) -> dict:
    """The values of fields ``cls`` still has (a field removed since defines nothing any more)."""
    names = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in values.items() if k in names}


def new_ids(rows: list[dict]) -> tuple[list[str], int]:
    """(the current id of every row, how many differ from the stored ones); SystemExit on a row
    whose stored id follows no known rule."""
    out, changed = [], 0
    for i, row in enumerate(rows):
        scenario, settings = json.loads(row["scenario_json"]), json.loads(row["settings_json"])
        new = task_id(row["sweep"], Scenario(**_known(Scenario, scenario)), row["scheme"],
                      Settings(**_known(Settings, settings)))
        if row["task_id"] != new:
            if row["task_id"] != legacy_task_id(row["sweep"], scenario, row["scheme"], settings):
                raise SystemExit(f"migrate_task_ids: row {i} (task {row['task_id']}, {row['scheme']}): its id "
                                 "follows neither the current nor the pre-issue-14 rule; nothing written")
            changed += 1
        out.append(new)
    return out, changed


def migrate(path: Path) -> int:
    """Rewrite ``path``'s task ids; returns how many changed (0: the file is left untouched)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    ids, changed = new_ids(table.to_pylist())
    if len(set(ids)) != len(ids):
        raise SystemExit(f"migrate_task_ids: '{path}': two rows would get the same id; nothing written")
    if changed:
        i = table.schema.get_field_index("task_id")
        table = table.set_column(i, table.schema.field(i), pa.array(ids, type=table.schema.field(i).type))
        write_atomic(path, lambda tmp: pq.write_table(table, tmp))
    return changed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m replication.migrate_task_ids", description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="*", type=Path, help="sweep tables (default: the committed copy and results/sweep)")
    args = ap.parse_args(argv)
    for path in args.tables or [p for p in TABLES if p.is_file()]:
        changed = migrate(path)
        print(f"migrate_task_ids: {path}: {changed} task id(s) changed" + ("" if changed else " (file untouched)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
