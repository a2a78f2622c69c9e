"""The sweep file: its fields and rules, the scenarios and tasks it defines, their ids.

:func:`load_sweep` reads and validates a sweep file (``docs/scenario-and-sweep-files.md``) and
builds every scenario; :meth:`Sweep.tasks` lists its (scenario, scheme) tasks with their
:func:`task_id`. Every rule broken is one :class:`SweepError` line naming the field.
"""

from __future__ import annotations

import dataclasses
import importlib
import itertools
import json
import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from tpc.schemes import registry as schemes
from tpc.core.errors import ScenarioError, SettingsError, TPCError, did_you_mean
from tpc.model.scenario import FILE_PARTS, MAX_UAVS, Scenario, read_scenario_file
from tpc.model.settings import Settings, result_fields
from tpc.core.durable import cache_key, jsonable, read_toml_bounded


class SweepError(TPCError, ValueError):
    """A sweep file or option is malformed or breaks a rule (one line naming the field)."""

#: Schemes a sweep can run: every scheme of the registry (:data:`tpc.schemes.registry.REGISTRY`, read
#: when this module is imported; validation reads the live registry, :func:`tpc.schemes.registry.names`).
SCHEMES = schemes.names()
#: Schemes that start from the pipeline's solution of the same scenario (shared through the
#: pipeline cache of :mod:`tpc.sweep.tasks`).
DERIVED_SCHEMES = tuple(s.name for s in schemes.REGISTRY.values() if s.starts_from_pipeline)
#: Environment variable naming modules (comma-separated, importable in the client AND in the
#: task processes) that add schemes: each module has ``SCHEMES``, a dict scheme name ->
#: function(spec) -> result columns, run in the task process like a built-in scheme. The tests'
#: fault-injection schemes (``tests/sweep_faults.py``) come in this way.
SCHEME_MODULES_ENV = "TPC_SWEEP_SCHEME_MODULES"

DEFAULT_TIMEOUT_S = 3600.0
DEFAULT_START_SPACING_M = 30.0
MAX_TASKS = 200_000
MAX_DRAWS = 100_000

#: Tables of a sweep file, the fields of [sweep] and of [draw] (docs/scenario-and-sweep-files.md).
SWEEP_TABLES = ("sweep", "grid", "draw", "settings")
SWEEP_FIELDS = ("name", "base", "schemes", "objectives", "draws", "seed", "timeout_s")
#: The objectives a sweep may take as an axis (``[sweep] objectives``; model §10), each with unit
#: weights; a weighted objective needs per-UAV weights, which a sweep's drawn layouts do not have.
OBJECTIVE_KINDS = ("sum", "max-min", "proportional")
DRAW_FIELDS = ("bs_square_m", "start_spacing_m", "bs_center_m")
#: Grid keys: every scalar scenario field but the name and the opt-in flag, plus K.
GRID_FIELDS = tuple(f.name for f in dataclasses.fields(Scenario)
                    if f.name not in ("name", "allow_slot_above_bound", "uav_start_m", "bs_m", *FILE_PARTS)) + ("K",)
_INT_GRID = ("slots", "K")



# ---- the sweep file --------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Task:
    """One (scenario, scheme) task. ``meta`` holds the row's scenario columns."""

    task_id: str
    scheme: str
    draw: int
    grid: dict[str, Any]
    scenario: dict[str, Any]
    meta: dict[str, Any]
    objective: str = "sum"  # an objective kind (tpc.model.objective.KINDS; model §10), unit weights

    def label(self) -> str:
        grid = " ".join(f"{k}={_fmt(v)}" for k, v in self.grid.items())
        obj = "" if self.objective == "sum" else f" [{self.objective}]"
        return f"{self.scheme}{obj} draw {self.draw}" + (f" {grid}" if grid else "")


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A loaded, validated sweep file."""

    path: Path
    name: str
    base: Scenario
    schemes: tuple[str, ...]
    draws: int
    seed: int
    timeout_s: float
    grid: dict[str, list[Any]]
    draw: dict[str, Any] | None
    settings: Settings
    scenarios: tuple[tuple[int, dict[str, Any], Scenario], ...]  # (draw, grid point, scenario)
    objectives: tuple[str, ...] = ("sum",)  # the objective axis (model §10)

    def tasks(self) -> list[Task]:
        """Every (scenario, scheme, objective) task, scenario-major."""
        out, seen = [], set()
        for draw, point, sc in self.scenarios:
            scd = sc.to_dict()
            for scheme in self.schemes:
                for objective in self.objectives:
                    tid = task_id(self.name, sc, scheme, self.settings, objective)
                    if tid in seen:  # the same scenario reached twice (e.g. equal grid points)
                        continue
                    seen.add(tid)
                    out.append(Task(tid, scheme, draw, dict(point), scd,
                                    _scenario_columns(sc, self, draw, point), objective))
        return out


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _err(path: Path, field: str, value: Any, rule: str) -> SweepError:
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return SweepError(f"sweep file '{path}': field '{field}' = {text}: {rule}")


def one_line(text: Any) -> str:
    """``text`` (or an exception's message) on one line: runs of whitespace become one space."""
    return " ".join(str(text).split())


def defining_fields(obj: Any) -> dict[str, Any]:
    """The fields of a dataclass instance (a :class:`Scenario` or :class:`Settings`) that define
    it: every field without a default, and every field whose value differs from its declared
    default (as JSON values). A field added later with a default is therefore left out of the
    values that had it at its default, and of the ids made from them."""
    values = obj.to_dict()
    out = {}
    for f in dataclasses.fields(obj):
        if f.name not in values:  # a scenario's FILE_PARTS: how it is solved, not what it is
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            out[f.name] = values[f.name]
            continue
        if jsonable(values[f.name]) != jsonable(default):
            out[f.name] = values[f.name]
    return out


def task_id(sweep_name: str, scenario: Scenario, scheme: str, settings: Settings, objective: str = "sum") -> str:
    """Stable id of a task: 16 hex digits of :func:`tpc.core.durable.cache_key` over the sweep name, the
    scheme, the :func:`defining_fields` of the scenario and of the settings (without the settings
    that only choose where work runs, :data:`tpc.model.settings.WHERE_SETTINGS`: a worker count or a
    scheduler address changes no result), and the objective unless it is the sum. Adding a scenario field or a setting with a default leaves every existing id as it
    was, and so did the objective axis (a sum task keeps the id it had before the axis existed); the
    code that computes a row is not part of its id (a changed default is a code change, like any
    other; the pipeline cache is keyed by :func:`tpc.sweep.tasks.source_hash` as well)."""
    key = {"sweep": sweep_name, "scenario": defining_fields(scenario), "scheme": scheme,
           "settings": result_fields(defining_fields(settings))}
    if objective != "sum":
        key["objective"] = objective
    return cache_key(key, 16)


def extra_schemes() -> dict[str, Callable[[dict[str, Any]], dict[str, Any]]]:
    """Schemes added by the modules named in the environment variable :data:`SCHEME_MODULES_ENV`
    (empty when it is unset); :class:`SweepError` if a module cannot be imported or is malformed."""
    out: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {}
    for name in (n.strip() for n in os.environ.get(SCHEME_MODULES_ENV, "").split(",")):
        if not name:
            continue
        try:
            module = importlib.import_module(name)
        except Exception as exc:  # noqa: BLE001 - any import failure is one line
            raise SweepError(f"environment {SCHEME_MODULES_ENV}: module '{name}' cannot be imported "
                             f"({one_line(exc)})") from None
        plugged = getattr(module, "SCHEMES", None)
        if not isinstance(plugged, dict) or not all(isinstance(k, str) and callable(v) for k, v in plugged.items()):
            raise SweepError(f"environment {SCHEME_MODULES_ENV}: module '{name}' has no SCHEMES dict of "
                             "scheme name -> function(spec)")
        for scheme, fn in plugged.items():
            if scheme in schemes.REGISTRY:
                raise SweepError(f"environment {SCHEME_MODULES_ENV}: module '{name}' redefines the built-in "
                                 f"scheme '{scheme}'")
            out[scheme] = fn
    return out


def _number(path: Path, field: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _err(path, field, value, "must be a finite number")
    if positive and value <= 0:
        raise _err(path, field, value, "must be > 0")
    return float(value)


def _integer(path: Path, field: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise _err(path, field, value, f"must be an integer in [{lo}, {hi}]")
    return value


def start_grid_m(K: int, spacing_m: float, altitude_m: float) -> np.ndarray:
    """[K, 3] starts on a square grid: UAV k at ((k mod c) s, (k div c) s, altitude), c = ceil(sqrt K)."""
    cols = max(1, math.ceil(math.sqrt(K)))
    k = np.arange(K)
    return np.stack([(k % cols) * spacing_m, (k // cols) * spacing_m, np.full(K, altitude_m)], axis=1)


def draw_layout(seed: int, draw: int, K: int, draw_table: dict[str, Any], h_min_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(uav_start_m [K, 3], bs_m [K, 3]) of one Monte-Carlo draw (see the module docstring)."""
    starts = start_grid_m(K, draw_table["start_spacing_m"], h_min_m)
    centre = draw_table.get("bs_center_m")
    centre = starts[:, 0:2].mean(axis=0) if centre is None else np.asarray(centre, dtype=float)
    rng = np.random.default_rng(np.random.SeedSequence([seed, draw]))
    u = rng.random((K, 2))
    xy = centre[None, :] + (u - 0.5) * draw_table["bs_square_m"]
    return starts, np.concatenate([xy, np.zeros((K, 1))], axis=1)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; build and validate every scenario. Errors: one SweepError line."""
    path = Path(path)
    data = read_toml_bounded(path, "sweep file", SweepError)  # bounded; a byte-order mark is fine
    unknown = sorted(set(data) - set(SWEEP_TABLES))
    if unknown:
        raise _err(path, unknown[0], data[unknown[0]], _not_known("a sweep table", unknown[0], SWEEP_TABLES))
    for table in SWEEP_TABLES:
        if table in data and not isinstance(data[table], dict):
            raise _err(path, table, data[table], f"must be a table [{table}]")
    if "sweep" not in data:
        raise SweepError(f"sweep file '{path}': has no [sweep] table")
    sw = data["sweep"]
    for key in sw:
        if key not in SWEEP_FIELDS:
            raise _err(path, f"sweep.{key}", sw[key], _not_known("a sweep field", key, SWEEP_FIELDS))
    for key in ("name", "base", "schemes"):
        if key not in sw:
            raise SweepError(f"sweep file '{path}': field 'sweep.{key}' is missing; it is required")

    name = sw["name"]
    if not isinstance(name, str) or not name.strip() or "\n" in name or len(name) > 100:
        raise _err(path, "sweep.name", name, "must be a non-empty one-line string of at most 100 characters")
    if not isinstance(sw["base"], str) or not sw["base"]:
        raise _err(path, "sweep.base", sw["base"], "must be a path to a scenario file, relative to the sweep file")
    base_path = (path.parent / sw["base"])
    try:
        base, base_settings = read_scenario_file(base_path)
    except ScenarioError as exc:
        raise SweepError(f"sweep file '{path}': field 'sweep.base' = {sw['base']!r}: {exc}") from None
    base_raw = read_toml_bounded(base_path, "scenario file", SweepError).get("scenario", {})

    listed = sw["schemes"]
    known = schemes.names()
    allowed = known + tuple(extra_schemes())
    if not isinstance(listed, list) or not listed:
        raise _err(path, "sweep.schemes", listed, f"must be a non-empty list of scheme names ({', '.join(known)})")
    for s in listed:
        if s not in allowed:
            raise _err(path, "sweep.schemes", s, _not_known("a scheme", s, known, near=allowed))
        record = schemes.REGISTRY.get(s)
        if record is not None and not record.available:
            raise _err(path, "sweep.schemes", s, f"needs the optional extra '{record.extra}' ({record.extra_module} "
                       f"is not installed): pip install '.[{record.extra}]'")
    if len(set(listed)) != len(listed):
        raise _err(path, "sweep.schemes", listed, "lists a scheme twice")

    objectives = sw.get("objectives", ["sum"])
    if not isinstance(objectives, list) or not objectives or not all(isinstance(o, str) for o in objectives):
        raise _err(path, "sweep.objectives", objectives, f"must be a non-empty list of objective kinds "
                   f"({', '.join(OBJECTIVE_KINDS)})")
    for o in objectives:
        if o not in OBJECTIVE_KINDS:
            raise _err(path, "sweep.objectives", o, _not_known("an objective", o, OBJECTIVE_KINDS))
    if len(set(objectives)) != len(objectives):
        raise _err(path, "sweep.objectives", objectives, "lists an objective twice")

    draw_table = data.get("draw")
    draws = _integer(path, "sweep.draws", sw.get("draws", 1), 1, MAX_DRAWS)
    if draws > 1 and draw_table is None:
        raise _err(path, "sweep.draws", draws, "needs a [draw] table (without one every draw is the base layout)")
    seed = _integer(path, "sweep.seed", sw.get("seed", 0), 0, 2**63 - 1)
    timeout_s = _number(path, "sweep.timeout_s", sw.get("timeout_s", DEFAULT_TIMEOUT_S), positive=True)

    grid = _load_grid(path, data.get("grid", {}), draw_table is not None)
    if draw_table is not None:
        draw_table = _load_draw(path, draw_table, grid, base)
    settings = _load_settings(path, {**base_settings, **data.get("settings", {})})

    base_dict = base.to_dict()
    follow_bound = "slot_s" not in grid and (
        "slot_s" not in base_raw or math.isclose(base.slot_s, base.slot_bound_s, rel_tol=1e-9))
    keys = list(grid)
    points = [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]
    n_tasks = len(points) * draws * len(listed) * len(objectives)
    if n_tasks > MAX_TASKS:
        raise _err(path, "grid", {k: len(v) for k, v in grid.items()},
                   f"gives {n_tasks} tasks (draws x grid points x schemes x objectives); at most {MAX_TASKS}")
    scenarios = []
    for point in points:
        for d in range(draws):
            fields = dict(base_dict)
            fields.update({k: v for k, v in point.items() if k != "K"})
            if follow_bound:
                fields["slot_s"] = None
            if draw_table is not None:
                K = point.get("K", base.K)
                starts, bss = draw_layout(seed, d, K, draw_table, fields["h_min_m"])
                fields.update(uav_start_m=starts.tolist(), bs_m=bss.tolist(), name=f"{name}/draw-{d}")
            try:
                sc = Scenario(**fields)
            except ScenarioError as exc:
                where = ", ".join(f"{k}={_fmt(v)}" for k, v in point.items()) or "base"
                raise SweepError(f"sweep file '{path}': grid point ({where}), draw {d}: {exc}") from None
            scenarios.append((d, point, sc))
    return Sweep(path=path, name=name, base=base, schemes=tuple(listed), draws=draws, seed=seed,
                 timeout_s=timeout_s, grid=grid, draw=draw_table, settings=settings,
                 scenarios=tuple(scenarios), objectives=tuple(objectives))


def _load_grid(path: Path, table: dict[str, Any], has_draw: bool) -> dict[str, list[Any]]:
    grid: dict[str, list[Any]] = {}
    for key, values in table.items():
        field = f"grid.{key}"
        if key not in GRID_FIELDS:
            raise _err(path, field, values, _not_known("a grid field", key, GRID_FIELDS))
        if not isinstance(values, list) or not values:
            raise _err(path, field, values, "must be a non-empty list of values")
        out = []
        for v in values:
            if key in _INT_GRID:
                hi = MAX_UAVS if key == "K" else 100_000
                out.append(_integer(path, field, v, 1, hi))
            else:
                out.append(_number(path, field, v))
        if len(set(out)) != len(out):
            raise _err(path, field, values, "lists a value twice")
        grid[key] = out
    if "K" in grid and not has_draw:
        raise _err(path, "grid.K", grid["K"], "needs a [draw] table (K BSs and K starts are drawn)")
    return grid


def _not_known(what: str, name: Any, known, near=None) -> str:
    """The rule of an unknown name: ``is not a grid field; did you mean 'slots'? (known: ...)``."""
    return f"is not {what}{did_you_mean(name, known if near is None else near)} (known: {', '.join(known)})"


def _load_draw(path: Path, table: dict[str, Any], grid: dict[str, list[Any]], base: Scenario) -> dict[str, Any]:
    for key in table:
        if key not in DRAW_FIELDS:
            raise _err(path, f"draw.{key}", table[key], _not_known("a draw field", key, DRAW_FIELDS))
    if "bs_square_m" not in table:
        raise SweepError(f"sweep file '{path}': field 'draw.bs_square_m' is missing; it is required")
    out: dict[str, Any] = {
        "bs_square_m": _number(path, "draw.bs_square_m", table["bs_square_m"], positive=True),
        "start_spacing_m": _number(path, "draw.start_spacing_m",
                                   table.get("start_spacing_m", DEFAULT_START_SPACING_M), positive=True),
        "bs_center_m": None,
    }
    if "bs_center_m" in table:
        c = table["bs_center_m"]
        if not isinstance(c, list) or len(c) != 2:
            raise _err(path, "draw.bs_center_m", c, "must be [x, y] in metres")
        out["bs_center_m"] = [_number(path, "draw.bs_center_m", v) for v in c]
    d_min = max(grid.get("d_min_m", [base.d_min_m]))
    if out["start_spacing_m"] < d_min:
        raise _err(path, "draw.start_spacing_m", out["start_spacing_m"],
                   f"must be >= the largest d_min_m of the sweep ({d_min:g} m): starts must be d_min apart")
    return out


def _load_settings(path: Path, table: dict[str, Any]) -> Settings:
    names = [f.name for f in dataclasses.fields(Settings)]
    for key in table:
        if key not in names:
            raise _err(path, f"settings.{key}", table[key], _not_known("a setting", key, names))
    try:
        return Settings(**table)
    except SettingsError as exc:
        raise SweepError(f"sweep file '{path}': [settings]: {exc}") from None


def _scenario_columns(sc: Scenario, sweep: Sweep, draw: int, point: dict[str, Any]) -> dict[str, Any]:
    return {
        "sweep": sweep.name,
        "draw": draw,
        "layout": "drawn" if sweep.draw is not None else "base",
        "grid_json": json.dumps(point, sort_keys=True),
        "scenario_name": sc.name,
        "K": sc.K,
        "N": sc.N,
        "slot_s": sc.slot_s,
        "horizon_s": sc.horizon_s,
        **{f: getattr(sc, f) for f in ("p_max_w", "d_min_m", "h_min_m", "h_max_m", "v_level_mps",
                                       "v_ascend_mps", "v_descend_mps", "bandwidth_hz",
                                       "noise_psd_dbm_per_hz", "gain_1m_db")},
        "bs_m_json": json.dumps(sc.bs_m.tolist()),
        "uav_start_m_json": json.dumps(sc.uav_start_m.tolist()),
        "scenario_json": json.dumps(sc.to_dict(), sort_keys=True),
        "settings_json": json.dumps(sweep.settings.to_dict(), sort_keys=True),
        "timeout_s": sweep.timeout_s,
    }


__all__ = ["DEFAULT_START_SPACING_M", "DEFAULT_TIMEOUT_S", "DERIVED_SCHEMES", "DRAW_FIELDS", "GRID_FIELDS",
           "MAX_DRAWS", "MAX_TASKS", "OBJECTIVE_KINDS", "SCHEMES", "SCHEME_MODULES_ENV", "SWEEP_FIELDS", "SWEEP_TABLES", "Sweep",
           "SweepError", "Task", "defining_fields", "draw_layout", "extra_schemes", "load_sweep", "one_line",
           "start_grid_m", "task_id"]
