"""One task inside its task process: the schemes, and the pipeline cache the derived ones share.

:func:`execute` runs one (scenario, scheme) spec in THIS process and returns the row's result
columns. The schemes ``full-horizon``, ``initial``, ``orthogonal`` and ``ipopt`` need the pipeline's
solution of the same scenario and settings: it is read from, or written to, the cache folder
``DIR/.pipeline-cache/<key>.npz`` (:func:`pipeline_cache_key`, over the scenario, the settings and
:func:`source_hash`), written with :func:`tpc.core.durable.write_atomic`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import traceback
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from tpc.schemes import registry as schemes
from tpc.schemes.baselines import tdma_power
from tpc.core.errors import TPCError
from tpc.model.objective import Objective
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings, result_fields
from tpc.core.durable import cache_key, write_atomic
from tpc.sweep.spec import SCHEME_MODULES_ENV, SweepError, extra_schemes, one_line

#: The pipeline cache's folder inside a sweep's output folder.
CACHE_DIR = ".pipeline-cache"
#: The schemes :func:`execute` computes from a cached pipeline solution (the registry's others run whole).
_FROM_CACHE = ("full-horizon", "initial", "orthogonal", "ipopt")


def error_line(exc: BaseException) -> str:
    """One line for a failed task: the TPCError message, or type, message and where it was raised."""
    msg = one_line(str(exc)) or "(no message)"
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


def _check_columns(report, objective: str = "sum") -> dict[str, Any]:
    from tpc.model.checker import evaluate_objective
    from tpc.model.objective import Objective

    ev = evaluate_objective(report, Objective(objective))
    return {"sbar_bps_hz": float(report.average_sum_rate_bps_hz), "check_ok": bool(report.ok),
            "worst_violation": float(report.worst_violation),
            "min_separation_m": float(report.min_separation_m) if math.isfinite(report.min_separation_m) else None,
            "objective_value": float(ev.value) if math.isfinite(ev.value) else None,
            "min_rate_bps_hz": float(ev.average_rates_bps_hz.min()), "silent_uavs": len(ev.silent_uavs)}


def _solve_columns(sol, wall_s: float) -> dict[str, Any]:
    stages = _stage_summary(sol.stages)
    out = {**_check_columns(sol.check, sol.objective.kind), **_totals(stages), "wall_time_s": wall_s,
           "stages_json": json.dumps(stages, sort_keys=True), "outcome": sol.outcome.outcome}
    out["m"], out["m_L"] = sol.m, sol.m_l
    return out


def source_hash() -> str:
    """SHA-256 (16 hex digits) over the solver's sources and this package: a cached pipeline
    solution is reused only by the same code (:func:`tpc.io.result_folder.solver_source_hash`)."""
    from tpc.io.result_folder import solver_source_hash

    return solver_source_hash(("sweep",))[:16]


def pipeline_cache_key(spec: dict[str, Any]) -> str:
    """The pipeline cache's key of a task spec: its scenario and settings (every field but the
    :data:`tpc.model.settings.WHERE_SETTINGS`, which change no result) and the source hash the driver
    computed (:func:`tpc.core.durable.cache_key`, 16 hex digits)."""
    return cache_key({"source": spec.get("source_hash") or "", "scenario": spec["scenario"], "scheme": "pipeline",
                      "settings": result_fields(spec["settings"])}, 16)


@dataclasses.dataclass(frozen=True)
class PipelineInfo:
    """What a cached pipeline solution records besides its arrays (stored as JSON in its .npz)."""

    key: str  # the cache key (pipeline_cache_key)
    stages: dict[str, Any]  # the stage summary (summary.json's stages)
    wall_time_s: float
    m: int | None
    m_L: int | None
    outcome: str | None  # ok / degraded / fallback

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "PipelineInfo":
        """The record of a cache file's JSON (KeyError: not a record of this form)."""
        return cls(key=data["key"], stages=data["stages"], wall_time_s=data["wall_time_s"], m=data.get("m"),
                   m_L=data.get("m_L"), outcome=data.get("outcome"))


@dataclasses.dataclass
class PipelineRecord:
    """What the derived schemes need of a pipeline solution (cached as one .npz)."""

    q: np.ndarray
    p: np.ndarray
    start_q: np.ndarray
    start_p: np.ndarray
    initial_q: np.ndarray
    initial_p: np.ndarray
    info: PipelineInfo

    @classmethod
    def of(cls, sol, wall_s: float, key: str) -> "PipelineRecord":
        info = PipelineInfo(key=key, stages=_stage_summary(sol.stages), wall_time_s=wall_s, m=sol.m, m_L=sol.m_l,
                            outcome=sol.outcome.outcome)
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
            record = PipelineInfo.from_json(info)
    except Exception:  # noqa: BLE001 - best-effort cache: anything unreadable is a miss
        return None
    return PipelineRecord(info=record, **arrays)


def _cache_store(cache_dir: str | None, key: str, record: PipelineRecord | None, error: str | None = None) -> None:
    path = _cache_path(cache_dir, key)
    if path is None:
        return
    info = {"key": key, "error": error} if record is None else record.info.to_json()
    arrays = {"info": np.array(json.dumps(info))}
    if record is not None:
        arrays.update(q=record.q, p=record.p, start_q=record.start_q, start_p=record.start_p,
                      initial_q=record.initial_q, initial_p=record.initial_p)

    def fill(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, fill)
    except OSError:
        pass  # best-effort


def _pipeline_record(sc: Scenario, settings: Settings, spec: dict[str, Any]) -> tuple[PipelineRecord, str]:
    """The pipeline solution for a derived scheme: from the cache, or computed (and cached)."""
    key = pipeline_cache_key(spec)
    hit = _cache_load(spec.get("cache_dir"), key)
    if isinstance(hit, str):
        raise PipelinePrerequisiteError(f"the pipeline failed on this scenario (cached): {hit}")
    if hit is not None:
        return hit, "cache"
    from tpc.schemes.pipeline import solve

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


def execute(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one task in THIS process and return its result columns (raises on failure).

    The scheme is a record of :data:`tpc.schemes.registry.REGISTRY` (or a plug-in's, :func:`extra_schemes`).
    A scheme that does not start from the pipeline runs through :func:`tpc.schemes.pipeline.solve` (the
    objective stage on its sum answer, except an ablation's, valued as it is); ``full-horizon``,
    ``initial``, ``orthogonal`` and ``ipopt`` start from the pipeline's solution in the pipeline
    cache; any other registry scheme runs through :func:`tpc.schemes.pipeline.solve` whole."""
    scheme = spec["scheme"]
    record = schemes.REGISTRY.get(scheme)
    if record is None:
        extra = extra_schemes()
        if scheme not in extra:
            raise SweepError(f"unknown scheme '{scheme}' (known: {', '.join(schemes.names())}; more come only from "
                             f"the modules named by {SCHEME_MODULES_ENV})")
        return extra[scheme](spec)
    from tpc.model.checker import check  # numpy only; tpc.schemes.pipeline (~1 s) only when solving

    sc = Scenario(**spec["scenario"])
    settings = Settings(**spec["settings"])
    kind = spec.get("objective", "sum")
    objective = None if kind == "sum" else Objective(kind)
    if scheme not in _FROM_CACHE:
        from tpc.schemes.pipeline import solve

        key = pipeline_cache_key(spec)
        t0 = time.perf_counter()
        if objective is not None and not record.ablation:  # the objective stage from the sum's answer
            sol = solve(sc, settings, scheme=scheme, fallback=False, objective=objective)
            return _solve_columns(sol, time.perf_counter() - t0)
        try:
            sol = solve(sc, settings, scheme=scheme, fallback=False)
        except TPCError as exc:
            if scheme == "pipeline":
                _cache_store(spec.get("cache_dir"), key, None, error_line(exc))
            raise
        wall = time.perf_counter() - t0
        if scheme == "pipeline":
            _cache_store(spec.get("cache_dir"), key, PipelineRecord.of(sol, wall, key))
        out = _solve_columns(sol, wall)
        if objective is not None:  # an ablation: its trajectory and powers as they are, valued by the objective
            out.update(_check_columns(sol.check, kind))
        return out
    rec, source = _pipeline_record(sc, settings, spec)
    out: dict[str, Any] = {"pipeline_source": source, "m": rec.info.m, "m_L": rec.info.m_L}
    if scheme == "full-horizon":
        from tpc.schemes.pipeline import solve_full_horizon

        t0 = time.perf_counter()
        fh = solve_full_horizon(sc, rec.start_q, rec.start_p, settings, objective=objective,
                                power_pass=objective is not None)
        wall = time.perf_counter() - t0
        out.update(_solve_columns(fh, wall))
        out["m"], out["m_L"] = rec.info.m, rec.info.m_L
        return out
    if scheme == "ipopt":  # its own wall time; a point that breaks a constraint is a row with check_ok false
        from tpc.schemes.baselines import solve_ipopt

        res = solve_ipopt(sc, rec.start_q, rec.start_p, objective=objective)
        stages = {"ipopt": {"outcome": res.status, "iterations": res.iterations, "wall_time_s": res.wall_time_s,
                            "solver_time_s": res.wall_time_s}}
        report = check(sc, res.q, res.p, tol=settings.check_tol)
    elif scheme == "initial":
        stages = {k: v for k, v in rec.info.stages.items() if k in ("hover", "fewest_slots", "init")}
        report = check(sc, rec.initial_q, rec.initial_p, tol=settings.check_tol)
    elif objective is None:  # orthogonal
        stages = dict(rec.info.stages)
        p = tdma_power(sc)
        report = check(sc, rec.q, p, tol=settings.check_tol)
        stages["tdma"] = {"outcome": "round-robin k = n mod K at P_max on the pipeline trajectory",
                          "iterations": 0, "wall_time_s": 0.0, "solver_time_s": 0.0}
    else:  # orthogonal under another objective: the time split of tpc.schemes.baselines.solve_tdma (an LP)
        from tpc.schemes.baselines import solve_tdma

        stages = dict(rec.info.stages)
        tdma = solve_tdma(sc, rec.q, objective)
        report = tdma.check
        stages["tdma"] = {"outcome": f"time split maximising {kind} (LP) at P_max on the pipeline trajectory",
                          "iterations": 0, "wall_time_s": tdma.wall_time_s, "solver_time_s": 0.0}
    out.update(_check_columns(report, kind), **_totals(stages), stages_json=json.dumps(stages, sort_keys=True))
    if scheme == "orthogonal":
        out["wall_time_s"] = float(rec.info.wall_time_s)
        # its trajectory is the pipeline's: a degraded pipeline makes a degraded TDMA row
        out["outcome"] = rec.info.outcome
    return out


__all__ = ["CACHE_DIR", "PipelinePrerequisiteError", "PipelineRecord", "error_line", "execute", "pipeline_cache_key",
           "source_hash", "tdma_power"]
