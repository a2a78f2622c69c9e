"""``tpc compare``: several registry schemes on one scenario, side by side (:func:`compare_table`);
with ``--out DIR`` each scheme's result folder ``DIR/SCHEME``.
"""

from __future__ import annotations

import sys
import time

from tpc.cli import options
from tpc.core import exits
from tpc.core.errors import InputError, SettingsError, TPCError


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


def cmd_compare(args) -> int:
    import contextlib

    from tpc.model.observe import Observer, ProgressPrinter
    from tpc.io.output_claim import OutputClaim
    from tpc.schemes.pipeline import solve
    from tpc.io.result_folder import write_result
    from tpc.model.scenario import load_scenario

    names = _compare_schemes(args.schemes)
    scenario = load_scenario(args.scenario)
    settings = options.solver_settings(args, scenario.settings)
    objective = options.objective(args, scenario.objective, scenario.K)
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
