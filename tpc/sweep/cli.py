"""The command line: ``tpc sweep SWEEP.toml --out DIR ...`` and ``python -m tpc.sweep ...``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tpc.core.exits import Terminated, run_guarded, sigterm_raises
from tpc.sweep import driver

#: The first line of ``--help``.
DESCRIPTION = "Sweeps at scale: many (scenario, scheme) tasks on dask.distributed, one Parquet table."

EPILOG = """\
examples:
  tpc sweep replication/sweeps/smoke.toml --out results/sweep-smoke
  tpc sweep replication/sweeps/monte-carlo-k4.toml --out results/sweep --workers 2
  tpc sweep my.toml --out runs/s --scheduler tcp://127.0.0.1:8786

results: DIR/results.parquet, one row per (scenario, scheme); each finished row is written at once
(a part in DIR/.results-parts/) and merged into the table in batches and when the sweep ends;
rerunning the same command skips the tasks that have a row. A results.parquet that is not a tpc
sweep table (other columns or types), or has more than 1,000,000 rows, is refused (exit 2).
exit codes: 0 all tasks ok, 1 some tasks failed or timed out (recorded as rows), 2 bad input,
            5 all tasks ok but some degraded (a solver stage failed), 70 unexpected error,
            130 interrupted
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse subparsers object; returns its parser."""
    p = subparsers.add_parser("sweep", help="run a sweep of scenarios x schemes on dask, results in Parquet",
                              description="Run (or resume) a sweep file on dask.distributed; one Parquet "
                              "row per (scenario, scheme) task.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_arguments(p)
    return p


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", type=Path, help="sweep TOML file ([sweep], [grid], [draw], [settings])")
    p.add_argument("--out", type=Path, required=True, help="output folder (results.parquet)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="connect to an existing dask scheduler (e.g. tcp://127.0.0.1:8786) instead of "
                   "starting a LocalCluster; the cluster is left as it was")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the embedded LocalCluster (default 2)")
    p.add_argument("--retry-failed", action="store_true",
                   help="also rerun tasks whose row is 'failed' or 'timeout' (their rows are replaced)")
    p.add_argument("--rerun-stale", action="store_true",
                   help="also rerun tasks whose row was computed with other settings than the sweep runs "
                   "today, e.g. under an older default (their rows are replaced; a resume names them either way)")
    p.add_argument("--debug", action="store_true",
                   help="on an unexpected error (exit 70) also print its traceback")


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand from parsed arguments; returns the exit code (tpc.core.exits):
    TPCErrors are one line (exit 2), Ctrl-C / SIGTERM give 130 with every finished row kept, an
    unexpected error is one line and exit 70 (its traceback with --debug)."""
    if args.scheduler and args.workers is not None:
        print("tpc sweep: error: --workers applies to the embedded LocalCluster only, not with --scheduler",
              file=sys.stderr)
        return 2
    with sigterm_raises():
        return run_guarded(
            lambda: driver.run_sweep(args.sweep, args.out, scheduler=args.scheduler,
                                     workers=2 if args.workers is None else args.workers, retry_failed=args.retry_failed,
                                     rerun_stale=args.rerun_stale),
            prog="tpc sweep", debug=getattr(args, "debug", False), interrupts=(KeyboardInterrupt, Terminated),
            interrupted_text="interrupted; finished rows are kept, rerun the same command to resume")


def main(argv: list[str] | None = None) -> int:
    """``python -m tpc.sweep SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N]``."""
    ap = argparse.ArgumentParser(prog="python -m tpc.sweep", description=DESCRIPTION,
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_arguments(ap)
    return run(ap.parse_args(argv))


__all__ = ["DESCRIPTION", "EPILOG", "add_parser", "main", "run"]
