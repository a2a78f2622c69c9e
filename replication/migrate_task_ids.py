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

Issue 26 changed the id rule again, and three defaults: the settings that only choose where work
runs (:data:`tpc.model.settings.WHERE_SETTINGS`) no longer enter an id, and ``hover_candidates``,
``parallel_workers`` and ``segment_workers`` default to 0 (auto) instead of 3, 1 and 1. A row
stored before that (:func:`pre_issue26_task_id`) keeps the id of the task it was: its settings are
read with those old defaults (:data:`ISSUE26_OLD_DEFAULTS`, a stored value equal to its old
default is a default), so a sweep file that set none of them finds it again.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from pathlib import Path

from replication.common import REPO, RESULTS
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings
from tpc.core.durable import cache_key, jsonable, write_atomic
from tpc.sweep import RESULTS_FILE, defining_fields, task_id

TABLES = (REPO / "replication" / "sweep-results.parquet", RESULTS / "sweep" / RESULTS_FILE)


def legacy_task_id(sweep: str, scenario: dict, scheme: str, settings: dict) -> str:
    """The id rule before issue 14: sha256 of the compact JSON of the full dicts, 16 hex digits."""
    blob = json.dumps({"sweep": sweep, "scenario": scenario, "scheme": scheme, "settings": settings},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


#: The defaults issue 26 changed, as they were (a row stored before stored these values as defaults).
ISSUE26_OLD_DEFAULTS = {"hover_candidates": 3, "parallel_workers": 1, "segment_workers": 1}


def _issue26_defaults(settings: dict) -> dict:
    """``settings`` (a stored row's) with each value equal to its pre-issue-26 default removed."""
    return {k: v for k, v in settings.items() if not (k in ISSUE26_OLD_DEFAULTS and v == ISSUE26_OLD_DEFAULTS[k])}


def pre_issue26_task_id(sweep: str, scenario: Scenario, scheme: str, settings: dict) -> str:
    """The id rule from issue 14 to issue 26: :func:`tpc.sweep.task_id` with every setting that
    differs from its default of then (worker counts and schedulers included)."""
    old = {**{f.name: f.default for f in dataclasses.fields(Settings)}, **ISSUE26_OLD_DEFAULTS}
    values = {**old, **settings}
    key = {"sweep": sweep, "scenario": defining_fields(scenario), "scheme": scheme,
           "settings": {k: v for k, v in values.items() if k in old and jsonable(v) != jsonable(old[k])}}
    return cache_key(key, 16)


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
        sc, known = Scenario(**_known(Scenario, scenario)), _known(Settings, settings)
        # the objective axis (issue 24) came after both older rules: a row without it is a sum row
        objective = row.get("objective") if isinstance(row.get("objective"), str) else "sum"
        new = task_id(row["sweep"], sc, row["scheme"], Settings(**known), objective)
        if row["task_id"] != new:
            # stored before issue 26 (or migrated from then): its old defaults are defaults
            new = task_id(row["sweep"], sc, row["scheme"], Settings(**_issue26_defaults(known)))
        if row["task_id"] != new:
            if row["task_id"] not in (legacy_task_id(row["sweep"], scenario, row["scheme"], settings),
                                      pre_issue26_task_id(row["sweep"], sc, row["scheme"], known)):
                raise SystemExit(f"migrate_task_ids: row {i} (task {row['task_id']}, {row['scheme']}): its id "
                                 "follows neither the current, the pre-issue-26 nor the pre-issue-14 rule; "
                                 "nothing written")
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
