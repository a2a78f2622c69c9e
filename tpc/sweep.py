"""Sweeps at scale (issue 6): many (scenario, scheme) tasks on dask.distributed, one Parquet table.

    tpc sweep SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N] [--retry-failed]
    python -m tpc.sweep SWEEP.toml --out DIR ...            (the same, without the tpc CLI)

Sweep file (TOML)
-----------------
::

    [sweep]
    name = "monte-carlo-k4"                 # required; one line
    base = "../scenarios/seed-k4.toml"      # required; a scenario file, relative to this file
    schemes = ["pipeline", "full-horizon"]  # required; see SCHEMES
    draws = 100                             # optional, default 1; > 1 needs [draw]
    seed = 2024                             # optional, default 0 (integer >= 0)
    timeout_s = 900.0                       # optional, default 3600; per task, in its own process

    [grid]                                  # optional; the Cartesian product of these lists
    K = [2, 4]                              # number of UAV-BS pairs (needs [draw])
    p_max_w = [0.1, 1.0]                    # any scalar [scenario] field but name and
    slots = [161, 321]                      #   allow_slot_above_bound: slots, slot_s, d_min_m, ...

    [draw]                                  # optional: Monte-Carlo layouts instead of the base's
    bs_square_m = 800.0                     # required: BSs uniform in a square of this side (m),
    start_spacing_m = 30.0                  #   centred on the start grid; starts on a square grid
    # bs_center_m = [15.0, 15.0]            #   with this spacing (default 30 m) at altitude h_min

    [settings]                              # optional: tpc.settings.Settings(**table), over the
    sca_max_iter = 50                       #   base scenario file's own [settings], if it has one

Every field, its unit and rule: docs/scenario-and-sweep-files.md (a test keeps that page and this
parser in step). Every rule is checked at load, and a broken one is one :class:`SweepError` line naming the field
(``sweep.draws``, ``grid.p_max_w``, ``settings.sca_tol``, ...). Every scenario of the sweep is then
built with :class:`tpc.scenario.Scenario`, so each is validated before any task runs.

Layouts. Without ``[draw]`` every task uses the base scenario's starts and BSs (draw index 0,
``layout = "base"``). With ``[draw]``, draw ``d`` (0 <= d < draws) uses its own generator
``numpy.random.default_rng(numpy.random.SeedSequence([seed, d]))``: BS k is at
``centre + (u_k - 1/2) * bs_square_m`` with ``u_k`` uniform in [0, 1)^2 (z = 0), and UAV k starts at
``(k mod c, k div c) * start_spacing_m`` with c = ceil(sqrt(K)), at altitude h_min_m. The same draw
index gives the same layout at every grid point (paired comparisons across P_max, N, ...), and a
K-point's first BSs are drawn from the same stream for every K. The slot length follows the eq.
(6.2) bound of each grid point when the base scenario's ``slot_s`` is that bound (or omitted) and
the grid does not set ``slot_s``; otherwise the base's ``slot_s`` is kept.

Task ids. Each (scenario, scheme) task has the id ``sha256(json({sweep name, scenario dict,
scheme, settings dict}))[:16]``: stable across runs, machines and grid re-orderings.

Schemes (:data:`SCHEMES`)
-------------------------
``pipeline``
    :func:`tpc.pipeline.solve`, fly-hover-fly.
``joint``
    :func:`tpc.pipeline.solve` with the default scheme (:mod:`tpc.joint`): hover candidates judged
    end to end, per-slot power, refinement. Its own solve; set ``candidate_workers = 1`` in the
    sweep's [settings] so that each task uses one core (results do not depend on it).
``trajectory-only``, ``power-only``
    the ablations of :func:`tpc.pipeline.solve` (their own solve).
``full-horizon``
    :func:`tpc.pipeline.solve_full_horizon` from the pipeline's SCA start ``sol.start_q/start_p``
    (the seed's benchmark). Its wall time, solver time and iterations are those of the
    full-horizon SCA alone; the pipeline run that provides the start is not counted (it is in
    ``task_wall_time_s`` when it was computed in the task).
``initial``
    the layered initial trajectory at P_max, ``sol.initial_q/initial_p``, no optimisation. The
    layered path may violate the separation constraint; the row records the checker's verdict
    as it is (``status`` "ok" means the task ran, ``check_ok`` is the verdict). Times and
    iterations are those of the stages that produce it (hover, fewest_slots, init).
``orthogonal``
    round-robin TDMA along the PIPELINE'S OPTIMISED trajectory ``sol.q``: in decision slot n
    (1..N) only UAV k = n mod K transmits, at P_max, the others are silent, so the active link
    has no interference and the whole band. This isolates the multiple-access choice from the
    trajectory; it is not a TDMA-optimised trajectory (a TDMA-aware trajectory would fly closer to
    each BS), so it lower-bounds optimised TDMA. Times and iterations are the pipeline's.

The three pipeline-derived schemes (full-horizon, initial, orthogonal) reuse the pipeline solution
of the same scenario, settings and ``tpc`` source code (:func:`source_hash`) from
``DIR/.pipeline-cache/<key>.npz`` when a worker has
written it (``pipeline`` tasks are submitted with a higher priority, so they usually run first);
otherwise they compute it and cache it. The column ``pipeline_source`` says which ("cache" or
"computed"). A pipeline that raised a deliberate ``TPCError`` is cached as that error, so its
derived tasks fail with the same message instead of solving it again. The cache is best-effort:
an unreadable or foreign entry is ignored, and every derived trajectory is checked anew.

Execution
---------
By default an embedded ``LocalCluster(n_workers=N (2), threads_per_worker=1, processes=True)``;
``--scheduler ADDRESS`` connects a ``Client(ADDRESS)`` to an existing cluster and leaves it as it
was (only the client is closed). The workers must import this same ``tpc``. Inside the worker,
each task runs in its own fresh Python process (``subprocess``, spec in on stdin, result out as
JSON; about 1.5 s of interpreter start and imports per task) and is killed when it exceeds
``timeout_s`` (counted from that process's start), so a hung solver cannot block a worker; the
row is then ``status = "timeout"``, ``error = "timeout after X s"``. On Linux the task process
also dies with its worker (``PR_SET_PDEATHSIG``). Any ``TPCError`` or unexpected
exception inside a task, a child that dies (signal, ``os._exit``) and a dask-level failure
(e.g. a killed worker) become ``status = "failed"`` rows with a one-line error; the sweep goes on.
Progress (done/total, failures, timeouts, ETA) is printed as tasks finish
(``distributed.as_completed``). A task whose client went away (the sweep was killed) still runs
on an external cluster until it finishes or times out; its result is simply not recorded.

Results
-------
``DIR/results.parquet``: one row per task (columns: :data:`COLUMNS`), rewritten after EVERY
finished task by writing the whole table to a temporary file in DIR, fsync, and ``os.replace``
onto ``results.parquet`` (then fsync of DIR). Readers therefore see either the old or the new
table, never a torn one, and a sweep killed at any instant loses no finished row. Rerunning the
same command resumes: tasks whose id already has a row are skipped (``--retry-failed`` reruns the
failed and timed-out ones and replaces their rows). Rows of other sweeps in the same DIR are kept.
A lock (``flock`` on ``DIR/.lock``, released by the kernel even on SIGKILL) refuses a second
concurrent sweep on the same DIR.

Exit codes of :func:`run` (:mod:`tpc.exits`): 0 every task of the sweep has an "ok" row; 1 the
sweep completed but some rows are "failed" or "timeout" (they are in the table); 2 bad input
(sweep file, scenario, settings, output folder, --workers beyond 4 per core, a scheduler address
that is malformed, unreachable, silent for 10 s or not dask); 5 every row is "ok" but some are
degraded (``outcome`` column: a solver stage failed on the way); 70 an unexpected error; 130
interrupted (finished rows are kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import hashlib
import itertools
import json
import math
import os
import signal
import socket
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from tpc.errors import ScenarioError, SettingsError, TPCError
from tpc.exits import DEGRADED, OK, VIOLATION, run_guarded, safe_text
from tpc.outputs import fsync_dir
from tpc.scenario import _SCALAR_FIELDS, MAX_UAVS, Scenario, read_scenario_file, read_toml_bounded
from tpc.settings import Settings


class SweepError(TPCError, ValueError):
    """A sweep file or option is malformed or breaks a rule (one line naming the field)."""


#: Schemes a sweep can run (see the module docstring).
SCHEMES = ("pipeline", "full-horizon", "initial", "trajectory-only", "power-only", "orthogonal", "joint")
#: Test-only schemes, accepted only when the environment has ``TPC_SWEEP_TEST_SCHEMES=1`` (in the
#: client AND on the workers): ``_test-raise`` raises an unexpected RuntimeError inside the task,
#: ``_test-tpcerror`` a deliberate SolverError, ``_test-hang`` sleeps forever (times out),
#: ``_test-exit`` ends its process with os._exit(3) (a dead task process), ``_test-wait`` waits
#: until the file named by ``TPC_SWEEP_TEST_GATE`` exists and then succeeds with no numbers.
TEST_SCHEMES = ("_test-raise", "_test-tpcerror", "_test-hang", "_test-exit", "_test-wait")
TEST_SCHEMES_ENV = "TPC_SWEEP_TEST_SCHEMES"
#: Schemes that need the pipeline's solution of the same scenario.
_DERIVED = ("full-horizon", "initial", "orthogonal")

RESULTS_FILE = "results.parquet"
CACHE_DIR = ".pipeline-cache"
LOCK_FILE = ".lock"
DEFAULT_TIMEOUT_S = 3600.0
DEFAULT_START_SPACING_M = 30.0
MAX_TASKS = 200_000
MAX_DRAWS = 100_000

#: Tables of a sweep file, the fields of [sweep] and of [draw] (docs/scenario-and-sweep-files.md).
SWEEP_TABLES = ("sweep", "grid", "draw", "settings")
SWEEP_FIELDS = ("name", "base", "schemes", "draws", "seed", "timeout_s")
DRAW_FIELDS = ("bs_square_m", "start_spacing_m", "bs_center_m")
#: Grid keys: every scalar scenario field but the name and the opt-in flag, plus K.
GRID_FIELDS = tuple(k for k in _SCALAR_FIELDS if k not in ("name", "allow_slot_above_bound")) + ("K",)
_INT_GRID = ("slots", "K")

#: (column, pyarrow type name) of the results table, in order.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("task_id", "string"),        # 16 hex digits, see the module docstring
    ("sweep", "string"),          # [sweep] name
    ("draw", "int64"),            # draw index (0 for the base layout)
    ("layout", "string"),         # "drawn" or "base"
    ("grid_json", "string"),      # this task's [grid] values, JSON object
    ("scheme", "string"),
    ("status", "string"),         # "ok", "failed" or "timeout"
    ("error", "string"),          # one line; null when ok
    ("scenario_name", "string"),
    ("K", "int64"),
    ("N", "int64"),
    ("slot_s", "float64"),
    ("horizon_s", "float64"),
    ("p_max_w", "float64"),
    ("d_min_m", "float64"),
    ("h_min_m", "float64"),
    ("h_max_m", "float64"),
    ("v_level_mps", "float64"),
    ("v_ascend_mps", "float64"),
    ("v_descend_mps", "float64"),
    ("bandwidth_hz", "float64"),
    ("noise_psd_dbm_per_hz", "float64"),
    ("gain_1m_db", "float64"),
    ("bs_m_json", "string"),      # [[x, y, z], ...] metres, JSON
    ("uav_start_m_json", "string"),
    ("scenario_json", "string"),  # Scenario.to_dict(), JSON: Scenario(**json.loads(...)) rebuilds it
    ("settings_json", "string"),  # Settings.to_dict(), JSON
    ("sbar_bps_hz", "float64"),   # S-bar: average sum rate over the N slots, bit/s/Hz
    ("check_ok", "bool"),         # the exact checker's verdict on the scheme's trajectory
    ("worst_violation", "float64"),  # checker's worst relative violation (<= 0: satisfied)
    ("min_separation_m", "float64"),
    ("wall_time_s", "float64"),   # the scheme's own compute time (see SCHEMES in the docstring)
    ("solver_time_s", "float64"),  # Clarabel time within it
    ("iterations", "int64"),      # convex subproblems solved within it
    ("task_wall_time_s", "float64"),  # the whole task process, prerequisites included
    ("stages_json", "string"),    # {stage: {outcome, iterations, wall_time_s, solver_time_s}}
    ("outcome", "string"),        # solving schemes: "ok" or "degraded" (a stage's solver failed; tpc.outcome)
    ("m", "int64"),               # flying slots of the pipeline (pipeline-based schemes)
    ("m_L", "int64"),
    ("pipeline_source", "string"),  # derived schemes: "cache" or "computed"
    ("timeout_s", "float64"),
    ("worker", "string"),         # host:pid of the worker that ran it
    ("finished_at", "string"),    # UTC, ISO 8601
    ("git_commit", "string"),     # of the client's tpc tree
)
COLUMN_NAMES = tuple(c for c, _ in COLUMNS)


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

    def label(self) -> str:
        grid = " ".join(f"{k}={_fmt(v)}" for k, v in self.grid.items())
        return f"{self.scheme} draw {self.draw}" + (f" {grid}" if grid else "")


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

    def tasks(self) -> list[Task]:
        """Every (scenario, scheme) task, scenario-major."""
        settings = self.settings.to_dict()
        out, seen = [], set()
        for draw, point, sc in self.scenarios:
            scd = sc.to_dict()
            for scheme in self.schemes:
                tid = task_id(self.name, scd, scheme, settings)
                if tid in seen:  # the same scenario reached twice (e.g. equal grid points)
                    continue
                seen.add(tid)
                out.append(Task(tid, scheme, draw, dict(point), scd,
                                _scenario_columns(sc, self, draw, point)))
        return out


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _err(path: Path, field: str, value: Any, rule: str) -> SweepError:
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return SweepError(f"sweep file '{path}': field '{field}' = {text}: {rule}")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def task_id(sweep_name: str, scenario: dict[str, Any], scheme: str, settings: dict[str, Any]) -> str:
    """Stable id of a task: a hash of the sweep name, scenario dict, scheme and settings."""
    blob = json.dumps({"sweep": sweep_name, "scenario": scenario, "scheme": scheme, "settings": settings},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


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
        raise _err(path, unknown[0], data[unknown[0]], f"is not a sweep table (known: {', '.join(SWEEP_TABLES)})")
    for table in SWEEP_TABLES:
        if table in data and not isinstance(data[table], dict):
            raise _err(path, table, data[table], f"must be a table [{table}]")
    if "sweep" not in data:
        raise SweepError(f"sweep file '{path}': has no [sweep] table")
    sw = data["sweep"]
    for key in sw:
        if key not in SWEEP_FIELDS:
            raise _err(path, f"sweep.{key}", sw[key], f"is not a sweep field (known: {', '.join(SWEEP_FIELDS)})")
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

    schemes = sw["schemes"]
    allowed = SCHEMES + (TEST_SCHEMES if os.environ.get(TEST_SCHEMES_ENV) == "1" else ())
    if not isinstance(schemes, list) or not schemes:
        raise _err(path, "sweep.schemes", schemes, f"must be a non-empty list of scheme names ({', '.join(SCHEMES)})")
    for s in schemes:
        if s not in allowed:
            raise _err(path, "sweep.schemes", s, f"is not a scheme (known: {', '.join(SCHEMES)})")
    if len(set(schemes)) != len(schemes):
        raise _err(path, "sweep.schemes", schemes, "lists a scheme twice")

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
    n_tasks = len(points) * draws * len(schemes)
    if n_tasks > MAX_TASKS:
        raise _err(path, "grid", {k: len(v) for k, v in grid.items()},
                   f"gives {n_tasks} tasks (draws x grid points x schemes); at most {MAX_TASKS}")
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
    return Sweep(path=path, name=name, base=base, schemes=tuple(schemes), draws=draws, seed=seed,
                 timeout_s=timeout_s, grid=grid, draw=draw_table, settings=settings,
                 scenarios=tuple(scenarios))


def _load_grid(path: Path, table: dict[str, Any], has_draw: bool) -> dict[str, list[Any]]:
    grid: dict[str, list[Any]] = {}
    for key, values in table.items():
        field = f"grid.{key}"
        if key not in GRID_FIELDS:
            raise _err(path, field, values, f"is not a grid field (known: {', '.join(GRID_FIELDS)})")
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


def _load_draw(path: Path, table: dict[str, Any], grid: dict[str, list[Any]], base: Scenario) -> dict[str, Any]:
    for key in table:
        if key not in DRAW_FIELDS:
            raise _err(path, f"draw.{key}", table[key], f"is not a draw field (known: {', '.join(DRAW_FIELDS)})")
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
            raise _err(path, f"settings.{key}", table[key], f"is not a setting (known: {', '.join(names)})")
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


# ---- inside a task (the child process) ---------------------------------------------------------------


def error_line(exc: BaseException) -> str:
    """One line for a failed task: the TPCError message, or type, message and where it was raised."""
    msg = _one_line(str(exc)) or "(no message)"
    if isinstance(exc, TPCError):
        return f"{type(exc).__name__}: {msg}"
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno} in {tb[-1].name})" if tb else ""
    return f"{type(exc).__name__}: {msg}{where}"


def _stage_summary(stages: dict[str, Any], names: Iterable[str] | None = None) -> dict[str, dict[str, Any]]:
    out = {}
    for name, st in stages.items():
        if names is not None and name not in names:
            continue
        d = st.to_dict()
        out[name] = {"outcome": d["outcome"], "iterations": int(d["iterations"]),
                     "wall_time_s": float(d["wall_time_s"]), "solver_time_s": float(d["solver_time_s"])}
    return out


def _totals(stages: dict[str, dict[str, Any]]) -> dict[str, Any]:
    return {"wall_time_s": float(sum(s["wall_time_s"] for s in stages.values())),
            "solver_time_s": float(sum(s["solver_time_s"] for s in stages.values())),
            "iterations": int(sum(s["iterations"] for s in stages.values()))}


def _check_columns(report) -> dict[str, Any]:
    return {"sbar_bps_hz": float(report.average_sum_rate_bps_hz), "check_ok": bool(report.ok),
            "worst_violation": float(report.worst_violation),
            "min_separation_m": float(report.min_separation_m) if math.isfinite(report.min_separation_m) else None}


def _solve_columns(sol, wall_s: float) -> dict[str, Any]:
    stages = _stage_summary(sol.stages)
    out = {**_check_columns(sol.check), **_totals(stages), "wall_time_s": wall_s,
           "stages_json": json.dumps(stages, sort_keys=True), "outcome": sol.outcome.outcome}
    out["m"], out["m_L"] = sol.m, sol.m_l
    return out


def source_hash() -> str:
    """SHA-256 (16 hex digits) over the solver's sources and this module: a cached pipeline
    solution is reused only by the same code (:func:`tpc.results.solver_source_hash`)."""
    from tpc.results import solver_source_hash

    return solver_source_hash(("sweep.py",))[:16]


def _cache_key(spec: dict[str, Any]) -> str:
    return task_id(spec.get("source_hash") or "", spec["scenario"], "pipeline", spec["settings"])


@dataclasses.dataclass
class PipelineRecord:
    """What the derived schemes need of a pipeline solution (cached as one .npz)."""

    q: np.ndarray
    p: np.ndarray
    start_q: np.ndarray
    start_p: np.ndarray
    initial_q: np.ndarray
    initial_p: np.ndarray
    info: dict[str, Any]  # stages (summary), wall_time_s, m, m_L, key

    @classmethod
    def of(cls, sol, wall_s: float, key: str) -> "PipelineRecord":
        stages = _stage_summary(sol.stages)
        info = {"key": key, "stages": stages, "wall_time_s": wall_s, "m": sol.m,
                "m_L": sol.m_l}
        return cls(sol.q, sol.p, sol.start_q, sol.start_p, sol.initial_q, sol.initial_p, info)


def _cache_path(cache_dir: str | None, key: str) -> Path | None:
    return None if not cache_dir else Path(cache_dir) / f"{key}.npz"


def _cache_load(cache_dir: str | None, key: str) -> PipelineRecord | str | None:
    """The cached record, the cached error line (str), or None (absent, unreadable, foreign)."""
    path = _cache_path(cache_dir, key)
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            info = json.loads(str(z["info"]))
            if info.get("key") != key:
                return None
            if "error" in info:
                return str(info["error"])
            arrays = {k: z[k] for k in ("q", "p", "start_q", "start_p", "initial_q", "initial_p")}
    except Exception:  # noqa: BLE001 - best-effort cache: anything unreadable is a miss
        return None
    return PipelineRecord(info=info, **arrays)


def _cache_store(cache_dir: str | None, key: str, record: PipelineRecord | None, error: str | None = None) -> None:
    path = _cache_path(cache_dir, key)
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        info = {"key": key, "error": error} if record is None else record.info
        arrays = {"info": np.array(json.dumps(info))}
        if record is not None:
            arrays.update(q=record.q, p=record.p, start_q=record.start_q, start_p=record.start_p,
                          initial_q=record.initial_q, initial_p=record.initial_p)
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except OSError:
        pass  # best-effort


def _pipeline_record(sc: Scenario, settings: Settings, spec: dict[str, Any]) -> tuple[PipelineRecord, str]:
    """The pipeline solution for a derived scheme: from the cache, or computed (and cached)."""
    key = _cache_key(spec)
    hit = _cache_load(spec.get("cache_dir"), key)
    if isinstance(hit, str):
        raise PipelinePrerequisiteError(f"the pipeline failed on this scenario (cached): {hit}")
    if hit is not None:
        return hit, "cache"
    from tpc.pipeline import solve

    t0 = time.perf_counter()
    try:
        sol = solve(sc, settings, scheme="pipeline", fallback=False)
    except TPCError as exc:
        _cache_store(spec.get("cache_dir"), key, None, error_line(exc))
        raise
    rec = PipelineRecord.of(sol, time.perf_counter() - t0, key)
    _cache_store(spec.get("cache_dir"), key, rec)
    return rec, "computed"


class PipelinePrerequisiteError(TPCError):
    """The pipeline solution a derived scheme needs failed earlier (its error line is cached)."""


def tdma_power(scenario: Scenario) -> np.ndarray:
    """[K, N+2] round-robin TDMA power: in decision slot n (1..N) only UAV n mod K transmits, at
    P_max; slots 0 and N+1 (not decisions) are 0."""
    K, N = scenario.K, scenario.N
    p = np.zeros((K, N + 2))
    n = np.arange(1, N + 1)
    p[n % K, n] = scenario.p_max_w
    return p


def execute(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one task in THIS process and return its result columns (raises on failure)."""
    scheme = spec["scheme"]
    if scheme in TEST_SCHEMES:
        if os.environ.get(TEST_SCHEMES_ENV) != "1":
            raise SweepError(f"scheme '{scheme}' is test-only (set {TEST_SCHEMES_ENV}=1 on the workers)")
        if scheme == "_test-raise":
            raise RuntimeError("injected failure (test scheme _test-raise)")
        if scheme == "_test-tpcerror":
            from tpc.errors import SolverError
            raise SolverError("injected solver failure (test scheme _test-tpcerror)")
        if scheme == "_test-hang":
            while True:
                time.sleep(1.0)
        if scheme == "_test-wait":
            gate = Path(os.environ.get("TPC_SWEEP_TEST_GATE", "/nonexistent/gate"))
            while not gate.exists():
                time.sleep(0.1)
            return {}
        os._exit(3)
    from tpc.checker import check  # numpy only; tpc.pipeline (CVXPY, ~1 s) only when solving

    sc = Scenario(**spec["scenario"])
    settings = Settings(**spec["settings"])
    if scheme in ("pipeline", "trajectory-only", "power-only", "joint"):
        from tpc.pipeline import solve

        key = _cache_key(spec)
        t0 = time.perf_counter()
        try:
            sol = solve(sc, settings, scheme=scheme, fallback=False)
        except TPCError as exc:
            if scheme == "pipeline":
                _cache_store(spec.get("cache_dir"), key, None, error_line(exc))
            raise
        wall = time.perf_counter() - t0
        if scheme == "pipeline":
            _cache_store(spec.get("cache_dir"), key, PipelineRecord.of(sol, wall, key))
        return _solve_columns(sol, wall)
    if scheme not in _DERIVED:
        raise SweepError(f"unknown scheme '{scheme}' (known: {', '.join(SCHEMES)})")
    rec, source = _pipeline_record(sc, settings, spec)
    out: dict[str, Any] = {"pipeline_source": source, "m": rec.info.get("m"), "m_L": rec.info.get("m_L")}
    if scheme == "full-horizon":
        from tpc.pipeline import solve_full_horizon

        t0 = time.perf_counter()
        fh = solve_full_horizon(sc, rec.start_q, rec.start_p, settings)
        wall = time.perf_counter() - t0
        out.update(_solve_columns(fh, wall))
        out["m"], out["m_L"] = rec.info.get("m"), rec.info.get("m_L")
        return out
    if scheme == "initial":
        stages = {k: v for k, v in rec.info["stages"].items() if k in ("hover", "fewest_slots", "init")}
        report = check(sc, rec.initial_q, rec.initial_p, tol=settings.check_tol)
    else:  # orthogonal
        stages = dict(rec.info["stages"])
        p = tdma_power(sc)
        report = check(sc, rec.q, p, tol=settings.check_tol)
        stages["tdma"] = {"outcome": "round-robin k = n mod K at P_max on the pipeline trajectory",
                          "iterations": 0, "wall_time_s": 0.0, "solver_time_s": 0.0}
    out.update(_check_columns(report), **_totals(stages), stages_json=json.dumps(stages, sort_keys=True))
    if scheme == "orthogonal":
        out["wall_time_s"] = float(rec.info["wall_time_s"])
    return out


def _set_pdeathsig() -> None:
    """Linux: die with SIGKILL when the parent (the dask worker) goes, so no orphan solves on."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except Exception:  # noqa: BLE001 - not Linux: the timeout still applies
        pass


def _child_main() -> None:
    """Entry point of a task process: the spec as JSON on stdin, the result as JSON on the
    original stdout; anything a library prints goes to stderr instead."""
    _set_pdeathsig()
    parent = os.environ.get(_PARENT_ENV)
    if parent and parent.isdigit() and os.getppid() != int(parent):
        os._exit(1)  # the worker died before the death signal was armed: do not run as an orphan
    t0 = time.perf_counter()
    result_fd = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    try:
        spec = json.loads(sys.stdin.buffer.read().decode("utf-8"))
        out = {"status": "ok", "error": None, **execute(spec)}
    except BaseException as exc:  # noqa: BLE001 - every failure becomes a row
        out = {"status": "failed", "error": error_line(exc)}
    out["task_wall_time_s"] = time.perf_counter() - t0
    with os.fdopen(result_fd, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(out))


#: How a worker starts a task process (a fresh interpreter, so nothing of the worker's state,
#: threads or __main__ leaks in, and it can be killed as a whole).
_CHILD_CODE = "import tpc.sweep as s; s._child_main()"


#: The worker's PID, given to its task process, which checks it after arming PR_SET_PDEATHSIG.
_PARENT_ENV = "TPC_SWEEP_PARENT_PID"


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env[_PARENT_ENV] = str(os.getpid())
    root = str(Path(__file__).resolve().parents[1])  # the folder holding this tpc package
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")  # one core per task, as dask's nanny sets for its workers
    return env


def _tail(data: bytes, limit: int = 300) -> str:
    lines = [ln for ln in data.decode("utf-8", "replace").splitlines() if ln.strip()]
    text = _one_line(lines[-1]) if lines else ""
    return text[-limit:]


def run_isolated(spec: dict[str, Any], timeout_s: float) -> dict[str, Any]:
    """Run :func:`execute` in a fresh Python process, killed after ``timeout_s`` (counted from its
    start, interpreter start-up included); always returns result columns with ``status`` and
    ``error``."""
    import subprocess

    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", _CHILD_CODE], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_child_env())
    try:
        stdout, stderr = proc.communicate(json.dumps(spec).encode("utf-8"), timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return {"status": "timeout", "error": f"timeout after {timeout_s:g} s",
                "task_wall_time_s": time.perf_counter() - t0}
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    try:
        out = json.loads(stdout.decode("utf-8"))
        if not isinstance(out, dict):
            raise ValueError("not an object")
    except ValueError:
        code = proc.returncode
        how = (f"was killed by signal {signal.Signals(-code).name}" if code is not None and code < 0
               else f"exited with code {code}")
        tail = _tail(stderr)
        out = {"status": "failed",
               "error": f"task process {how} before reporting a result" + (f" (stderr: {tail})" if tail else ""),
               "task_wall_time_s": time.perf_counter() - t0}
    return out


def run_task(spec: dict[str, Any]) -> dict[str, Any]:
    """The dask task: result columns of one (scenario, scheme), never raising."""
    try:
        out = run_isolated(spec, float(spec["timeout_s"]))
    except Exception as exc:  # noqa: BLE001 - e.g. the task process could not be started
        out = {"status": "failed", "error": f"task could not run: {error_line(exc)}"}
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


def _worker_probe() -> str:
    """Run on each worker before a sweep: proves the worker imports this tpc."""
    return f"{socket.gethostname()}:{os.getpid()}"


# ---- the results table --------------------------------------------------------------------------------


def _schema():
    import pyarrow as pa

    types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}
    return pa.schema([(name, types[t]) for name, t in COLUMNS])


def read_table(out_dir: str | Path):
    """``DIR/results.parquet`` as a pandas DataFrame (empty with the columns if there is none).

    The file is read into memory with one open() and parsed from there: pyarrow opens a path
    more than once (footer, then pages), and a running sweep's os.replace between two opens
    gave a torn read ("Couldn't deserialize thrift") although each file is whole."""
    import io

    import pandas as pd

    path = Path(out_dir) / RESULTS_FILE
    if not path.is_file():
        return pd.DataFrame({c: pd.Series(dtype=object) for c in COLUMN_NAMES})
    return pd.read_parquet(io.BytesIO(path.read_bytes()))


class ResultTable:
    """The Parquet table of one output folder: locked, read at open, rewritten atomically per row."""

    def __init__(self, out_dir: str | Path):
        import fcntl

        import pyarrow.parquet as pq

        self.dir = Path(out_dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise SweepError(f"output folder '{self.dir}': exists and is not a folder")
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            self._lock = open(self.dir / LOCK_FILE, "a+")
        except OSError as exc:
            raise SweepError(f"output folder '{self.dir}': cannot be created or written ({exc.strerror or exc})") from None
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise SweepError(f"output folder '{self.dir}': another sweep is writing to it (lock {LOCK_FILE})") from None
        for stale in self.dir.glob(f".{RESULTS_FILE}.*.tmp"):  # left by a killed sweep
            stale.unlink(missing_ok=True)
        self.path = self.dir / RESULTS_FILE
        self.rows: list[dict[str, Any]] = []
        if self.path.is_file():
            try:
                rows = pq.read_table(self.path).to_pylist()
            except Exception as exc:  # noqa: BLE001 - never overwrite a table we cannot read
                self.close()
                raise SweepError(f"results table '{self.path}': cannot be read ({_one_line(exc)}); "
                                 "move it away to start afresh") from None
            self.rows = [{c: r.get(c) for c in COLUMN_NAMES} for r in rows]
        self._index = {r["task_id"]: i for i, r in enumerate(self.rows)}

    def row(self, tid: str) -> dict[str, Any] | None:
        i = self._index.get(tid)
        return None if i is None else self.rows[i]

    def put(self, row: dict[str, Any]) -> None:
        """Add (or replace, same task id) one row and rewrite the table atomically."""
        row = {c: row.get(c) for c in COLUMN_NAMES}
        i = self._index.get(row["task_id"])
        if i is None:
            self._index[row["task_id"]] = len(self.rows)
            self.rows.append(row)
        else:
            self.rows[i] = row
        self._write()

    def _write(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(self.rows, schema=_schema())
        tmp = self.dir / f".{RESULTS_FILE}.{os.getpid()}.tmp"
        try:
            pq.write_table(table, tmp)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        fsync_dir(self.dir)

    def close(self) -> None:
        if not self._lock.closed:
            self._lock.close()  # releases the flock

    def __enter__(self) -> "ResultTable":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---- the driver ------------------------------------------------------------------------------------------


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _spec(task: Task, sweep: Sweep, cache_dir: Path, sweep_source: str) -> dict[str, Any]:
    return {"task_id": task.task_id, "scheme": task.scheme, "scenario": task.scenario,
            "settings": sweep.settings.to_dict(), "timeout_s": sweep.timeout_s,
            "cache_dir": str(cache_dir.resolve()), "source_hash": sweep_source}


def _row(task: Task, result: dict[str, Any], commit: str | None) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(COLUMN_NAMES)
    row.update(task_id=task.task_id, scheme=task.scheme, **task.meta, finished_at=_now(), git_commit=commit)
    row.update({k: v for k, v in result.items() if k in row})
    if row.get("status") not in ("ok", "failed", "timeout"):
        row["status"] = "failed"
    if row["status"] == "ok":
        row["error"] = None
    return row


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


#: Seconds to reach a scheduler and hear its handshake before the sweep gives up.
CONNECT_TIMEOUT_S = 10.0
#: --workers is capped at this many per CPU core (each worker also runs one task process).
MAX_WORKERS_PER_CORE = 4


def max_workers() -> int:
    """The largest --workers accepted on this machine."""
    return MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)


def probe_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Check that ``address`` is a dask scheduler before handing it to distributed, whose client
    waits forever on a listener that never answers and allocates whatever an HTTP server's first
    bytes read as a frame length. For tcp://: connect, then read the scheduler's first frame
    header (dask speaks first, a little-endian uint64 byte count); tls://: connect only.
    :class:`SweepError` (one line) if it is malformed, unreachable, silent or not dask."""
    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address)
        host, port = parse_host_port(loc) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as exc:
        raise SweepError(f"option '--scheduler' = {address!r}: not a scheduler address like "
                         f"tcp://HOST:PORT ({_one_line(str(exc))})") from None
    if scheme not in ("tcp", "tls"):
        return
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            if scheme == "tls":
                return
            sock.settimeout(timeout_s)
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise SweepError(f"scheduler '{address}': closed the connection without a dask handshake")
                head += chunk
    except socket.timeout:
        raise SweepError(f"scheduler '{address}': no dask handshake within {timeout_s:g} s "
                         "(is it a dask scheduler?)") from None
    except OSError as exc:
        raise SweepError(f"scheduler '{address}': cannot connect ({exc.strerror or exc})") from None
    n = int.from_bytes(head, "little")
    if not 0 < n < 64 * 2**20:
        raise SweepError(f"scheduler '{address}': does not speak the dask protocol (first bytes {head!r})")


def _connect(scheduler: str | None, workers: int, say=None):
    """(client, cluster or None, description)."""
    import distributed

    if scheduler:
        if say is not None:
            say(f"connecting to the scheduler at {scheduler} (timeout {CONNECT_TIMEOUT_S:g} s) ...")
        probe_scheduler(scheduler)
        try:
            client = distributed.Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S:g}s")
        except (OSError, TimeoutError, ValueError, TypeError, MemoryError) as exc:
            raise SweepError(f"scheduler '{scheduler}': cannot connect ({_one_line(str(exc))})") from None
        return client, None, f"the cluster at {scheduler}"
    # preload: each worker process dies with this driver, even on SIGKILL (tpc.sweep_preload);
    # its task processes die with it in turn (_set_pdeathsig)
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, preload=["tpc.sweep_preload"])
    client = distributed.Client(cluster)
    return client, cluster, f"an embedded LocalCluster ({workers} workers x 1 thread)"


def run_sweep(sweep_path: str | Path, out_dir: str | Path, *, scheduler: str | None = None, workers: int = 2,
              retry_failed: bool = False, stream=None) -> int:
    """Run (or resume) a sweep; returns the exit code (see the module docstring)."""
    from tpc.results import git_commit

    stream = stream or sys.stdout

    def say(text: str) -> None:
        print(safe_text(text), file=stream, flush=True)

    if not 1 <= workers <= max_workers():
        raise SweepError(f"option '--workers' = {workers}: must lie in [1, {max_workers()}] "
                         f"({MAX_WORKERS_PER_CORE} per CPU core on this machine)")
    sweep = load_sweep(sweep_path)
    tasks = sweep.tasks()
    with ResultTable(out_dir) as table:
        todo = [t for t in tasks if table.row(t.task_id) is None
                or (retry_failed and table.row(t.task_id)["status"] != "ok")]
        skipped = len(tasks) - len(todo)
        say(f"sweep '{sweep.name}': {len(tasks)} tasks ({len(sweep.scenarios)} scenarios x "
            f"{len(sweep.schemes)} schemes), {skipped} already in {table.path}, {len(todo)} to run")
        if todo:
            _execute(sweep, todo, table, scheduler, workers, len(tasks), skipped, git_commit(), say)
        statuses = [table.row(t.task_id)["status"] for t in tasks]
        degraded = sum(1 for t in tasks if table.row(t.task_id).get("outcome") == "degraded")
    n_ok, n_fail, n_to = statuses.count("ok"), statuses.count("failed"), statuses.count("timeout")
    say(f"sweep '{sweep.name}': {len(tasks)}/{len(tasks)} rows in {Path(out_dir) / RESULTS_FILE}: "
        f"{n_ok} ok, {n_fail} failed, {n_to} timeout" + (f", {degraded} degraded (a solver stage failed)" if degraded else ""))
    if n_ok != len(tasks):
        return VIOLATION
    return DEGRADED if degraded else OK


def _execute(sweep: Sweep, todo: list[Task], table: ResultTable, scheduler: str | None, workers: int,
             total: int, skipped: int, commit: str | None, say) -> None:
    import distributed

    client, cluster, where = _connect(scheduler, workers, say)
    try:
        try:
            probes = client.run(_worker_probe)
        except Exception as exc:  # noqa: BLE001
            raise SweepError(f"workers of {where} cannot run tpc.sweep ({_one_line(exc)})") from None
        if not probes:
            client.wait_for_workers(1, timeout=60)
            probes = client.run(_worker_probe)
        say(f"running on {where}: {len(probes)} worker(s)")
        cache_dir = table.dir / CACHE_DIR
        code = source_hash()
        by_key: dict[str, Task] = {}
        futures = []
        # The pipeline tasks first (submission order and priority), the schemes derived from the
        # pipeline's solution last, so that these usually find it in the cache.
        rank = {"pipeline": 0, **{s: 2 for s in _DERIVED}}
        for task in sorted(todo, key=lambda t: rank.get(t.scheme, 1)):
            key = f"tpc-sweep-{task.scheme}-{task.task_id}"
            fut = client.submit(run_task, _spec(task, sweep, cache_dir, code), key=key, pure=False,
                                priority=2 - rank.get(task.scheme, 1))
            by_key[fut.key] = task
            futures.append(fut)
        t0 = time.perf_counter()
        done, counts = 0, {"failed": 0, "timeout": 0}
        for fut in distributed.as_completed(futures):
            task = by_key[fut.key]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: still a row
                result = {"status": "failed", "error": f"dask: {error_line(exc)}"}
            fut.release()
            row = _row(task, result, commit)
            table.put(row)
            done += 1
            if row["status"] in counts:
                counts[row["status"]] += 1
            elapsed = time.perf_counter() - t0
            eta = elapsed / done * (len(todo) - done)
            if row["status"] == "ok" and row["sbar_bps_hz"] is None:
                what = "no numbers (test scheme)"
            elif row["status"] == "ok":
                what = (f"S-bar {row['sbar_bps_hz']:.4f} bit/s/Hz, checker "
                        f"{'ok' if row['check_ok'] else 'VIOLATED'}, {row['wall_time_s']:.1f} s"
                        + (", DEGRADED (a solver stage failed)" if row.get("outcome") == "degraded" else ""))
            else:
                what = row["error"]
            say(f"[{skipped + done}/{total}] {row['status']:<7} {task.label()}: {what} | "
                f"{counts['failed']} failed, {counts['timeout']} timeout | elapsed {_duration(elapsed)}, "
                f"ETA {_duration(eta)}")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---- command line -----------------------------------------------------------------------------------------

EPILOG = """\
examples:
  tpc sweep replication/sweeps/smoke.toml --out results/sweep-smoke
  tpc sweep replication/sweeps/monte-carlo-k4.toml --out results/sweep --workers 2
  tpc sweep my.toml --out runs/s --scheduler tcp://127.0.0.1:8786

results: DIR/results.parquet, one row per (scenario, scheme), rewritten atomically after every
finished task; rerunning the same command skips the tasks that have a row.
exit codes: 0 all tasks ok, 1 some tasks failed or timed out (recorded as rows), 2 bad input,
            5 all tasks ok but some degraded (a solver stage failed), 70 unexpected error,
            130 interrupted
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse subparsers object; returns its parser."""
    p = subparsers.add_parser("sweep", help="run a sweep of scenarios x schemes on dask, results in Parquet",
                              description="Run (or resume) a sweep file on dask.distributed; one Parquet "
                              "row per (scenario, scheme) task.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_arguments(p)
    return p


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", type=Path, help="sweep TOML file ([sweep], [grid], [draw], [settings])")
    p.add_argument("--out", type=Path, required=True, help="output folder (results.parquet)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="connect to an existing dask scheduler (e.g. tcp://127.0.0.1:8786) instead of "
                   "starting a LocalCluster; the cluster is left as it was")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the embedded LocalCluster (default 2)")
    p.add_argument("--retry-failed", action="store_true",
                   help="also rerun tasks whose row is 'failed' or 'timeout' (their rows are replaced)")
    p.add_argument("--debug", action="store_true",
                   help="on an unexpected error (exit 70) also print its traceback")


class _Terminated(BaseException):
    pass


def _on_sigterm(signum, frame):  # pragma: no cover - exercised by hand
    raise _Terminated()


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand from parsed arguments; returns the exit code (tpc.exits):
    TPCErrors are one line (exit 2), Ctrl-C / SIGTERM give 130 with every finished row kept, an
    unexpected error is one line and exit 70 (its traceback with --debug)."""
    if args.scheduler and args.workers is not None:
        print("tpc sweep: error: --workers applies to the embedded LocalCluster only, not with --scheduler",
              file=sys.stderr)
        return 2
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return run_guarded(
            lambda: run_sweep(args.sweep, args.out, scheduler=args.scheduler,
                              workers=2 if args.workers is None else args.workers, retry_failed=args.retry_failed),
            prog="tpc sweep", debug=getattr(args, "debug", False), interrupts=(KeyboardInterrupt, _Terminated),
            interrupted_text="interrupted; finished rows are kept, rerun the same command to resume")
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    """``python -m tpc.sweep SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N]``."""
    ap = argparse.ArgumentParser(prog="python -m tpc.sweep", description=__doc__.splitlines()[0],
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_arguments(ap)
    return run(ap.parse_args(argv))


__all__ = ["SweepError", "SCHEMES", "COLUMNS", "Sweep", "Task", "load_sweep", "task_id", "draw_layout",
           "start_grid_m", "tdma_power", "execute", "run_isolated", "run_task", "ResultTable", "read_table",
           "run_sweep", "add_parser", "run", "main"]


if __name__ == "__main__":
    # Run the functions of the importable module ``tpc.sweep`` (not of ``__main__``), so that what
    # dask ships to the workers is a reference to tpc.sweep.run_task.
    from tpc.sweep import main as _main

    sys.exit(_main())
