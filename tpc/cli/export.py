"""``tpc export``: a result as a table (CSV, Parquet, JSON), to a file or standard output."""

from __future__ import annotations

import sys

from tpc.cli.common import reading, warn
from tpc.core import exits
from tpc.core.errors import InputError


def cmd_export(args) -> int:
    from tpc.io.export import (csv_metadata_path, export_format, provenance, table_bytes, trajectory_table,
                            uav_table, write_table)
    from tpc.io.output_file import OutputFile, write_stdout
    from tpc.io.result_folder import load_result
    from tpc.model.scenario import load_scenario

    fmt = export_format(args.out, args.format)
    if args.out is None and fmt == "parquet":
        raise InputError("export --format parquet: Parquet is binary; pass --out FILE.parquet")
    scenario = None if args.scenario is None else load_scenario(args.scenario)
    result = load_result(args.result, scenario)
    out = None if args.out is None else OutputFile(args.out, reading=reading(result), overwrite=args.overwrite)
    warn("export", result.warnings)
    df = (uav_table if args.per_uav else trajectory_table)(result.scenario, result.q, result.p)
    if out is None:
        write_stdout(table_bytes(df, fmt))
        return 0
    written = write_table(df, args.out, fmt, reading=reading(result), overwrite=args.overwrite,
                          metadata=provenance(result, "per-uav" if args.per_uav else "trajectory"))
    shape = "one per UAV" if args.per_uav else f"K = {result.scenario.K} UAVs x {result.scenario.N + 2} slots"
    side = f" and its metadata {csv_metadata_path(written)}" if fmt == "csv" and out.kind != "stream" else ""
    print(exits.safe_text(f"wrote {written}: {len(df)} rows ({shape}), {fmt}{side}"), file=sys.stderr)
    return 0
