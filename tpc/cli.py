"""The ``tpc`` command line.

Exit codes: 0 success (``check``: feasible); 1 ``check``: a constraint is violated; 2 bad input
(scenario, settings, result file, existing output folder); 3 the scenario is infeasible for the
method; 4 a solver stage failed; 130 interrupted (nothing half-written is left behind).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from tpc.errors import (CheckFailedError, InfeasibleScenarioError, InputError, OutputExistsError,
                        ScenarioError, SettingsError, SolverError, TPCError)

EPILOG = """\
examples:
  tpc solve replication/scenarios/seed-k4.toml --out results/seed-k4
  tpc solve my.toml --out runs/a --overwrite --quiet
  tpc solve my.toml --out runs/a --record runs/a.rrd && rerun runs/a.rrd
  tpc check replication/scenarios/seed-k4.toml results/seed-k4/result.npz
  tpc sweep replication/sweeps/smoke.toml --out results/sweep-smoke
  tpc sweep replication/sweeps/monte-carlo-k4.toml --out results/sweep --scheduler tcp://127.0.0.1:8786

exit codes: 0 ok, 1 check found a violation, 2 bad input, 3 infeasible scenario,
            4 solver failure, 130 interrupted
"""


class _Terminated(BaseException):
    """Raised from the SIGTERM handler so cleanup code runs as for Ctrl-C."""


def _on_sigterm(signum, frame):  # pragma: no cover - exercised by a subprocess test
    raise _Terminated()


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="tpc",
        description="Joint trajectory and power control for multi-UAV interference channels "
        "(fly-hover-fly SCA, after Shen et al., IEEE TSP 2020).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    s = sub.add_parser("solve", help="solve a scenario and write a result folder",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="example:\n  tpc solve replication/scenarios/seed-k4.toml --out results/seed-k4")
    s.add_argument("scenario", type=Path, help="scenario TOML file ([scenario] table)")
    s.add_argument("--out", type=Path, required=True, help="result folder to create")
    s.add_argument("--overwrite", action="store_true", help="replace the result folder if it exists")
    s.add_argument("--quiet", action="store_true", help="no per-iteration progress")
    s.add_argument("--benchmark", action="store_true",
                   help="also run the full-horizon SCA benchmark and record it in summary.json")
    s.add_argument("--scheme", default="joint", choices=("joint", "pipeline", "seed", "trajectory-only", "power-only"),
                   help="joint (default, the best method: hover candidates judged end to end, per-slot power, "
                        "refinement); pipeline or seed (the seed report's three-step method); "
                        "trajectory-only / power-only (ablations)")
    s.add_argument("--max-iter", type=int, default=None, help="cap on flight-phase SCA iterations")
    s.add_argument("--tol", type=float, default=None, help="relative-change stopping tolerance of the SCA")
    s.add_argument("--record", type=Path, default=None, metavar="FILE.rrd",
                   help="also write a Rerun recording of every SCA iteration and the final trajectory "
                        "(open it with: rerun FILE.rrd); kept, finalised, if the solve fails")
    c = sub.add_parser("check", help="check a result.npz against a scenario's exact constraints",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="example:\n  tpc check replication/scenarios/seed-k4.toml results/seed-k4/result.npz")
    c.add_argument("scenario", type=Path)
    c.add_argument("result", type=Path, help="npz file with arrays q [3, K, N+2] (m) and p [K, N+2] (W)")
    c.add_argument("--tol", type=float, default=1e-6, help="relative tolerance (default 1e-6)")
    from tpc import sweep  # argparse only; dask is imported when a sweep runs

    sweep.add_parser(sub)
    return ap


def _cmd_solve(args) -> int:
    from tpc.observe import Observer, ProgressPrinter
    from tpc.pipeline import solve, solve_full_horizon
    from tpc.results import write_result
    from tpc.scenario import load_scenario
    from tpc.settings import Settings

    scenario = load_scenario(args.scenario)
    changes = {}
    if args.max_iter is not None:
        changes["sca_max_iter"] = args.max_iter
    if args.tol is not None:
        changes["sca_tol"] = args.tol
    settings = Settings(**changes)
    if args.out.exists() and not args.overwrite:
        raise OutputExistsError(f"output folder '{args.out}' exists; pass --overwrite to replace it")
    if args.record is not None and args.record.exists() and not args.overwrite:
        raise OutputExistsError(f"recording '{args.record}' exists; pass --overwrite to replace it")
    observer = Observer() if args.quiet else ProgressPrinter()
    recorder = None
    if args.record is not None:
        from tpc.observe import Fanout
        from tpc.recording import RerunRecorder

        recorder = RerunRecorder(scenario, args.record)
        observer = Fanout(observer, recorder)
    t0 = time.perf_counter()
    try:
        sol = solve(scenario, settings, observer, scheme=args.scheme)
        if recorder is not None:
            recorder.record_final(sol.q, sol.p, scenario.slot_s)
        extra = {}
        if args.benchmark:
            bench = solve_full_horizon(scenario, sol.start_q, sol.start_p, settings, observer)
            extra["benchmark"] = {
                "scheme": "full-horizon",
                "average_sum_rate_bps_hz": bench.average_sum_rate_bps_hz,
                "stages": {k: v.to_dict() for k, v in bench.stages.items()},
            }
    finally:
        if recorder is not None:
            recorder.close()
    folder = write_result(args.out, sol, overwrite=args.overwrite, extra=extra)
    print(f"{scenario.name} [{sol.scheme}]: m_L = {sol.extra['m_L']}, m = {sol.extra['m']}, "
          f"S-bar initial {sol.extra['initial_average_sum_rate_bps_hz']:.4f} -> final "
          f"{sol.average_sum_rate_bps_hz:.4f} bit/s/Hz, checked feasible, "
          f"{time.perf_counter() - t0:.1f} s; wrote {folder}/result.npz and summary.json"
          + ("" if recorder is None else f" and the recording {args.record}"))
    return 0


def _cmd_check(args) -> int:
    from tpc.checker import check_file
    from tpc.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    report = check_file(scenario, args.result, tol=args.tol)
    print(report.format_table())
    if report.ok:
        print(f"feasible: every constraint within {args.tol:g} (relative)")
        return 0
    for line in report.failures():
        print(f"VIOLATED: {line}")
    return 1


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        if args.command == "solve":
            return _cmd_solve(args)
        if args.command == "sweep":
            from tpc import sweep

            return sweep.run(args)
        return _cmd_check(args)
    except (ScenarioError, SettingsError, InputError, OutputExistsError) as exc:
        print(f"tpc: error: {exc}", file=sys.stderr)
        return 2
    except InfeasibleScenarioError as exc:
        print(f"tpc: infeasible: {exc}", file=sys.stderr)
        return 3
    except (SolverError, CheckFailedError, TPCError) as exc:
        print(f"tpc: solver failure: {exc}", file=sys.stderr)
        return 4
    except (KeyboardInterrupt, _Terminated):
        print("tpc: interrupted; no partial result was written", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
