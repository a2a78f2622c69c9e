"""Result folders: ``result.npz`` (q, p and the initial trajectory) and ``summary.json``.

A folder is written into a temporary sibling and renamed into place, so an interrupted run leaves
no half-written result; an existing folder is refused unless ``overwrite=True``, and then replaced
only when it is a tpc result folder (:mod:`tpc.io.output_claim`, which also claims it exclusively before
the solve). The folder and its files get the usual permissions of the process's umask (0755 and
0644 under umask 022), not the private 0700 of a temporary folder. ``result.npz`` also carries the
scenario it was computed for (``scenario_json``, and its ``scenario_fingerprint``), so ``tpc
check`` can warn when it is checked against another one. :func:`load_result` reads a folder (or
a bare ``result.npz``) back with its scenario.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
from importlib import metadata
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tpc.model.checker import validate_trajectory
from tpc.core.errors import InputError, ScenarioError
from tpc.io.result_file import (RESULT_NPZ, read_result_with_record, recorded_scenario_differs, result_npz_path,
                             save_npz_deterministic, scenario_fingerprint, scenario_json, scenario_mismatch)
from tpc.model.scenario import Scenario
from tpc.core.durable import MAX_JSON_BYTES, current_umask, jsonable, read_json

if TYPE_CHECKING:  # pragma: no cover - the solver is not needed to read or write a folder
    from tpc.model.solution import Solution

SUMMARY_JSON = "summary.json"

SCHEMA_VERSION = 1
_PACKAGES = ("tpc", "numpy", "scipy", "cvxpy", "clarabel", "pandas", "matplotlib", "rerun-sdk")


def versions() -> dict[str, str]:
    """Python and package versions in this environment."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit(path: Path | None = None) -> str | None:
    """The commit of the source tree ``tpc`` runs from (with '-dirty' if modified), if any."""
    here = Path(path or Path(__file__).resolve().parent)
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("-dirty" if dirty else "")


#: Modules and folders of tpc/ whose code cannot change a solution or its summary.json: output,
#: command-line and benchmark code (and the sweep package, whose own hash adds it back), as paths
#: relative to tpc/ (a folder stands for every file under it). Every other file under tpc/ is
#: hashed, so a new module counts as solver code until it is listed here (tests/test_sweep.py
#: checks that a solve imports no module left out).
NON_SOLVER_MODULES = ("__main__.py", "certify", "cli", "core/exits.py", "dev", "io/export.py",
                      "io/output_file.py", "io/output_claim.py", "sweep", "sweep/preload.py", "viz")


def solver_source_files(extra_modules: tuple[str, ...] = ()) -> list[Path]:
    """The source files :func:`solver_source_hash` covers, sorted: every ``tpc/**/*.py`` that is
    not in, or under a folder in, :data:`NON_SOLVER_MODULES`, plus ``extra_modules`` (entries of
    that list to hash after all, e.g. ``("sweep",)``)."""
    root = Path(__file__).resolve().parents[1]
    skip = set(NON_SOLVER_MODULES) - set(extra_modules)

    def skipped(rel: str) -> bool:
        return any(rel == entry or rel.startswith(entry + "/") for entry in skip)

    return [f for f in sorted(root.rglob("*.py")) if not skipped(f.relative_to(root).as_posix())]


def solver_source_hash(extra_modules: tuple[str, ...] = ()) -> str:
    """SHA-256 over the solver's sources (:func:`solver_source_files`): the key that says whether a
    cached solution was made by the same code."""
    import hashlib

    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for f in solver_source_files(extra_modules):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def summary_of(solution: "Solution", outcome=None) -> dict[str, Any]:
    """The ``summary.json`` content of a solution.

    Parameters
    ----------
    solution : Solution
    outcome : tpc.core.run_outcome.RunOutcome, optional
        The run's outcome; default the solution's own (``solution.outcome``).

    Returns
    -------
    dict
        Plain JSON values (:func:`jsonable`).
    """
    hover = solution.hover
    fewest = solution.stages.get("fewest_slots")
    outcome = outcome or solution.outcome
    out: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        **outcome.to_dict(),
        "scheme": solution.scheme,
        "scenario": solution.scenario.to_dict(),
        "scenario_fingerprint": scenario_fingerprint(solution.scenario),
        "settings": solution.settings.to_dict(),
        "versions": versions(),
        "git_commit": git_commit(),
        "stages": {name: st.to_dict() for name, st in solution.stages.items()},
        "m_L": solution.m_l,
        "m": solution.m,
        "forced_by_pairs": None if fewest is None else fewest.info.forced_by_pairs,
        "hover_sum_rate_bps_hz": None if hover is None else hover.sum_rate_bps_hz,
        "hover_sum_rate_at_p_max_bps_hz": None if hover is None else hover.sum_rate_at_p_max_bps_hz,
        "initial_average_sum_rate_bps_hz": solution.initial_average_sum_rate_bps_hz,
        "final_average_sum_rate_bps_hz": solution.average_sum_rate_bps_hz,
        "final_peak_sum_rate_bps_hz": float(np.max(solution.check.sum_rate_bps_hz)),
        "objective": solution.objective_report.to_dict(),
        "check": solution.check.to_dict(),
        "wall_time_s": float(solution.wall_time_s if solution.wall_time_s is not None
                             else sum(st.wall_time_s for st in solution.stages.values())),
        "solver_time_s": float(sum(st.to_dict()["solver_time_s"] for st in solution.stages.values())),
    }
    return jsonable(out)


def write_result(out_dir: str | Path, solution: "Solution", *, overwrite: bool = False,
                 extra: dict[str, Any] | None = None, claim=None, outcome=None,
                 files: dict[str, str] | None = None) -> Path:
    """Write ``out_dir/result.npz`` and ``out_dir/summary.json`` atomically; returns the folder.

    Parameters
    ----------
    out_dir : str or Path
        The result folder to create.
    solution : Solution
        What :func:`tpc.solve` returned.
    overwrite : bool
        Replace an existing tpc result folder (anything else there is refused).
    extra : dict, optional
        More top-level summary.json entries (e.g. the CLI's ``benchmark``).
    claim : tpc.io.output_claim.OutputClaim, optional
        The folder claimed before the solve (the CLI does); without one it is claimed here.
    outcome : tpc.core.run_outcome.RunOutcome, optional
        The run's outcome when it differs from the solution's own (e.g. with a benchmark run).
    files : dict of str to str, optional
        More text files of the folder, name -> content, written in the same atomic step (names
        from :data:`tpc.io.output_claim.RESULT_FILES`, e.g. the replication cache's ``meta.json``).

    Returns
    -------
    Path
        The folder written: ``result.npz`` (q, p, the initial and start trajectories, the
        scenario) and ``summary.json`` (:func:`summary_of`).
    """
    from tpc.io.output_claim import RESULT_FILES, OutputClaim

    own = claim is None
    if own:
        claim = OutputClaim(out_dir, overwrite=overwrite)
    arrays = {"q": solution.q, "p": solution.p}
    for name in ("initial_q", "initial_p", "start_q", "start_p"):
        if getattr(solution, name) is not None:
            arrays[name] = getattr(solution, name)
    arrays["scenario_json"] = np.array([scenario_json(solution.scenario)])  # [1] string
    arrays["scenario_fingerprint"] = np.array([scenario_fingerprint(solution.scenario)])  # [1] string
    summary = summary_of(solution, outcome)
    if extra:
        summary.update(jsonable(extra))
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    more = dict(files or {})
    bad = sorted(set(more) - (RESULT_FILES - {RESULT_NPZ, SUMMARY_JSON}))
    if bad:
        raise ValueError(f"write_result: files: '{bad[0]}' is not a file a tpc result folder may hold")

    def fill(tmp: Path) -> None:
        save_npz_deterministic(tmp / RESULT_NPZ, arrays)
        (tmp / SUMMARY_JSON).write_text(text)
        for name, content in more.items():
            (tmp / name).write_text(content, encoding="utf-8")
        os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp made it 0700

    try:
        return claim.commit(fill)
    finally:
        if own:
            claim.release()


@dataclass(frozen=True)
class LoadedResult:
    """A result read back: the arrays checked against the scenario's shapes, and summary.json."""

    npz: Path
    scenario: Scenario
    q: np.ndarray  # [3, K, N+2] metres
    p: np.ndarray  # [K, N+2] watts
    summary: dict[str, Any] | None  # summary.json beside the npz, if there is one
    #: what ``tpc check`` would warn about (tpc.io.result_file.scenario_mismatch): the scenario given is
    #: not the one the npz records, or the record cannot be read
    warnings: tuple[str, ...] = ()


def read_summary(npz: Path) -> dict[str, Any] | None:
    """``summary.json`` beside ``npz`` (None when there is none); InputError if it is unreadable,
    larger than :data:`tpc.core.durable.MAX_JSON_BYTES`, not a JSON object or nested too deeply
    (:func:`tpc.core.durable.read_json`)."""
    path = Path(npz).parent / SUMMARY_JSON
    if not path.is_file():
        return None
    try:
        data = read_json(path, MAX_JSON_BYTES)
    except OSError as exc:
        raise InputError(f"summary file '{path}': cannot be read ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise InputError(f"summary file '{path}': cannot be read as JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise InputError(f"summary file '{path}': is not a JSON object")
    return data


def load_result(path: str | Path, scenario: Scenario | None = None) -> LoadedResult:
    """A result folder of ``tpc solve`` (or its ``result.npz``) with its scenario: ``scenario`` when
    given, else the one recorded in ``summary.json`` beside the npz. A bare npz without a summary
    needs ``scenario``. Every failure is one :class:`InputError` line.

    The npz's own record of its scenario (``scenario_json``) is compared as ``tpc check`` does:
    a given ``scenario`` that differs gives :attr:`LoadedResult.warnings`; a ``summary.json``
    whose scenario differs is refused (the folder contradicts itself: which one is right?)."""
    npz = result_npz_path(path)
    summary = read_summary(npz)
    given = scenario is not None
    if not given:
        if summary is None:
            raise InputError(f"result file '{npz}': has no {SUMMARY_JSON} beside it to say its scenario; "
                             "pass the scenario file (--scenario FILE.toml)")
        try:
            scenario = Scenario(**summary["scenario"])
        except (KeyError, TypeError, ScenarioError) as exc:
            raise InputError(f"summary file '{npz.parent / SUMMARY_JSON}': its 'scenario' is not a valid "
                             f"scenario ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    try:
        arrays = read_result_with_record(npz, scenario)  # shapes checked from the headers
    except InputError as exc:
        hint = f" (is it a result of scenario '{scenario.name}'?)" if "shape" in str(exc) else ""
        raise InputError(f"{exc}{hint}") from None
    try:
        q, p = validate_trajectory(scenario, arrays["q"], arrays["p"])
    except InputError as exc:
        raise InputError(f"result file '{npz}': {exc} (is it a result of scenario '{scenario.name}'?)") from None
    if not given:
        differs = recorded_scenario_differs(scenario, arrays.get("scenario_json"))
        if differs is not None:
            raise InputError(f"summary file '{npz.parent / SUMMARY_JSON}': its scenario is not the one "
                             f"{npz.name} records ({differs}); pass the scenario file (--scenario FILE.toml)")
    warnings = tuple(scenario_mismatch(scenario, arrays.get("scenario_json")))
    return LoadedResult(npz=npz, scenario=scenario, q=q, p=p, summary=summary, warnings=warnings)
