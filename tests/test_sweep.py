"""The sweep package as a whole (tpc.sweep, issue 6): the replication's sweep figures, the committed
sweep table's ids and their migration, the source hash a sweep task's cache key holds, the package's
own import rule and the documented custom scheme. Each module's tests are in its own file:
tests/test_spec.py, test_tasks.py, test_isolation.py, test_table.py, test_driver.py, test_report.py,
test_sweep_cli.py (and test_cli_sweep_report.py for ``tpc sweep-report``).

Failures are injected with the schemes of ``tests/sweep_faults.py`` (``_test-raise`` etc.),
which the sweep accepts only when ``TPC_SWEEP_SCHEME_MODULES=tests.sweep_faults`` is set for the
client and the workers; ``_test-wait`` blocks until the file named by ``TPC_SWEEP_TEST_GATE``
exists, so the kill test is sure to kill a sweep that has not finished.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers import sweep_task_spec as _spec
from tests.helpers import tiny_fields as _tiny_fields
from tests.helpers import write_sweep
from tpc import sweep as sw

REPO = Path(__file__).resolve().parents[1]


def test_sweep_figures_render_from_a_table(tmp_path):
    """replication.fig_sweep on a small synthetic table with every scheme and status."""
    from replication import fig_sweep

    rng = np.random.default_rng(0)
    rows = []
    for K in (2, 3):
        for P in (0.1, 1.0):
            for d in range(3):
                for scheme in fig_sweep.ORDER:
                    status = "timeout" if (scheme == "full-horizon" and d == 2) else "ok"
                    rows.append({"sweep": "s", "scenario_json": f"{K}-{P}-{d}", "scheme": scheme, "K": K,
                                 "N": 21, "p_max_w": P, "status": status,
                                 "check_ok": None if status != "ok" else scheme != "initial" or d != 1,
                                 "sbar_bps_hz": None if status != "ok" else float(rng.uniform(2, 9)),
                                 "wall_time_s": None if status != "ok" else float(rng.uniform(0.1, 3))})
    df = pd.DataFrame(rows)
    paths = fig_sweep.make_all(df, tmp_path)
    assert [p.name for p in paths] == ["sweep_sbar_cdf.png", "sweep_gain.png", "sweep_sbar_vs_pmax.png",
                                       "sweep_sbar_vs_k.png", "sweep_runtime_vs_k.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert fig_sweep._excluded_note(df) == "left out: 4 timed out, 4 checker-violating"
    table = fig_sweep.paired(df)
    assert len(table) == 12 and table["full-horizon"].isna().sum() == 4


# ---- the committed sweep table's task ids, and the source hash ---------------------------------------------


def test_committed_sweep_table_has_the_ids_of_the_replication_sweeps():
    """replication/sweep-results.parquet (migrated by replication/migrate_task_ids.py) holds a row
    for every task of the five replication sweeps under its current id, so `make sweep` resumes
    it instead of rerunning it; the migration is a no-op on it now."""
    from replication import migrate_task_ids
    from replication.sweep_numbers import TABLE

    table = pd.read_parquet(TABLE)
    assert table.task_id.is_unique
    for name in ("monte-carlo-k4", "grid-k-pmax", "joint-vs-seed-k4", "fairness-k4", "prune-k4"):
        tasks = sw.load_sweep(REPO / "replication" / "sweeps" / f"{name}.toml").tasks()
        missing = {t.task_id for t in tasks} - set(table.task_id)
        assert not missing, f"{name}: {len(missing)} of {len(tasks)} tasks have no row"
    ids, changed = migrate_task_ids.new_ids(table.to_dict("records"))
    assert changed == 0 and ids == table.task_id.tolist()


def test_migration_rewrites_legacy_ids_only_and_is_rerunnable(tmp_path):
    import shutil

    from replication import migrate_task_ids
    from replication.sweep_numbers import TABLE

    path = tmp_path / "t.parquet"
    shutil.copyfile(TABLE, path)
    df = pd.read_parquet(path).head(20)
    legacy = [migrate_task_ids.legacy_task_id(r.sweep, json.loads(r.scenario_json), r.scheme,
                                              json.loads(r.settings_json)) for r in df.itertuples()]
    current = df.task_id.tolist()
    df.assign(task_id=legacy).to_parquet(path, index=False)
    assert migrate_task_ids.migrate(path) == 20
    after = pd.read_parquet(path)
    assert after.task_id.tolist() == current
    pd.testing.assert_frame_equal(after.drop(columns="task_id"), df.drop(columns="task_id"))
    stamp = path.stat().st_mtime_ns
    assert migrate_task_ids.migrate(path) == 0 and path.stat().st_mtime_ns == stamp  # untouched
    df.assign(task_id=["0" * 16] + current[1:]).to_parquet(path, index=False)
    with pytest.raises(SystemExit, match="row 0 .* follows neither"):
        migrate_task_ids.migrate(path)


_IMPORTS_OF_A_SOLVE = """
import json, sys
from tpc.schemes.pipeline import solve, solve_full_horizon
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings
fields = json.loads(sys.argv[1])
settings = Settings(sca_max_iter=3, hover_max_iter=4, candidate_workers=1)
from tpc.schemes import registry as schemes
every = [s for s in schemes.names() if schemes.REGISTRY[s].available]  # the registry's (issue 28)
if sys.argv[2] == "solve":
    sc = Scenario(**fields)
    for scheme in every:
        sol = solve(sc, settings, scheme=scheme)
    solve_full_horizon(sc, sol.start_q, sol.start_p, settings)
else:
    from tpc.sweep import execute
    spec = {"scenario": fields, "settings": settings.to_dict(), "cache_dir": None, "source_hash": "x"}
    for scheme in every:
        execute({**spec, "scheme": scheme})
print(json.dumps(sorted(m.__file__ for n, m in list(sys.modules.items())
                        if (n == "tpc" or n.startswith("tpc.")) and getattr(m, "__file__", None))))
"""

#: Modules a sweep task imports that cannot change its numbers (so they are not in its hash).
SWEEP_TASK_NOT_HASHED = {"core/exits.py": "exit codes, CLI text"}


@pytest.mark.parametrize("what", ["solve", "sweep task"])
def test_source_hash_covers_every_module_a_solve_imports(what):
    """A solve (every scheme; in a fresh interpreter) imports only modules in
    tpc.io.result_folder.solver_source_files, the replication cache's hash; a sweep task only modules in
    the sweep's hash (solver + tpc/sweep/) or the short list above. A new module is hashed unless
    it is named in tpc.io.result_folder.NON_SOLVER_MODULES, so this fails when a solver module is listed
    there (or when a solve starts to import output code)."""
    from tpc.io.result_folder import solver_source_files

    fields = _tiny_fields(2, 9)
    out = subprocess.run([sys.executable, "-c", _IMPORTS_OF_A_SOLVE, json.dumps(fields),
                          "solve" if what == "solve" else "sweep"],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    imported = {Path(f).resolve() for f in json.loads(out.stdout.strip().splitlines()[-1])}
    root = REPO / "tpc"
    # the default backend (Clarabel, direct); CVXPY (cvxpy_backend.py, hashed too) is imported only for backend="cvxpy"
    assert {f.relative_to(root).parts[0] for f in imported} >= {"schemes", "conic", "algorithms"}
    assert {root / "schemes" / "pipeline.py", root / "conic" / "clarabel_direct.py"} <= imported
    hashed = set(solver_source_files(("sweep",) if what == "sweep task" else ()))
    allowed = set() if what == "solve" else {root / name for name in SWEEP_TASK_NOT_HASHED}
    left_out = sorted(str(f.relative_to(root)) for f in imported - hashed - allowed)
    assert not left_out, f"imported by a {what} but not in its source hash: {left_out}"
    assert (root / "sweep" / "tasks.py") in set(solver_source_files(("sweep",))) - set(solver_source_files())


def test_sweep_package_modules_import_no_private_names():
    """tpc/sweep/ is split along its sections; a module uses another's public names only (and
    the package re-exports what callers of ``from tpc.sweep import ...`` used)."""
    import ast

    for f in sorted((REPO / "tpc" / "sweep").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module != "__future__":
                private = [a.name for a in node.names if a.name.startswith("_")]
                assert not private, f"{f.name}: from {node.module} import {private}"
    for name in ("SweepError", "SCHEMES", "COLUMNS", "Sweep", "Task", "load_sweep", "task_id", "draw_layout",
                 "start_grid_m", "tdma_power", "execute", "run_isolated", "run_task", "ResultTable", "read_table",
                 "run_sweep", "add_parser", "run", "main", "RESULTS_FILE", "COLUMN_NAMES"):
        assert name in sw.__all__ and hasattr(sw, name), name


def test_the_documented_custom_scheme_runs_in_a_sweep(tmp_path, monkeypatch):
    """Issue 27, item 5: the plug-in (a module's SCHEMES dict named by TPC_SWEEP_SCHEME_MODULES),
    documented in docs/scenario-and-sweep-files.md only as a code comment before, works as written:
    the sweep file accepts the scheme and a task returns its columns."""
    import re

    docs = (REPO / "docs" / "scenario-and-sweep-files.md").read_text()
    section = docs.split("\n## Custom schemes\n", 1)[1]
    (code,) = re.findall(r"```python\n(.*?)```", section, re.S)
    (tmp_path / "my_schemes.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(sw.SCHEME_MODULES_ENV, "my_schemes")
    loaded = sw.load_sweep(write_sweep(tmp_path, schemes=("pipeline", "stay-at-p-max"), draws=1, grid=None))
    (task,) = [t for t in loaded.tasks() if t.scheme == "stay-at-p-max"]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(tmp_path), str(REPO),
                                                                   os.environ.get("PYTHONPATH")])))
    row = sw.run_isolated({**_spec("stay-at-p-max"), "scenario": task.scenario}, 60)  # in its own process
    assert row["status"] == "ok" and row["check_ok"] is True and row["sbar_bps_hz"] > 0, row

