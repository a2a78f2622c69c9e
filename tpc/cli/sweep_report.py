"""``tpc sweep-report``: the summary table and figures of a sweep table."""

from __future__ import annotations

import sys

from tpc.core import exits


def cmd_sweep_report(args) -> int:
    from tpc.sweep.report import format_summary, write_report

    report = write_report(args.sweep_dir, args.out, args.reference, overwrite=args.overwrite)
    for line in format_summary(report.summary, report.reference).splitlines():
        print(exits.safe_text(line))
    print(exits.safe_text(f"wrote {len(report.files)} files from {report.rows} rows (reference {report.reference}): "
                          + ", ".join(str(f) for f in report.files)), file=sys.stderr)
    return 0
