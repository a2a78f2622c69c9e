"""The ``tpc`` command line (also ``python -m tpc``).

Commands: ``solve``, ``compare``, ``check``, ``certify``, ``export``, ``plot``, ``settings``, ``sweep``, ``sweep-report``;
``tpc --version``.
Exit codes (:mod:`tpc.core.exits`, the README's table; every command follows it): 0 success
(``check``: feasible); 1 ``check``: a constraint is violated (``sweep``: some rows failed); 2 bad
input (scenario, settings, result file, option, output location); 3 no flight found, the
stay-at-start trajectory was written; 4 a solver stage failed, nothing written; 5 degraded: a
checked result was written but a solver stage failed on the way; 70 unexpected error (traceback
with ``--debug``); 130 interrupted (nothing half-written is left behind); 141 standard output
closed by its reader. Everything printed numbers UAVs 1..K (the arrays index them from 0).

This module holds the parser, the signal handlers and :func:`main`; each command is a module of
its own (imported when it runs): :mod:`tpc.cli.solve`, :mod:`tpc.cli.compare`, :mod:`tpc.cli.check`
(``check`` and ``certify``), :mod:`tpc.cli.export`, :mod:`tpc.cli.plot`, :mod:`tpc.cli.settings`,
:mod:`tpc.cli.sweep_report` (``sweep`` is :mod:`tpc.sweep.cli`); :mod:`tpc.cli.options` turns the
options ``solve`` and ``compare`` share into settings and an objective, :mod:`tpc.cli.common` holds what
the commands that read a result share. No module of the package imports NumPy or a solver module at
module level.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from tpc.cli import options
from tpc.core import exits

EPILOG = """\
examples:
  tpc solve replication/scenarios/seed-k4.toml --out results/seed-k4
  tpc solve my.toml --out runs/a --overwrite --quiet --set sca_max_iter=50
  tpc solve my.toml --out runs/a --record runs/a.rrd && rerun runs/a.rrd
  tpc solve my.toml --out runs/fh --scheme full-horizon
  tpc compare my.toml --schemes joint,pipeline,orthogonal --out runs/cmp
  tpc check replication/scenarios/seed-k4.toml results/seed-k4
  tpc certify replication/scenarios/seed-k4.toml results/seed-k4 --bound-time-limit 60
  tpc export results/seed-k4 --out seed-k4.csv
  tpc plot replication/scenarios/seed-k4.toml results/seed-k4 --out seed-k4.png
  tpc plot replication/scenarios/seed-k4.toml results/seed-k4 --animate seed-k4.gif
  tpc settings
  tpc sweep replication/sweeps/smoke.toml --out results/sweep-smoke
  tpc sweep replication/sweeps/monte-carlo-k4.toml --out results/sweep --scheduler tcp://127.0.0.1:8786
  tpc sweep-report results/sweep-smoke --reference pipeline

""" + exits.epilog_lines() + "\n"


class _Terminated(BaseException):
    """Raised from the SIGTERM handler so cleanup code runs as for Ctrl-C."""


#: Seconds after which a signal that arrived inside an import is sent again (:func:`_deferred_if_importing`).
IMPORT_RETRY_S = 0.05


def _importing(frame) -> bool:
    """Whether ``frame`` runs inside an import (importlib's frames below it)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _deferred_if_importing(signum: int, frame) -> bool:
    """A signal that arrives while a module is imported is sent to this process again a moment
    later instead of raising there: code that a C extension runs while it is imported may clear
    an exception it did not expect, and the Ctrl-C or SIGTERM was then lost (a `tpc solve` that
    ran to its end, exit 0, after a SIGINT during its solver imports: test_signals, once in a
    clean clone). True when it was deferred."""
    if not _importing(frame):
        return False
    import os
    import threading

    again = threading.Timer(IMPORT_RETRY_S, os.kill, (os.getpid(), signum))
    again.daemon = True
    again.start()
    return True


def _on_sigterm(signum, frame):  # pragma: no cover - exercised by a subprocess test
    if not _deferred_if_importing(signum, frame):
        raise _Terminated()


class _Interrupted(KeyboardInterrupt):
    """Ctrl-C in the command line. Python's own KeyboardInterrupt, raised inside code that a C
    extension runs while it is imported, marks the interpreter to exit by SIGINT at the end
    even though the CLI caught it and said "interrupted" (exit -2, not 130); a subclass does not."""


def _on_sigint(signum, frame):  # pragma: no cover - exercised by a subprocess test
    if not _deferred_if_importing(signum, frame):
        raise _Interrupted()


def _parser() -> argparse.ArgumentParser:
    from tpc import __version__
    from tpc.schemes import registry as schemes

    ap = argparse.ArgumentParser(
        prog="tpc",
        description="Joint trajectory and power control for multi-UAV interference channels "
        "(fly-hover-fly SCA, after Shen et al., IEEE TSP 2020).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--version", action="version", version=f"tpc {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    s = sub.add_parser("solve", help="solve a scenario and write a result folder",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  tpc solve replication/scenarios/seed-k4.toml --out results/seed-k4\n"
                              "  tpc solve my.toml --out runs/a --set sca_max_iter=50 --set extrapolate=false\n\n"
                              "settings: the scenario file's [settings] table, then --max-iter, --tol and --set\n"
                              "(each name once); `tpc settings` lists every setting with its default and range")
    s.add_argument("scenario", type=Path, help="scenario TOML file ([scenario] table, optional [settings])")
    s.add_argument("--out", type=Path, required=True, help="result folder to create")
    s.add_argument("--overwrite", action="store_true",
                   help="replace the result folder (and the --record file) if it exists")
    s.add_argument("--quiet", action="store_true", help="no per-iteration progress")
    s.add_argument("--benchmark", action="store_true",
                   help="also run the full-horizon SCA benchmark and record it in summary.json")
    s.add_argument("--scheme", default=schemes.DEFAULT_SCHEME, choices=schemes.names(),
                   help=schemes.help_text())
    options.solver_options(s)
    s.add_argument("--record", type=Path, default=None, metavar="FILE.rrd",
                   help="also write a Rerun recording of every SCA iteration and the final trajectory "
                        "(open it with: rerun FILE.rrd); kept, finalised, if the solve fails; if it cannot be "
                        "written (full disk) the result is still written and the exit code is 5")
    s.add_argument("--overwrite-record", action="store_true",
                   help="replace an existing --record file (e.g. left by an interrupted run) without "
                        "touching the result folder")
    cm = sub.add_parser("compare", help="solve a scenario with several schemes and print them side by side",
                        formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="prints one row per scheme: S-bar, every UAV's average rate, the silent UAVs\n"
                               "(average rate below 0.001 bit/s/Hz), wall time, the exact checker's verdict and\n"
                               "the outcome; a scheme that fails is a FAILED row (its error in one line) and the\n"
                               "others still run. With --out DIR, DIR/SCHEME is each scheme's result folder (as\n"
                               "tpc solve writes it: tpc check / export / plot read it).\n"
                               "exit: 0 every scheme ok; 4 some scheme failed; else 3 some fell back to the\n"
                               "stay-at-start trajectory; else 5 some were degraded\n\n"
                               "schemes: " + ", ".join(schemes.names()) + "\n\n"
                               "examples:\n  tpc compare replication/scenarios/seed-k4.toml --schemes joint,pipeline,orthogonal\n"
                               "  tpc compare my.toml --schemes pipeline,full-horizon,initial --out runs/cmp --overwrite")
    cm.add_argument("scenario", type=Path, help="scenario TOML file ([scenario] table, optional [settings])")
    cm.add_argument("--schemes", required=True, metavar="A,B,...",
                    help="comma-separated scheme names, each once (" + ", ".join(schemes.names()) + ")")
    cm.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="also write each scheme's result folder DIR/SCHEME")
    cm.add_argument("--overwrite", action="store_true", help="replace a DIR/SCHEME result folder if it exists")
    cm.add_argument("--progress", action="store_true", help="per-iteration progress of every solve (stderr)")
    options.solver_options(cm)
    c = sub.add_parser("check", help="check a result against a scenario's exact constraints",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="examples:\n  tpc check replication/scenarios/seed-k4.toml results/seed-k4\n"
                              "  tpc check replication/scenarios/seed-k4.toml results/seed-k4/result.npz")
    c.add_argument("scenario", type=Path, help="scenario TOML file the result is checked against")
    c.add_argument("result", type=Path, help="result folder of `tpc solve`, or an npz file with arrays "
                   "q [3, K, N+2] (m) and p [K, N+2] (W)")
    c.add_argument("--tol", type=float, default=1e-6, help="relative tolerance (default 1e-6)")
    ce = sub.add_parser("certify", help="certify a result: per-slot globally optimal powers for its trajectory, "
                        "and an upper bound on the objective over every trajectory (certificate.json)",
                        formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="writes certificate.json into the result folder (beside result.npz), replacing only\n"
                               "a certificate of tpc's; `tpc check` shows it. Objectives: sum and weighted (the\n"
                               "result's own, from summary.json or the scenario file's [objective]).\n\n"
                               "examples:\n  tpc certify replication/scenarios/seed-k4.toml results/seed-k4\n"
                               "  tpc certify my.toml runs/a --tol 1e-3 --no-bound --out runs/a-certified")
    ce.add_argument("scenario", type=Path, help="scenario TOML file of the result")
    ce.add_argument("result", type=Path, help="result folder of `tpc solve` (or its result.npz)")
    ce.add_argument("--tol", type=float, default=1e-2,
                    help="power certificate tolerance, absolute, bit/s/Hz per slot (default 1e-2)")
    ce.add_argument("--time-limit", type=float, default=None, metavar="S",
                    help="stop the power search after the first round past S seconds (default: none)")
    ce.add_argument("--bound-tol", type=float, default=1e-2,
                    help="relative tolerance of each reach set's bound in the objective bound (default 1e-2)")
    ce.add_argument("--bound-time-limit", type=float, default=60.0, metavar="S",
                    help="time limit of the objective bound's search (default 60 s)")
    ce.add_argument("--no-bound", action="store_true", help="only the power certificate")
    ce.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="also write the result with the best powers found (checked) as a new result folder")
    ce.add_argument("--overwrite", action="store_true", help="replace the --out folder if it is a tpc result")
    e = sub.add_parser("export", help="write a result as a table: one row per UAV and slot (CSV, Parquet, JSON)",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="columns: uav (1..K), slot (0..N+1; 1..N are decisions), time_s, decision, x_m, y_m,\n"
                              "z_m, power_w, rate_bps_hz (the UAV's own rate; empty at slots 0 and N+1)\n\n"
                              "provenance (scenario, scheme, objective, settings, tpc version): Parquet schema\n"
                              "metadata 'tpc' (pd.read_parquet(f).attrs['tpc']); a CSV file gets its JSON sidecar\n"
                              "FILE.csv-metadata.json\n\n"
                              "examples:\n  tpc export results/seed-k4 --out seed-k4.csv\n"
                              "  tpc export results/seed-k4 --format json | head\n"
                              "  tpc export copy.npz --scenario my.toml --out copy.parquet")
    e.add_argument("result", type=Path, help="result folder of `tpc solve` (or its result.npz)")
    e.add_argument("--format", default=None, choices=("csv", "parquet", "json"),
                   help="default: the suffix of --out (.csv, .parquet or .pq, .json), else csv; a --format that "
                        "contradicts the suffix is refused")
    e.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="file to write: a new file (an existing one only with --overwrite; replaced "
                        "atomically), or a FIFO or character device (streamed into, never replaced); never inside a "
                        "result folder; default: standard output (csv, json)")
    e.add_argument("--overwrite", action="store_true",
                   help="replace --out (and a CSV's metadata sidecar) if it exists and is not empty")
    e.add_argument("--scenario", type=Path, default=None, metavar="FILE.toml",
                   help="the scenario of the result; needed for an npz without summary.json beside it")
    e.add_argument("--per-uav", action="store_true",
                   help="one row per UAV instead: uav, average_rate_bps_hz, transmit_share, mean_power_w, silent "
                        "(who is served)")
    pl = sub.add_parser("plot", help="draw a result: top-down view, altitude, power and rates over time (PNG); "
                                     "--animate: a GIF of the flight",
                        formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="examples:\n  tpc plot replication/scenarios/seed-k4.toml results/seed-k4 --out seed-k4.png\n"
                               "  tpc plot replication/scenarios/seed-k4.toml results/seed-k4 --animate seed-k4.gif")
    pl.add_argument("scenario", type=Path, help="scenario TOML file of the result")
    pl.add_argument("result", type=Path, help="result folder of `tpc solve` (or an npz with q and p)")
    pl.add_argument("--out", type=Path, default=None, metavar="FIG.png",
                    help="image to write (a new file; an existing one only with --overwrite, replaced atomically; "
                         "never inside a result folder); the format follows the suffix (png, pdf, svg, jpg, ...), a "
                         "name without one is refused")
    pl.add_argument("--animate", type=Path, default=None, metavar="RUN.gif",
                    help="also (or instead) write an animated GIF of the flight, one frame per slot (at most 100; "
                         "same rules as --out)")
    pl.add_argument("--title", default=None, help="figure title (default: the scenario name and S-bar)")
    pl.add_argument("--overwrite", action="store_true",
                    help="replace --out / --animate if it exists and is not empty")
    se = sub.add_parser("settings", help="list every solver setting with its default, range and unit",
                        formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="set them in a scenario file's [settings] table, a sweep file's [settings]\n"
                               "table, or with tpc solve --set NAME=VALUE")
    se.add_argument("--toml", action="store_true",
                    help="print a commented [settings] table with every default, to paste into a scenario file")
    se.add_argument("--preset", default=None, metavar="NAME",
                    help="print the settings of preset NAME (one per line, NAME = VALUE as in a [settings] "
                         "table) instead; --preset list names them all")
    from tpc import sweep  # argparse only; dask is imported when a sweep runs

    sweep.add_parser(sub)
    sr = sub.add_parser("sweep-report", help="summarise a sweep table: per-scheme table and figures (PNG)",
                        formatter_class=argparse.RawDescriptionHelpFormatter,
                        epilog="writes FOLDER/summary.csv (one row per objective and scheme: rows, usable rows,\n"
                               "S-bar median and quartiles, the reference's median gain over it on the same layouts)\n"
                               "and the figures sweep_sbar_cdf.png, sweep_gain.png, and when the sweep varies them\n"
                               "sweep_sbar_vs_pmax.png, sweep_sbar_vs_k.png, sweep_runtime_vs_k.png; prints the table.\n"
                               "Only rows with status ok and a feasible check enter a statistic.\n\n"
                               "examples:\n  tpc sweep-report results/sweep-smoke\n"
                               "  tpc sweep-report results/sweep --reference joint --out results/sweep-report")
    sr.add_argument("sweep_dir", type=Path, metavar="DIR",
                    help="output folder of `tpc sweep` (or a sweep table .parquet file)")
    sr.add_argument("--reference", default=None, metavar="SCHEME",
                    help="the scheme whose gain over every other scheme is measured (default pipeline if the "
                         "table has it, else joint)")
    sr.add_argument("--out", type=Path, default=None, metavar="FOLDER",
                    help="folder for summary.csv and the figures (default DIR/report); its files are new, or "
                         "replaced atomically with --overwrite")
    sr.add_argument("--overwrite", action="store_true",
                    help="replace the report's files (summary.csv and the figures) if they exist and are not empty")
    for parser in sub.choices.values():  # --debug on every subcommand (sweep adds its own)
        if "--debug" not in parser._option_string_actions:
            exits.add_debug_flag(parser)
    return ap


def main(argv: list[str] | None = None) -> int:
    # the SIGTERM handler first, before the parser's imports (the sweep's bring NumPy): a SIGTERM
    # at any moment from here on ends the run with 130, as Ctrl-C does
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    # Ctrl-C too, unless it is ignored (a background job of a shell without job control)
    previous_int = signal.getsignal(signal.SIGINT)
    if previous_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        try:
            args = _parser().parse_args(argv)
        except (KeyboardInterrupt, _Terminated):
            print("tpc: interrupted; nothing was started", file=sys.stderr)
            return exits.INTERRUPTED
        return exits.run_guarded(lambda: _dispatch(args), prog="tpc", debug=getattr(args, "debug", False),
                                 interrupts=(KeyboardInterrupt, _Terminated))
    finally:
        signal.signal(signal.SIGTERM, previous)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_int)


def _dispatch(args) -> int:
    if args.command == "sweep":
        from tpc import sweep

        return sweep.run(args)
    from tpc.cli import check, compare, export, plot, settings, solve, sweep_report

    return {"solve": solve.cmd_solve, "compare": compare.cmd_compare, "check": check.cmd_check,
            "certify": check.cmd_certify, "export": export.cmd_export, "plot": plot.cmd_plot,
            "settings": settings.cmd_settings, "sweep-report": sweep_report.cmd_sweep_report}[args.command](args)
