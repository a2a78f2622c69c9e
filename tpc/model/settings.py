"""Solver settings: one keyword-only, frozen, validated dataclass with documented defaults.

Every field is described once, in :data:`SPECS` (:mod:`tpc.model.setting_specs`: type, allowed
range, unit, meaning). That table checks values at construction (like Clarabel's settings: a value out of range raises
:class:`~tpc.core.errors.SettingsError` naming the setting), writes the ``Attributes`` section of the
:class:`Settings` docstring, and is what ``tpc settings`` prints. The defaults are the dataclass's.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
import types
from collections.abc import Mapping
from typing import Any

from tpc.core.errors import SettingsError, did_you_mean
from tpc.model.setting_specs import SPECS


#: Settings that existed once and were removed, with what to do instead: a file that still sets
#: one gets this in its error (a removed setting is not silently ignored).
REMOVED: dict[str, str] = {
    "segments_min_k": 'flight_mode "auto" now picks the parallel mode from K >= parallel_min_k (issue 16, '
                      'BENCHMARKS.md); for the segment method set flight_mode = "segments"; delete the line',
    "run_benchmark": "it never did anything (nothing read it); the full-horizon benchmark runs with "
                     "`tpc solve --benchmark` or tpc.schemes.pipeline.solve_full_horizon; delete the line",
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Settings:
    """Tolerances, iteration caps and numerical scaling for every stage.

    Construct with keywords (``Settings(sca_max_iter=50)``), change with :meth:`replace`; a value
    outside its range raises :class:`~tpc.core.errors.SettingsError` naming the field. In a scenario or
    sweep file the same names go in a ``[settings]`` table; on the command line,
    ``tpc solve ... --set NAME=VALUE``; ``tpc settings`` lists them all.
    """

    sca_tol: float = 1e-4
    sca_max_iter: int = 200
    hover_tol: float = 1e-6
    hover_max_iter: int = 100
    fpp_max_iter: int = 30
    fpp_slack_tol_m2: float = 1e-6
    fpp_stall_tol: float = 1e-3
    fpp_working_set_min_k: int = 32
    margin: float = 1e-7
    check_tol: float = 1e-6
    length_scale_m: float = 100.0
    solver_tol: float = 1e-8
    solver_tol_early: float = 0.0
    solver_reuse: bool = False
    solver_max_iter: int = 200
    backend: str = "clarabel"
    extrapolate: bool = True
    power_polish_steps: int = 50
    power_polish_below: float = 1e-2
    hover_on_off_starts: bool = True
    hover_candidates: int = 0
    candidate_workers: int = 0
    candidate_prune: float = math.inf
    detour_rounds: int = 2
    joint_refine: bool = True
    objective_whole_max_slots: int = 161
    objective_tdma_start: bool = True
    objective_met_start: bool = True
    objective_penalty_start: float = 20.0
    objective_jump: float = 0.02
    objective_patience: int = 3
    objective_workers: int = 0
    objective_group_steps: bool = False
    flight_mode: str = "auto"
    segment_slots: int = 20
    parallel_min_k: int = 16
    segment_schedule: str = "red-black"
    segment_workers: int = 0
    segment_scheduler: str = ""
    segment_skip_quiet: bool = True
    prune_pairs: bool = True
    uav_groups: int = 0
    parallel_workers: int = 0
    parallel_switch: float = 0.0
    parallel_fast_solve: bool = True
    parallel_group_step: str = "linearised"
    parallel_working_set: bool = True
    parallel_scheduler: str = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            SPECS[f.name].check(f.name, getattr(self, f.name))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> "Settings":
        return dataclasses.replace(self, **changes)


#: Settings that only choose where work runs (worker processes, dask schedulers), never what is
#: computed: results are bit-identical for every value, so they are left out of result cache keys
#: and sweep task ids (:func:`result_fields`).
WHERE_SETTINGS = ("candidate_workers", "segment_workers", "parallel_workers", "segment_scheduler",
                  "parallel_scheduler", "objective_workers")
#: Settings added with a default that is not the behaviour of the code before them: setting ->
#: (the value that behaves as that code did, the objectives it acts on). A sweep row older than the
#: setting ran at that value (:func:`tpc.sweep.driver.stale_settings`), where the setting acts: its
#: objective one of these and its scheme one that runs the objective stage.
FORMER_DEFAULTS: dict[str, tuple[Any, tuple[str, ...]]] = {"objective_jump": (0.0, ("max-min",))}
#: hover_candidates = 0 (auto): this many candidates below parallel_min_k UAVs, and from it on
#: :data:`AUTO_HOVER_CANDIDATES_LARGE`.
AUTO_HOVER_CANDIDATES_SMALL = 3
AUTO_HOVER_CANDIDATES_LARGE = 1


def hover_candidates_for(settings: "Settings", K: int) -> int:
    """How many hover candidates scheme joint carries for ``K`` UAVs: ``hover_candidates``, or
    for 0 (auto) :data:`AUTO_HOVER_CANDIDATES_SMALL` below ``parallel_min_k`` UAVs and
    :data:`AUTO_HOVER_CANDIDATES_LARGE` from it on (where flight_mode "auto" is the parallel mode:
    the default then equals the ``swarm`` preset on a 2-core machine)."""
    if settings.hover_candidates:
        return settings.hover_candidates
    return AUTO_HOVER_CANDIDATES_SMALL if K < settings.parallel_min_k else AUTO_HOVER_CANDIDATES_LARGE


def result_fields(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` (a settings dict, :meth:`Settings.to_dict`, or part of one) without the
    :data:`WHERE_SETTINGS`: what a result cache key or a sweep task id hashes, so that a change of
    worker count or scheduler alone finds the same result."""
    return {k: v for k, v in values.items() if k not in WHERE_SETTINGS}


def settings_for(file_settings: Settings | None, overrides: dict[str, Any] | None = None) -> Settings:
    """The settings of a solve that is given no :class:`Settings` of its own: the scenario file's
    ``[settings]`` table (:attr:`tpc.model.scenario.Scenario.settings`; the defaults when None) with
    ``overrides`` (setting name -> value: ``tpc solve``'s ``--set``, ``--max-iter`` and ``--tol``)
    on top. :func:`tpc.schemes.pipeline.solve` and ``tpc solve`` both come through here, so a file's
    settings reach the library and the command line alike. A bad override raises
    :class:`~tpc.core.errors.SettingsError` naming the setting."""
    base = Settings() if file_settings is None else file_settings
    return base.replace(**overrides) if overrides else base


def defaults() -> dict[str, Any]:
    """Field name -> default value, in field order."""
    return {f.name: f.default for f in dataclasses.fields(Settings)}


def toml_value(value: Any) -> str:
    """A setting's value as TOML writes it (``true``, ``"clarabel"``, ``1e-06``, ``inf``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if value == math.inf:
        return "inf"
    return repr(value)


def _attributes_doc() -> str:
    lines = ["", "    Attributes (default, allowed range, unit; from :data:`SPECS`):"]
    for name, default in defaults().items():
        spec = SPECS[name]
        head = f"{name}: {toml_value(default)}, {spec.range_text()}" + (f", {spec.unit}" if spec.unit else "")
        lines += textwrap.wrap(f"{head}. {spec.help}", width=96, initial_indent=" " * 8,
                               subsequent_indent=" " * 12)
    return "\n".join(lines) + "\n"


if Settings.__doc__ is not None:  # None under python -OO
    Settings.__doc__ += _attributes_doc()


#: Named sets of settings: ``tpc solve --preset NAME``, ``preset = "NAME"`` in a ``[settings]``
#: table, :func:`preset` in the library; ``tpc settings --preset NAME`` prints one. A preset is
#: exactly its listed settings on top of the defaults (a file's or ``--set``'s own values win).
#: ``seed``: the seed's algorithm without this package's additions (what ``--scheme seed`` forces
#: onto the pipeline: :data:`tpc.schemes.pipeline.SEED_EXACT` is this dict); ``swarm``: the large-swarm
#: settings of the README's "Performance" (the parallel flight mode with one hover candidate, its
#: groups on 2 worker processes; BENCHMARKS.md's K = 32 and 64 rows).
PRESETS: dict[str, Mapping[str, Any]] = {name: types.MappingProxyType(values) for name, values in {
    "default": {},
    "seed": {"hover_on_off_starts": False, "power_polish_steps": 0, "extrapolate": False, "flight_mode": "whole"},
    "swarm": {"flight_mode": "parallel", "hover_candidates": 1, "parallel_workers": 2},
}.items()}


def preset(name: Any) -> dict[str, Any]:
    """The settings of preset ``name`` (a copy; :data:`PRESETS`); an unknown name raises
    :class:`SettingsError` listing the known ones."""
    if not isinstance(name, str) or name not in PRESETS:
        raise SettingsError(f"preset {name!r} is not a preset (known: {', '.join(PRESETS)}; "
                            "see `tpc settings --preset NAME`)")
    return dict(PRESETS[name])


def settings_from_table(table: Any) -> Settings:
    """:class:`Settings` from a ``[settings]`` table (a scenario's or a sweep's): unknown names and
    bad values raise :class:`SettingsError` naming the setting. ``preset = "NAME"`` starts from
    that preset (:data:`PRESETS`); the table's other names win over it."""
    if not isinstance(table, dict):
        raise SettingsError(f"[settings] = {table!r}: must be a table of NAME = VALUE")
    table = dict(table)
    base = preset(table.pop("preset")) if "preset" in table else {}
    for key in table:
        if key in REMOVED:
            raise SettingsError(f"setting '{key}' was removed: {REMOVED[key]}")
        if key not in SPECS:
            raise SettingsError(f"setting '{key}' is not a setting{did_you_mean(key, SPECS)} (known: "
                                f"{', '.join(SPECS)}; see `tpc settings`)")
    return Settings(**{**base, **table})


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"NAME=VALUE"`` -> (name, value parsed to the setting's type; range not checked yet)."""
    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise SettingsError(f"'{text}' is not NAME=VALUE (e.g. sca_max_iter=50)")
    if name in REMOVED:
        raise SettingsError(f"setting '{name}' was removed: {REMOVED[name]}")
    if name not in SPECS:
        raise SettingsError(f"'{name}' is not a setting{did_you_mean(name, SPECS)} (known: {', '.join(SPECS)}; "
                            "see `tpc settings`)")
    return name, SPECS[name].parse(name, raw.strip())


def toml_text() -> str:
    """A ``[settings]`` table with every setting at its default, each line commented out and
    annotated with its range and unit (``tpc settings --toml``): paste it under a scenario and
    uncomment what you change."""
    lines = ["[settings]  # every line is the default; uncomment and edit (see `tpc settings`)"]
    for name, default in defaults().items():
        spec = SPECS[name]
        lines.append(f"# {name} = {toml_value(default)}".ljust(40)
                     + f"# {spec.range_text()}" + (f", {spec.unit}" if spec.unit else ""))
    return "\n".join(lines) + "\n"


def table_text(width: int = 100) -> str:
    """Every setting with its default, range, unit and meaning (what ``tpc settings`` prints)."""
    rows = [(name, toml_value(default), SPECS[name].range_text(), SPECS[name].unit or "-")
            for name, default in defaults().items()]
    heads = ("setting", "default", "range", "unit")
    cols = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads)]
    fmt = "  ".join(f"{{:<{c}}}" for c in cols)
    out = [fmt.format(*heads), fmt.format(*("-" * c for c in cols))]
    for row in rows:
        out.append(fmt.format(*row).rstrip())
        out += textwrap.wrap(SPECS[row[0]].help, width=width, initial_indent="    ", subsequent_indent="    ")
    return "\n".join(out)
