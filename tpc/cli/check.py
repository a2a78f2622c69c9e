"""``tpc check`` (the exact checker's verdict on a result, and the certificate beside it) and
``tpc certify`` (writes that certificate; with ``--out`` the result with the best powers found).
"""

from __future__ import annotations

import sys

from tpc.cli.common import warn
from tpc.core import exits
from tpc.core.errors import InputError, TPCError


def cmd_check(args) -> int:
    from tpc.io.result_file import check_file
    from tpc.model.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    report = check_file(scenario, args.result, tol=args.tol)
    warn("check", report.warnings)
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
        warn("check", [exits.one_line(exc)])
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


def cmd_certify(args) -> int:
    import dataclasses
    import json

    from tpc.certify import (CERTIFICATE_JSON, certificate_lines, certificate_payload, certify_powers,
                             sbar_upper_bound, separable_weights, write_certificate)
    from tpc.model.checker import check
    from tpc.model.objective import Objective
    from tpc.io.output_claim import OutputClaim
    from tpc.io.result_folder import load_result, write_result
    from tpc.model.scenario import read_scenario_parts

    _positive("--tol", args.tol, allow_none=False)
    _positive("--time-limit", args.time_limit)
    _positive("--bound-tol", args.bound_tol, allow_none=False)
    _positive("--bound-time-limit", args.bound_time_limit, allow_none=False)
    scenario, file_settings, file_objective = read_scenario_parts(args.scenario)
    result = load_result(args.result, scenario)
    warn("certify", result.warnings)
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
