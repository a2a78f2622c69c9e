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
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from tpc.core import exits
from tpc.core.errors import InputError, SettingsError, TPCError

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


def _on_sigterm(signum, frame):  # pragma: no cover - exercised by a subprocess test
    raise _Terminated()


class _Interrupted(KeyboardInterrupt):
    """Ctrl-C in the command line. Python's own KeyboardInterrupt, raised inside code that a C
    extension runs while it is imported, marks the interpreter to exit by SIGINT at the end
    even though the CLI caught it and said "interrupted" (exit -2, not 130); a subclass does not."""


def _on_sigint(signum, frame):  # pragma: no cover - exercised by a subprocess test
    raise _Interrupted()


def _solver_options(s: argparse.ArgumentParser) -> None:
    """The options of a solve that ``solve`` and ``compare`` share: objective and settings."""
    s.add_argument("--objective", default=None, metavar="KIND",  # checked by tpc.model.objective (no NumPy at start-up)
                   help="what to maximise over the UAVs' average rates: sum (default, the seed's), weighted, "
                        "max-min, proportional (overrides the scenario file's [objective] kind; its weights and "
                        "min_rates_bps_hz stay)")
    s.add_argument("--weights", default=None, metavar="W1,W2,...",
                   help="per-UAV weights of weighted / max-min / proportional (overrides [objective] weights)")
    s.add_argument("--min-rates", default=None, metavar="R1,R2,...",
                   help="per-UAV minimum average rates in bit/s/Hz, 0 = none (overrides [objective] min_rates_bps_hz)")
    s.add_argument("--preset", default=None, metavar="NAME",
                   help="start from a named set of settings over the file's [settings] (default, seed, swarm; "
                        "see `tpc settings --preset NAME`); --max-iter, --tol and --set win over it")
    s.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="assignments",
                   help="set any solver setting, e.g. --set sca_max_iter=50 (repeatable; see `tpc settings`)")
    s.add_argument("--max-iter", type=int, default=None,
                   help="cap on flight-phase SCA iterations (the same as --set sca_max_iter=N)")
    s.add_argument("--tol", type=float, default=None,
                   help="relative-change stopping tolerance of the SCA (the same as --set sca_tol=X)")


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
    _solver_options(s)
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
    _solver_options(cm)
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
                   help="file to write: a new or regular file (replaced atomically), or a FIFO or character "
                        "device (streamed into, never replaced); never inside a result folder; default: "
                        "standard output (csv, json)")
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
                    help="image to write (replaced atomically if it exists; never inside a result folder); "
                         "the format follows the suffix (png, pdf, svg, jpg, ...), a name without one is refused")
    pl.add_argument("--animate", type=Path, default=None, metavar="RUN.gif",
                    help="also (or instead) write an animated GIF of the flight, one frame per slot (at most 100; "
                         "same rules as --out)")
    pl.add_argument("--title", default=None, help="figure title (default: the scenario name and S-bar)")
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
                    help="folder for summary.csv and the figures (default DIR/report; files in it are replaced "
                         "atomically)")
    for parser in sub.choices.values():  # --debug on every subcommand (sweep adds its own)
        if "--debug" not in parser._option_string_actions:
            exits.add_debug_flag(parser)
    return ap


def _solver_settings(args, file_settings):
    """The run's Settings: the scenario file's [settings] (``Scenario.settings``), then --preset,
    then --max-iter, --tol and --set, through :func:`tpc.model.settings.settings_for` as :func:`tpc.solve`
    does; an error names the flag and the setting."""
    from tpc.model.settings import parse_assignment, preset, settings_for

    try:
        base = preset(args.preset) if args.preset is not None else {}
    except SettingsError as exc:
        raise SettingsError(f"option '--preset {args.preset}': {exc}") from None

    given: dict[str, tuple[str, object]] = {}  # setting -> (flag as typed, value)

    def put(flag: str, name: str, value: object) -> None:
        if name in given:
            raise SettingsError(f"option '{flag}': setting '{name}' is already given by '{given[name][0]}'")
        given[name] = (flag, value)

    if args.max_iter is not None:
        put(f"--max-iter {args.max_iter}", "sca_max_iter", args.max_iter)
    if args.tol is not None:
        put(f"--tol {args.tol:g}", "sca_tol", args.tol)
    for text in args.assignments:
        try:
            name, value = parse_assignment(text)
        except SettingsError as exc:
            raise SettingsError(f"option '--set {text}': {exc}") from None
        put(f"--set {text}", name, value)
    for name, (flag, value) in given.items():  # one at a time, so that an error names its flag
        try:
            settings_for(file_settings, {name: value})
        except SettingsError as exc:
            raise SettingsError(f"option '{flag}': {exc}") from None
    return settings_for(file_settings, {**base, **{name: value for name, (_, value) in given.items()}})


def _objective(args, file_objective, K: int):
    """The objective of a solve: the scenario file's ``[objective]`` table, then ``--objective``,
    ``--weights`` and ``--min-rates`` (each a one-line error naming its option)."""
    from tpc.model.objective import KINDS, Objective

    if args.objective is not None and args.objective not in KINDS:
        raise InputError(f"option '--objective {args.objective}': not an objective (known: {', '.join(KINDS)})")
    base = file_objective or Objective()
    fields = {"kind": base.kind, "weights": base.weights, "min_rates_bps_hz": base.min_rates_bps_hz}
    if args.objective is not None:
        fields["kind"] = args.objective
        if args.objective == "sum":
            fields["weights"] = None
    for flag, name, text in (("--weights", "weights", args.weights), ("--min-rates", "min_rates_bps_hz",
                                                                        args.min_rates)):
        if text is None:
            continue
        try:
            fields[name] = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise InputError(f"option '{flag} {text}': expected {K} comma-separated numbers") from None
        if len(fields[name]) != K:
            raise InputError(f"option '{flag} {text}': expected {K} comma-separated numbers (one per UAV), "
                             f"got {len(fields[name])}")
    try:
        obj = Objective(**fields)
        obj.check_size(K)
    except TPCError as exc:
        raise InputError(f"objective: {exc}") from None
    return obj


def _cmd_solve(args) -> int:
    from tpc.schemes import registry as schemes
    from tpc.io.outputs import OutputClaim
    from tpc.model.scenario import load_scenario

    try:
        schemes.get(args.scheme).require_available()  # before anything is read or claimed
    except InputError as exc:
        raise InputError(f"option '--scheme {args.scheme}': {exc}") from None
    scenario = load_scenario(args.scenario)  # with its file's [settings] and [objective]
    settings = _solver_settings(args, scenario.settings)
    args.objective_value = _objective(args, scenario.objective, scenario.K)
    # claimed (exclusively) and checked writable before any compute; released at the end
    with OutputClaim(args.out, overwrite=args.overwrite, record=args.record,
                     overwrite_record=args.overwrite or args.overwrite_record) as claim:
        return _solve_into(args, scenario, settings, claim)


def _solve_into(args, scenario, settings, claim) -> int:
    from tpc.model.observe import HEARTBEAT_S, Observer, ProgressPrinter
    from tpc.core.outcome import assess
    from tpc.schemes.pipeline import solve, solve_full_horizon
    from tpc.io.results import write_result

    # each rate stage's ETA from its iteration budget and measured step times (tpc.model.observe)
    budgets = {"hover": (settings.hover_tol, settings.hover_max_iter), "sca": (settings.sca_tol, settings.sca_max_iter)}
    printer = None if args.quiet else ProgressPrinter(budgets=budgets, heartbeat_s=HEARTBEAT_S)
    observer = printer or Observer()
    recorder = None
    if args.record is not None:
        from tpc.model.observe import Fanout
        from tpc.viz.recording import RerunRecorder

        recorder = RerunRecorder(scenario, args.record)
        observer = Fanout(observer, recorder)
    t0 = time.perf_counter()
    if printer is not None:
        printer.start()  # its heartbeat: a status line whenever no line came for HEARTBEAT_S
    try:
        sol = solve(scenario, settings, observer, scheme=args.scheme, objective=args.objective_value)
        if recorder is not None:
            recorder.record_final(sol.q, sol.p, scenario.slot_s)
        extra = {}
        stages = dict(sol.stages)
        if args.benchmark:
            bench = solve_full_horizon(scenario, sol.start_q, sol.start_p, settings, observer)
            stages.update({f"benchmark/{k}": v for k, v in bench.stages.items()})
            extra["benchmark"] = {
                "scheme": "full-horizon",
                "average_sum_rate_bps_hz": bench.average_sum_rate_bps_hz,
                "stages": {k: v.to_dict() for k, v in bench.stages.items()},
            }
    finally:
        if printer is not None:
            printer.close()
        if recorder is not None:
            recorder.close()
    outcome = assess(stages, sol.fallback_reason)
    # a recording that could not be written (full disk, file-size limit) does not cost the result:
    # the folder is written, the failure is one line, and the exit code is 5 instead of 0
    record_error = None if recorder is None else recorder.error
    folder = write_result(args.out, sol, extra=extra, claim=claim, outcome=outcome)
    if outcome.outcome == "fallback":
        print(f"tpc: no flight found: {exits.one_line(outcome.reason)}; wrote the stay-at-start trajectory "
              "instead (checked feasible)", file=sys.stderr)
    if record_error is not None:
        print(exits.safe_text(f"tpc: warning: {record_error}; the result folder is complete "
                              f"(exit {exits.DEGRADED})"), file=sys.stderr)
    served = sol.objective_report
    if served.silent_uavs and sol.objective.kind == "sum":
        uavs = ", ".join(str(k) for k in served.silent_uavs)
        print(f"tpc: note: UAV {uavs} {'is' if len(served.silent_uavs) == 1 else 'are'} silent (average rate below "
              f"0.001 bit/s/Hz): the sum-rate optimum switches {'it' if len(served.silent_uavs) == 1 else 'them'} "
              "off; --objective max-min or proportional serves every UAV", file=sys.stderr)
    rates = " ".join(f"{v:.3f}" for v in served.average_rates_bps_hz)
    print(exits.safe_text(
          f"{scenario.name} [{sol.scheme}, {sol.objective.name}]: m_L = {sol.m_l}, m = {sol.m}, "
          f"S-bar initial {sol.initial_average_sum_rate_bps_hz:.4f} -> final "
          f"{sol.average_sum_rate_bps_hz:.4f} bit/s/Hz, per UAV {rates}, "
          f"{len(served.silent_uavs)} silent, checked feasible, "
          f"{time.perf_counter() - t0:.1f} s; wrote {folder}/result.npz and summary.json"
          + ("" if recorder is None else f" and the recording {args.record}" if record_error is None
             else " (the recording FAILED)")
          + f"; {outcome.line()}"))
    code = exits.code_of_outcome(outcome.outcome)
    return exits.DEGRADED if record_error is not None and code == exits.OK else code


def _compare_schemes(text: str) -> list[str]:
    """The names of ``--schemes A,B,...``: each a registry scheme, available, listed once."""
    from tpc.schemes import registry as schemes

    listed = [n.strip() for n in text.split(",")]
    if not all(listed):
        raise InputError(f"option '--schemes {text}': expected comma-separated scheme names "
                         f"({', '.join(schemes.names())})")
    for name in listed:
        try:
            schemes.get(name).require_available()
        except InputError as exc:
            raise InputError(f"option '--schemes {text}': {exc}") from None
    if len(set(listed)) != len(listed):
        raise InputError(f"option '--schemes {text}': lists a scheme twice")
    return listed


#: ``tpc compare``'s exit code when schemes did not all end ok: the first of these that occurs.
COMPARE_SEVERITY = ("failed", "fallback", "degraded")


def _cmd_compare(args) -> int:
    import contextlib

    from tpc.model.observe import Observer, ProgressPrinter
    from tpc.io.outputs import OutputClaim
    from tpc.schemes.pipeline import solve
    from tpc.io.results import write_result
    from tpc.model.scenario import load_scenario

    names = _compare_schemes(args.schemes)
    scenario = load_scenario(args.scenario)
    settings = _solver_settings(args, scenario.settings)
    objective = _objective(args, scenario.objective, scenario.K)
    rows = []
    with contextlib.ExitStack() as stack:  # every folder claimed before any compute
        claims = {} if args.out is None else {
            n: stack.enter_context(OutputClaim(args.out / n, overwrite=args.overwrite)) for n in names}
        for name in names:
            print(exits.safe_text(f"tpc compare: {name} ..."), file=sys.stderr)
            t0 = time.perf_counter()
            try:
                sol = solve(scenario, settings, ProgressPrinter() if args.progress else Observer(), scheme=name,
                            objective=objective)
            except (InputError, SettingsError):
                raise  # the same for every scheme: bad input, exit 2
            except TPCError as exc:
                rows.append((name, None, f"{type(exc).__name__}: {exits.one_line(exc)}", time.perf_counter() - t0))
                continue
            wall = time.perf_counter() - t0
            folder = None if args.out is None else write_result(args.out / name, sol, claim=claims[name])
            rows.append((name, sol, folder, wall))
    for line in compare_table(rows):
        print(exits.safe_text(line))
    seen = {"failed" if sol is None else sol.outcome.outcome for _, sol, _, _ in rows}
    for what in COMPARE_SEVERITY:
        if what in seen:
            return exits.SOLVER_FAILURE if what == "failed" else exits.code_of_outcome(what)
    return exits.OK


def compare_table(rows) -> list[str]:
    """``tpc compare``'s table, one line per (scheme, Solution or None, folder or error line, wall s)."""
    head = (f"{'scheme':<16} {'S-bar':>8}  {'per-UAV average rate bit/s/Hz':<32} {'silent':<8} {'wall s':>8}  "
            f"{'checked':<9} outcome")
    lines = [head, "-" * len(head)]
    for name, sol, where, wall in rows:
        if sol is None:
            lines.append(f"{name:<16} {'-':>8}  FAILED after {wall:.1f} s: {where}")
            continue
        served = sol.objective_report
        rates = " ".join(f"{v:.3f}" for v in served.average_rates_bps_hz)
        silent = ",".join(str(k) for k in served.silent_uavs) or "none"
        lines.append(f"{name:<16} {sol.average_sum_rate_bps_hz:>8.4f}  {rates:<32} {silent:<8} {wall:>8.1f}  "
                     f"{'feasible' if sol.check.ok else 'VIOLATED':<9} {sol.outcome.outcome}"
                     + ("" if where is None else f"  -> {where}"))
    lines.append("S-bar: average sum rate, bit/s/Hz; silent: UAVs (1..K) below 0.001 bit/s/Hz; checked: the exact "
                 "checker on the returned trajectory")
    return lines


def _warn(command: str, warnings) -> None:
    """The warnings of a read result (tpc.io.result_file.scenario_mismatch), one stderr line each."""
    for warning in warnings:
        print(f"tpc {command}: warning: {exits.safe_text(warning)}", file=sys.stderr)


def _cmd_check(args) -> int:
    from tpc.io.result_file import check_file
    from tpc.model.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    report = check_file(scenario, args.result, tol=args.tol)
    _warn("check", report.warnings)
    print(report.format_table())
    if report.ok:
        print(f"feasible: every constraint within {args.tol:g} (relative)")
        _show_certificate(scenario, args.result)
        return 0
    for line in report.failures():
        print(f"VIOLATED: {line}")
    _show_certificate(scenario, args.result)
    return 1


def _show_certificate(scenario, result_path) -> None:
    """``tpc check``: the certificate beside the result, when there is one (a warning line if it
    cannot be read; never a change of the verdict)."""
    from tpc.certify import certificate_lines, read_certificate
    from tpc.io.result_file import read_result_arrays, result_npz_path

    npz = result_npz_path(result_path)
    try:
        data = read_certificate(npz)
    except TPCError as exc:
        _warn("check", [exits.one_line(exc)])
        return
    if data is None:
        return
    arrays = read_result_arrays(npz)
    for line in certificate_lines(data, arrays["q"], arrays["p"]):
        print(exits.safe_text(line))


def _positive(flag: str, value, allow_none: bool = True) -> None:
    import math

    if value is None and allow_none:
        return
    if value is None or not math.isfinite(value) or value <= 0:
        raise InputError(f"option '{flag} {value}': must be a positive number")


def _cmd_certify(args) -> int:
    import dataclasses
    import json

    from tpc.certify import (CERTIFICATE_JSON, certificate_lines, certificate_payload, certify_powers,
                             sbar_upper_bound, separable_weights, write_certificate)
    from tpc.model.checker import check
    from tpc.model.objective import Objective
    from tpc.io.outputs import OutputClaim
    from tpc.io.results import load_result, write_result
    from tpc.model.scenario import read_scenario_parts

    _positive("--tol", args.tol, allow_none=False)
    _positive("--time-limit", args.time_limit)
    _positive("--bound-tol", args.bound_tol, allow_none=False)
    _positive("--bound-time-limit", args.bound_time_limit, allow_none=False)
    scenario, file_settings, file_objective = read_scenario_parts(args.scenario)
    result = load_result(args.result, scenario)
    _warn("certify", result.warnings)
    objective = file_objective or Objective()
    recorded = (result.summary or {}).get("objective")
    if isinstance(recorded, dict) and isinstance(recorded.get("kind"), str):
        try:
            objective = Objective(kind=recorded["kind"], weights=recorded.get("weights"),
                                  min_rates_bps_hz=recorded.get("min_rates_bps_hz"))
        except TPCError as exc:
            raise InputError(f"summary file of '{result.npz}': objective: {exc}") from None
    separable_weights(objective, scenario.K)  # one line for max-min / proportional / minimum rates
    report = check(scenario, result.q, result.p)
    if not report.ok:
        raise InputError(f"result '{result.npz}': fails the exact checker ({report.failures()[0]}); "
                         "only a feasible trajectory is certified")
    claim = None if args.out is None else OutputClaim(args.out, overwrite=args.overwrite)
    try:
        power = certify_powers(scenario, result.q, result.p, objective, tol=args.tol, time_limit_s=args.time_limit)
        bound = None if args.no_bound else sbar_upper_bound(scenario, objective, q=result.q, p=result.p,
                                                            tol=args.bound_tol, time_limit_s=args.bound_time_limit)
        payload = certificate_payload(scenario, result.q, result.p, power, bound, time_limit_s=args.time_limit,
                                      bound_time_limit_s=None if args.no_bound else args.bound_time_limit)
        written = write_certificate(result.npz.parent, payload)
        for line in certificate_lines(payload):
            print(exits.safe_text(line))
        print(exits.safe_text(f"wrote {written}"), file=sys.stderr)
        if claim is None:
            return exits.OK
        gain = float((power.best_bps_hz - power.returned_bps_hz).max())
        if not gain > 0:
            print("tpc certify: the returned powers are the best found in every slot; --out not written",
                  file=sys.stderr)
            return exits.OK
        from tpc.model.settings import Settings
        from tpc.model.solution import Solution

        fixed = check(scenario, result.q, power.best_p_w)
        if not fixed.ok:  # the box [0, P_max] is all the power constraint; cannot fail, but never write unchecked
            raise InputError(f"certify: the corrected powers fail the checker ({fixed.failures()[0]})")
        try:
            settings = Settings(**(result.summary or {}).get("settings", {}))
        except (TPCError, TypeError):
            settings = Settings(**file_settings)
        scheme = str((result.summary or {}).get("scheme", "result")) + "+certify"
        sol = Solution(scenario=scenario, settings=settings, scheme=scheme, q=result.q, p=power.best_p_w,
                       check=fixed, stages={}, objective=objective)
        new_power = dataclasses.replace(power, returned_bps_hz=power.best_bps_hz)
        new_bound = None if bound is None else dataclasses.replace(bound, achieved_bps_hz=float(power.best_bps_hz.mean()))
        new_payload = certificate_payload(scenario, result.q, power.best_p_w, new_power, new_bound,
                                          time_limit_s=args.time_limit,
                                          bound_time_limit_s=None if args.no_bound else args.bound_time_limit)
        folder = write_result(args.out, sol, claim=claim,
                              extra={"certified_from": str(result.npz)},
                              files={CERTIFICATE_JSON: json.dumps(new_payload, indent=2, allow_nan=False) + "\n"})
        print(exits.safe_text(f"corrected powers: objective {power.returned_bps_hz.mean():.4f} -> "
                              f"{power.best_bps_hz.mean():.4f} bit/s/Hz (largest slot gain {gain:.4g}); checked "
                              f"feasible; wrote {folder}"))
        return exits.OK
    finally:
        if claim is not None:
            claim.release()


def _reading(result) -> tuple[Path, ...]:
    """The files a command reads of a result: its npz and the summary.json beside it."""
    from tpc.io.results import SUMMARY_JSON

    return (result.npz, result.npz.parent / SUMMARY_JSON)


def _cmd_export(args) -> int:
    from tpc.io.export import (csv_metadata_path, export_format, provenance, table_bytes, trajectory_table,
                            uav_table, write_table)
    from tpc.io.outputs import OutputFile, write_stdout
    from tpc.io.results import load_result
    from tpc.model.scenario import load_scenario

    fmt = export_format(args.out, args.format)
    if args.out is None and fmt == "parquet":
        raise InputError("export --format parquet: Parquet is binary; pass --out FILE.parquet")
    scenario = None if args.scenario is None else load_scenario(args.scenario)
    result = load_result(args.result, scenario)
    out = None if args.out is None else OutputFile(args.out, reading=_reading(result))  # checked before compute
    _warn("export", result.warnings)
    df = (uav_table if args.per_uav else trajectory_table)(result.scenario, result.q, result.p)
    if out is None:
        write_stdout(table_bytes(df, fmt))
        return 0
    written = write_table(df, args.out, fmt, reading=_reading(result),
                          metadata=provenance(result, "per-uav" if args.per_uav else "trajectory"))
    shape = "one per UAV" if args.per_uav else f"K = {result.scenario.K} UAVs x {result.scenario.N + 2} slots"
    side = f" and its metadata {csv_metadata_path(written)}" if fmt == "csv" and out.kind != "stream" else ""
    print(exits.safe_text(f"wrote {written}: {len(df)} rows ({shape}), {fmt}{side}"), file=sys.stderr)
    return 0


def _cmd_plot(args) -> int:
    from tpc.model.checker import check
    from tpc.io.outputs import OutputFile
    from tpc.viz.plots import animation_gif, image_format, result_figure
    from tpc.io.results import load_result
    from tpc.model.scenario import load_scenario

    if args.out is None and args.animate is None:
        raise InputError("plot: nothing to write; pass --out FIG.png, --animate RUN.gif or both")
    if args.out is not None:
        image_format(args.out)  # before anything is read or drawn
    if args.animate is not None and args.animate.suffix.lower() != ".gif":
        raise InputError(f"animation file '{args.animate}': must end in .gif (the animation is a GIF)")
    result = load_result(args.result, load_scenario(args.scenario))
    for path, what in ((args.out, "output file"), (args.animate, "animation file")):
        if path is not None:  # checked before drawing; written by result_figure / animation_gif
            OutputFile(path, what=what, reading=_reading(result))
    _warn("plot", result.warnings)
    summary = result.summary or {}
    sc = result.scenario
    m = summary.get("m") if summary.get("scheme") in ("pipeline", "seed") else None
    m = m if isinstance(m, int) and not isinstance(m, bool) and 1 <= m <= sc.N else None  # a slot, or unmarked
    sbar = check(sc, result.q, result.p).average_sum_rate_bps_hz
    title = args.title or f"{sc.name}: K = {sc.K}, N = {sc.N}, S-bar {sbar:.4f} bit/s/Hz"
    if args.out is not None:
        written = result_figure(sc, result.q, result.p, title, args.out, m=m, reading=_reading(result))
        print(exits.safe_text(f"wrote {written}"), file=sys.stderr)
    if args.animate is not None:
        written = animation_gif(sc, result.q, result.p, title, args.animate, m=m, reading=_reading(result))
        print(exits.safe_text(f"wrote {written}"), file=sys.stderr)
    return 0


def _cmd_sweep_report(args) -> int:
    from tpc.sweep.report import format_summary, write_report

    report = write_report(args.sweep_dir, args.out, args.reference)
    for line in format_summary(report.summary, report.reference).splitlines():
        print(exits.safe_text(line))
    print(exits.safe_text(f"wrote {len(report.files)} files from {report.rows} rows (reference {report.reference}): "
                          + ", ".join(str(f) for f in report.files)), file=sys.stderr)
    return 0


def _cmd_settings(args) -> int:
    from tpc.model.settings import PRESETS, preset, table_text, toml_text, toml_value

    if args.preset == "list":
        print("\n".join(PRESETS))
    elif args.preset is not None:
        values = preset(args.preset)
        print("\n".join(f"{k} = {toml_value(v)}" for k, v in values.items()) if values
              else f"# preset {args.preset}: every setting at its default")
    else:
        print(toml_text() if args.toml else table_text(), end="" if args.toml else "\n")
    return 0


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
    return {"solve": _cmd_solve, "compare": _cmd_compare, "check": _cmd_check, "certify": _cmd_certify, "export": _cmd_export,
            "plot": _cmd_plot, "settings": _cmd_settings, "sweep-report": _cmd_sweep_report}[args.command](args)

