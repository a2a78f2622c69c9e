"""The options of a solve that ``tpc solve`` and ``tpc compare`` share: the objective and the
settings, added to a subcommand's parser (:func:`solver_options`) and turned into the run's
:class:`~tpc.model.settings.Settings` (:func:`solver_settings`) and
:class:`~tpc.model.objective.Objective` (:func:`objective`), each error a line naming its option.
"""

from __future__ import annotations

import argparse

from tpc.core.errors import InputError, SettingsError, TPCError


def solver_options(s: argparse.ArgumentParser) -> None:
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


def solver_settings(args, file_settings):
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


def objective(args, file_objective, K: int):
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
        raise InputError(str(exc)) from None  # it names the field (objective.kind, objective.weights, ...)
    return obj
