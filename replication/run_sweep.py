"""`make sweep` (NOT part of `make replicate`): the Monte-Carlo and K x P_max sweeps on dask, then
their figures.

    .venv/bin/python -m replication.run_sweep [--out results/sweep] [--workers 2 | --scheduler ADDR]
                                              [--sweep FILE ...] [--no-figures] [--rerun-stale]

Runs, in order, ``replication/sweeps/monte-carlo-k4.toml`` (100 random K = 4 layouts x 6 schemes)
and ``replication/sweeps/grid-k-pmax.toml`` (K in {2, 3, 4, 6} x P_max in {0.1, 1, 10} W, 4 layouts
each, 4 schemes) and ``replication/sweeps/joint-vs-seed-k4.toml`` (the same 100 K = 4 layouts,
the default scheme ``joint`` against the seed's ``pipeline``) and ``replication/sweeps/fairness-k4.toml``
(the same layouts, ``joint`` and ``orthogonal`` under the sum, max-min and proportional fairness)
and ``replication/sweeps/prune-k4.toml`` (the same layouts, ``joint`` with candidate pruning on)
into ONE table, ``results/sweep/results.parquet`` (the ``sweep`` column tells the
sweeps apart), then ``replication.fig_sweep`` writes ``figures/sweep_*.png`` from it. Every sweep
resumes: rerunning skips every task that already has a row. On 2 cores the whole thing takes hours
(seed-k4's pipeline alone is ~25 s and its full-horizon benchmark ~50 s); the :mod:`tpc.sweep`
docstring says what each scheme's times mean.

Task ids follow :func:`tpc.sweep.task_id`; a table written before issue 14 (ids over the full
settings) is brought to it by ``python -m replication.migrate_task_ids results/sweep/results.parquet``,
so that it resumes instead of rerunning. A row computed under other settings than today's (say
an older default: task ids leave a setting at its default out, so the row keeps its id) is named
in a note line when the sweep resumes and kept; ``--rerun-stale`` re-solves such rows.

Exit code 0 when every sweep completed (tasks that failed or timed out are rows of the table, and
the figures count them), 2 on bad input, 130 when interrupted (Ctrl-C or SIGTERM; the finished rows are
kept, and a rerun resumes from them).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from replication.common import FIGURES, REPO, RESULTS
from tpc.core.errors import TPCError

SWEEPS = (REPO / "replication" / "sweeps" / "monte-carlo-k4.toml",
          REPO / "replication" / "sweeps" / "grid-k-pmax.toml",
          REPO / "replication" / "sweeps" / "joint-vs-seed-k4.toml",
          REPO / "replication" / "sweeps" / "fairness-k4.toml",
          REPO / "replication" / "sweeps" / "prune-k4.toml")
OUT = RESULTS / "sweep"


def main(argv: list[str] | None = None) -> int:
    """The command line above; Ctrl-C and SIGTERM (:func:`tpc.core.exits.sigterm_raises`) end it
    with 130 and one line, every finished row kept."""
    from tpc.core.exits import INTERRUPTED, Terminated, sigterm_raises

    try:
        with sigterm_raises():
            return _main(argv)
    except (KeyboardInterrupt, Terminated):
        print("run_sweep: interrupted; finished rows are kept, rerun to resume", file=sys.stderr)
        return INTERRUPTED


def _main(argv: list[str] | None) -> int:
    from tpc.sweep import RESULTS_FILE, run_sweep

    ap = argparse.ArgumentParser(prog="python -m replication.run_sweep", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help=f"output folder (default {OUT.relative_to(REPO)})")
    ap.add_argument("--sweep", type=Path, action="append", default=None,
                    help="sweep file to run (repeatable; default: the two replication sweeps)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    ap.add_argument("--scheduler", default=None, help="use an existing dask scheduler instead")
    ap.add_argument("--no-figures", action="store_true", help="only run the sweeps")
    ap.add_argument("--rerun-stale", action="store_true",
                    help="also re-solve rows computed with other settings than today's (e.g. an older default)")
    ap.add_argument("--figures", type=Path, default=FIGURES, help="figure folder (default figures/)")
    args = ap.parse_args(argv)
    sweeps = args.sweep or list(SWEEPS)
    failed = 0
    try:
        for path in sweeps:
            rc = run_sweep(path, args.out, scheduler=args.scheduler, workers=args.workers,
                           rerun_stale=args.rerun_stale)
            failed += rc != 0
    except TPCError as exc:
        print(f"run_sweep: error: {exc}", file=sys.stderr)
        return 2
    if failed:
        print(f"run_sweep: {failed} sweep(s) have failed or timed-out rows (kept in the table, counted "
              "in the figures)")
    if args.out == OUT and (OUT / RESULTS_FILE).is_file():  # the cached copy make replicate reads
        import shutil

        from replication.sweep_numbers import TABLE
        from tpc.core.durable import write_atomic

        write_atomic(TABLE, lambda tmp: shutil.copyfile(OUT / RESULTS_FILE, tmp))
        print(f"run_sweep: cached the table as {TABLE.relative_to(REPO)}")
    if not args.no_figures:
        from replication import fig_sweep

        return fig_sweep.main(["--table", str(args.out / RESULTS_FILE), "--out", str(args.figures)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
