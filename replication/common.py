"""Paths and the compute cache shared by the replication scripts.

Every solve is cached in ``results/<name>/`` (``result.npz``, ``summary.json`` and ``meta.json``:
scenario, settings, scheme, versions, git commit and a hash of the ``tpc`` sources). Plot scripts
only read these folders, so re-plotting never re-solves; a cached run is reused only when its
key (scenario, settings, scheme, solver source hash; :func:`tpc.core.durable.cache_key`) matches. A
folder and its ``meta.json`` are written in one atomic step (:func:`tpc.io.result_folder.write_result`).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Callable

import numpy as np

from tpc.core import durable
from tpc.model.solution import Solution
from tpc.io.result_folder import git_commit, solver_source_hash, versions, write_result
from tpc.core.durable import jsonable
from tpc.model.scenario import Scenario, load_scenario
from tpc.model.settings import Settings, result_fields

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "results"
FIGURES = REPO / "figures"
RECORDINGS = REPO / "recordings"
SEED_SCENARIO = REPO / "replication" / "scenarios" / "seed-k4.toml"


def seed_scenario() -> Scenario:
    return load_scenario(SEED_SCENARIO)


def source_hash() -> str:
    """The solver's source hash (:func:`tpc.io.result_folder.solver_source_hash`): a cached result is
    stale when the solver changed."""
    return solver_source_hash()


def cache_key(scenario: Scenario, settings: Settings, scheme: str) -> str:
    """The key of a cached run (:func:`tpc.core.durable.cache_key`): scenario, settings (but the
    :data:`tpc.model.settings.WHERE_SETTINGS`, which change no result), scheme and the solver's source hash."""
    return durable.cache_key({"scenario": scenario.to_dict(), "settings": result_fields(settings.to_dict()),
                              "scheme": scheme, "source": source_hash()})


#: How many runs this process solved and how many it took from the cache (for the runtime note).
COUNTS = {"solved": 0, "cached": 0}


class Run:
    """A cached run: its arrays and summary, loaded from ``results/<name>/``."""

    def __init__(self, folder: Path):
        self.folder = folder
        with np.load(folder / "result.npz", allow_pickle=False) as z:
            self.arrays = {k: z[k] for k in z.files}
        self.summary = json.loads((folder / "summary.json").read_text())
        self.meta = json.loads((folder / "meta.json").read_text())
        self.scenario = Scenario(**{k: v for k, v in self.summary["scenario"].items()})

    @property
    def q(self) -> np.ndarray:
        return self.arrays["q"]

    @property
    def p(self) -> np.ndarray:
        return self.arrays["p"]


def cached(name: str, scenario: Scenario, settings: Settings, scheme: str,
           compute: Callable[[], Solution], extra: Callable[[Solution], dict] | None = None) -> Run:
    """Load ``results/<name>`` if its key matches, else run ``compute`` and write it atomically."""
    folder = RESULTS / name
    key = cache_key(scenario, settings, scheme)
    meta_path = folder / "meta.json"
    if meta_path.is_file():
        try:
            if json.loads(meta_path.read_text()).get("key") == key:
                print(f"  {name}: cached ({folder.relative_to(REPO)})")
                COUNTS["cached"] += 1
                return Run(folder)
        except (OSError, ValueError):
            pass
    for other in sorted(RESULTS.rglob("meta.json")) if RESULTS.is_dir() else []:
        try:
            same = json.loads(other.read_text()).get("key") == key
        except (OSError, ValueError):
            same = False
        if same and other.parent != folder:  # the same computation under another name
            tmp = folder.with_name(f".{folder.name}.copy")
            shutil.rmtree(tmp, ignore_errors=True)
            shutil.copytree(other.parent, tmp)
            for f in tmp.iterdir():
                durable.fsync_file(f)
            shutil.rmtree(folder, ignore_errors=True)
            durable.replace(tmp, folder)
            print(f"  {name}: same computation as {other.parent.relative_to(RESULTS)}, reused")
            COUNTS["cached"] += 1
            return Run(folder)
    print(f"  {name}: solving ...", flush=True)
    COUNTS["solved"] += 1
    sol = compute()
    more = extra(sol) if extra else {}
    meta = {"key": key, "name": name, "scheme": scheme, "versions": versions(), "git_commit": git_commit(),
            "source_hash": source_hash()}
    out = write_result(folder, sol, overwrite=True, extra=more,
                       files={"meta.json": json.dumps(jsonable(meta), indent=2) + "\n"})  # one atomic step
    run = Run(out)
    print(f"  {name}: S-bar {run.summary['final_average_sum_rate_bps_hz']:.4f} bit/s/Hz, "
          f"{run.summary['wall_time_s']:.1f} s")
    return run


def load(name: str) -> Run:
    folder = RESULTS / name
    if not (folder / "meta.json").is_file():
        raise SystemExit(f"replication: results/{name} is missing; run 'make replicate' first")
    return Run(folder)
