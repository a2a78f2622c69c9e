"""``tpc solve``: one scheme on one scenario, written as a result folder claimed before any compute
(and a Rerun recording with ``--record``).
"""

from __future__ import annotations

import sys
import time

from tpc.cli import options
from tpc.core import exits
from tpc.core.errors import InputError


def cmd_solve(args) -> int:
    from tpc.schemes import registry as schemes
    from tpc.io.output_claim import OutputClaim
    from tpc.model.scenario import load_scenario

    try:
        schemes.get(args.scheme).require_available()  # before anything is read or claimed
    except InputError as exc:
        raise InputError(f"option '--scheme {args.scheme}': {exc}") from None
    scenario = load_scenario(args.scenario)  # with its file's [settings] and [objective]
    settings = options.solver_settings(args, scenario.settings)
    args.objective_value = options.objective(args, scenario.objective, scenario.K)
    # claimed (exclusively) and checked writable before any compute; released at the end
    with OutputClaim(args.out, overwrite=args.overwrite, record=args.record,
                     overwrite_record=args.overwrite or args.overwrite_record) as claim:
        return _solve_into(args, scenario, settings, claim)


def _solve_into(args, scenario, settings, claim) -> int:
    from tpc.model.observe import HEARTBEAT_S, Observer, ProgressPrinter
    from tpc.core.run_outcome import assess
    from tpc.schemes.pipeline import solve, solve_full_horizon
    from tpc.io.result_folder import write_result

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
