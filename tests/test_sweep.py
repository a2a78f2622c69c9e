"""Sweeps on dask (issue 6): the sweep file, task isolation, the Parquet table, kill and resume,
an external scheduler.

Failures are injected with the schemes of ``tests/sweep_faults.py`` (``_test-raise`` etc.),
which the sweep accepts only when ``TPC_SWEEP_SCHEME_MODULES=tests.sweep_faults`` is set for the
client and the workers; ``_test-wait`` blocks until the file named by ``TPC_SWEEP_TEST_GATE``
exists, so the kill test is sure to kill a sweep that has not finished.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests import sweep_faults
from tests.helpers import small_toml
from tpc import sweep as sw
from tpc.model.scenario import Scenario, slot_bound_s

REPO = Path(__file__).resolve().parents[1]

BASE = small_toml("tiny-base", 21, "[[0.0, 0.0, 100.0], [30.0, 0.0, 100.0]]", "[[40.0, 60.0, 0.0], [70.0, 60.0, 0.0]]")

SETTINGS = """\
[settings]
sca_max_iter = 5
hover_max_iter = 10
"""


def write_sweep(folder: Path, *, name="t", schemes=("pipeline", "initial", "orthogonal"), draws=3,
                grid='p_max_w = [0.1, 1.0]', draw='bs_square_m = 160.0\nstart_spacing_m = 30.0',
                timeout_s=120.0, extra_sweep="", settings=SETTINGS, file="sweep.toml") -> Path:
    """A small sweep (K = 2, N = 21, BSs within ~80 m of the starts) next to its base scenario."""
    (folder / "base.toml").write_text(BASE)
    parts = ["[sweep]", f'name = "{name}"', 'base = "base.toml"',
             "schemes = [" + ", ".join(f'"{s}"' for s in schemes) + "]",
             f"draws = {draws}", "seed = 11", f"timeout_s = {timeout_s}", extra_sweep, ""]
    if grid is not None:
        parts += ["[grid]", grid, ""]
    if draw is not None:
        parts += ["[draw]", draw, ""]
    parts.append(settings)
    path = folder / file
    path.write_text("\n".join(parts))
    return path


@pytest.fixture
def test_schemes(monkeypatch):
    monkeypatch.setenv(sw.SCHEME_MODULES_ENV, sweep_faults.MODULE)


# ---- the sweep file ----------------------------------------------------------------------------------


def test_sweep_builds_validated_drawn_scenarios(tmp_path):
    s = sw.load_sweep(write_sweep(tmp_path, grid="p_max_w = [0.1, 1.0]\nK = [2, 3]", draws=4))
    assert len(s.scenarios) == 2 * 2 * 4
    assert len(s.tasks()) == 16 * 3
    by = {(d, p["K"], p["p_max_w"]): sc for d, p, sc in s.scenarios}
    for (d, K, p), sc in by.items():
        assert isinstance(sc, Scenario) and sc.K == K and sc.p_max_w == p and sc.N == 21
        starts, bss = sc.uav_start_m, sc.bs_m
        assert np.all(starts[:, 2] == sc.h_min_m) and np.all(bss[:, 2] == 0.0)
        gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1)[np.triu_indices(K, 1)]
        assert gaps.min() >= 30.0 - 1e-9
        centre = starts[:, 0:2].mean(axis=0)
        assert np.all(np.abs(bss[:, 0:2] - centre) <= 80.0)
        # the same draw is the same layout at every P_max; draws differ from each other
        np.testing.assert_array_equal(sc.bs_m, by[(d, K, 0.1)].bs_m)
    assert not np.array_equal(by[(0, 2, 1.0)].bs_m, by[(1, 2, 1.0)].bs_m)
    again = sw.load_sweep(tmp_path / "sweep.toml")
    assert [t.task_id for t in again.tasks()] == [t.task_id for t in s.tasks()]


def test_task_ids_are_stable_unique_and_order_free(tmp_path):
    a = sw.load_sweep(write_sweep(tmp_path, grid="p_max_w = [0.1, 1.0]\nslots = [21, 25]", file="a.toml"))
    b = sw.load_sweep(write_sweep(tmp_path, grid="slots = [25, 21]\np_max_w = [1.0, 0.1]", file="b.toml"))
    ids_a = [t.task_id for t in a.tasks()]
    assert len(set(ids_a)) == len(ids_a) == 2 * 2 * 3 * 3
    assert set(ids_a) == {t.task_id for t in b.tasks()}
    assert all(len(i) == 16 and int(i, 16) >= 0 for i in ids_a)
    c = sw.load_sweep(write_sweep(tmp_path, name="other", grid="p_max_w = [0.1, 1.0]\nslots = [21, 25]",
                                  file="c.toml"))
    assert not set(ids_a) & {t.task_id for t in c.tasks()}


def test_base_layout_and_slot_bound_follow_d_min(tmp_path):
    s = sw.load_sweep(write_sweep(tmp_path, draws=1, draw=None, grid="d_min_m = [10.0, 20.0]"))
    assert [sc.name for _, _, sc in s.scenarios] == ["tiny-base", "tiny-base"]
    for _, point, sc in s.scenarios:
        assert sc.d_min_m == point["d_min_m"]
        assert sc.slot_s == pytest.approx(slot_bound_s(sc.d_min_m, 20.0, 5.0, 5.0), rel=1e-12)
        np.testing.assert_array_equal(sc.bs_m, [[40.0, 60.0, 0.0], [70.0, 60.0, 0.0]])
    assert {t.meta["layout"] for t in s.tasks()} == {"base"}


@pytest.mark.parametrize("edit, needle", [
    (dict(name=""), "'sweep.name'"),
    (dict(schemes=("pipeline", "nope")), "'sweep.schemes' = 'nope'"),
    (dict(schemes=()), "'sweep.schemes'"),
    (dict(schemes=("pipeline", "pipeline")), "lists a scheme twice"),
    (dict(draws=0), "'sweep.draws'"),
    (dict(draws=3, draw=None), "'sweep.draws' = 3: needs a [draw] table"),
    (dict(draws=1, draw=None, grid="K = [2, 3]"), "'grid.K'"),
    (dict(grid="p_max_w = []"), "'grid.p_max_w'"),
    (dict(grid='p_max_w = ["a"]'), "'grid.p_max_w' = 'a'"),
    (dict(grid="slots = [2.5]"), "'grid.slots' = 2.5"),
    (dict(grid="colour = [1]"), "'grid.colour'"),
    (dict(grid="K = [0]"), "'grid.K' = 0"),
    (dict(timeout_s=-1.0), "'sweep.timeout_s' = -1.0"),
    (dict(extra_sweep="colour = 1"), "'sweep.colour'"),
    (dict(draw="start_spacing_m = 30.0"), "'draw.bs_square_m' is missing"),
    (dict(draw="bs_square_m = 100.0\nstart_spacing_m = 10.0"), "'draw.start_spacing_m' = 10.0"),
    (dict(draw="bs_square_m = -5.0"), "'draw.bs_square_m' = -5.0"),
    (dict(settings="[settings]\nsca_tol = 2.0"), "setting 'sca_tol' = 2.0"),
    (dict(settings="[settings]\nwarp = 1"), "'settings.warp'"),
    (dict(grid="h_min_m = [250.0]"), "grid point (h_min_m=250), draw 0: scenario field 'h_min_m'"),
])
def test_sweep_file_errors_are_one_line_naming_the_field(tmp_path, edit, needle):
    path = write_sweep(tmp_path, **edit)
    with pytest.raises(sw.SweepError) as err:
        sw.load_sweep(path)
    msg = str(err.value)
    assert needle in msg and "\n" not in msg, msg


def test_sweep_file_level_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\nname = 1")
    with pytest.raises(sw.SweepError, match="invalid TOML"):
        sw.load_sweep(bad)
    with pytest.raises(sw.SweepError, match="cannot be read"):
        sw.load_sweep(tmp_path / "missing.toml")
    path = write_sweep(tmp_path)
    path.write_text(path.read_text().replace('base = "base.toml"', 'base = "nowhere.toml"'))
    with pytest.raises(sw.SweepError, match=r"'sweep.base' = 'nowhere.toml': scenario file"):
        sw.load_sweep(path)
    with pytest.raises(sw.SweepError, match="'sweep.schemes' = '_test-raise'"):
        sw.load_sweep(write_sweep(tmp_path, schemes=("_test-raise",)))  # no env var: not allowed


def test_replication_sweep_files_load():
    smoke = sw.load_sweep(REPO / "replication" / "sweeps" / "smoke.toml")
    assert len(smoke.tasks()) <= 6
    mc = sw.load_sweep(REPO / "replication" / "sweeps" / "monte-carlo-k4.toml")
    assert mc.draws >= 100 and {sc.K for _, _, sc in mc.scenarios} == {4}
    grid = sw.load_sweep(REPO / "replication" / "sweeps" / "grid-k-pmax.toml")
    assert len({sc.K for _, _, sc in grid.scenarios}) > 1 and len({sc.p_max_w for _, _, sc in grid.scenarios}) > 1


def test_tdma_power_is_round_robin_at_p_max():
    sc = Scenario(**_tiny_fields(K=3, N=7))
    p = sw.tdma_power(sc)
    assert p.shape == (3, 9)
    assert np.all(p[:, 0] == 0) and np.all(p[:, -1] == 0)
    for n in range(1, 8):
        assert p[n % 3, n] == sc.p_max_w and np.count_nonzero(p[:, n]) == 1


def _tiny_fields(K: int, N: int) -> dict:
    return dict(name="t", slots=N, h_min_m=100.0, h_max_m=200.0, v_level_mps=20.0, v_ascend_mps=5.0,
                v_descend_mps=5.0, d_min_m=20.0, p_max_w=0.5, bandwidth_hz=1e7, noise_psd_dbm_per_hz=-160.0,
                gain_1m_db=-50.0, uav_start_m=[[30.0 * k, 0.0, 100.0] for k in range(K)],
                bs_m=[[30.0 * k, 50.0, 0.0] for k in range(K)])


# ---- one task in its own process ------------------------------------------------------------------------


def _spec(scheme: str, timeout_s: float = 60.0, **over) -> dict:
    spec = {"task_id": "x", "scheme": scheme, "scenario": Scenario(**_tiny_fields(2, 21)).to_dict(),
            "settings": sw.Settings(sca_max_iter=8, hover_max_iter=15).to_dict(), "timeout_s": timeout_s,
            "cache_dir": None}
    spec.update(over)
    return spec


def test_task_failures_become_one_line_rows(test_schemes):
    out = sw.run_isolated(_spec("_test-hang"), 1.5)
    assert out == {"status": "timeout", "error": "timeout after 1.5 s", "task_wall_time_s": out["task_wall_time_s"]}
    out = sw.run_isolated(_spec("_test-exit"), 60)
    assert out["status"] == "failed" and "exited with code 3 before reporting a result" in out["error"]
    out = sw.run_isolated(_spec("_test-tpcerror"), 60)
    assert out["status"] == "failed" and out["error"].startswith("SolverError: injected solver failure")
    out = sw.run_task(_spec("_test-raise"))
    assert out["status"] == "failed" and out["worker"]
    assert out["error"].startswith("RuntimeError: injected failure") and "(at sweep_faults.py:" in out["error"]
    assert "\n" not in out["error"]


def test_task_failure_on_a_bad_spec_and_a_missing_env(monkeypatch):
    monkeypatch.delenv(sw.SCHEME_MODULES_ENV, raising=False)
    out = sw.run_isolated(_spec("_test-raise"), 60)
    assert out["status"] == "failed" and "unknown scheme '_test-raise'" in out["error"]
    bad = _spec("pipeline")
    bad["scenario"] = {**bad["scenario"], "p_max_w": -1.0}
    out = sw.run_isolated(bad, 60)
    assert out["status"] == "failed" and out["error"].startswith("ScenarioError: scenario field 'p_max_w'")


def test_orthogonal_and_initial_from_one_pipeline_solution(tmp_path):
    """In-process: the derived schemes reuse the cached pipeline solution and check their own
    trajectories; orthogonal is TDMA at P_max on the pipeline's q."""
    from tpc.model.checker import check
    from tpc.schemes.pipeline import solve

    spec = _spec("pipeline", cache_dir=str(tmp_path))
    pipe = sw.execute(spec)
    assert pipe["check_ok"] and pipe["iterations"] > 0 and pipe["m"] >= pipe["m_L"]
    assert len(list(tmp_path.glob("*.npz"))) == 1
    orth = sw.execute({**spec, "scheme": "orthogonal"})
    init = sw.execute({**spec, "scheme": "initial"})
    assert orth["pipeline_source"] == init["pipeline_source"] == "cache"
    sc = Scenario(**spec["scenario"])
    sol = solve(sc, sw.Settings(**spec["settings"]), scheme="pipeline")
    assert orth["sbar_bps_hz"] == pytest.approx(check(sc, sol.q, sw.tdma_power(sc)).average_sum_rate_bps_hz, rel=1e-9)
    assert init["sbar_bps_hz"] == pytest.approx(check(sc, sol.initial_q, sol.initial_p).average_sum_rate_bps_hz,
                                                rel=1e-9)
    assert orth["wall_time_s"] == pytest.approx(pipe["wall_time_s"])
    assert orth["outcome"] == pipe["outcome"] == "ok"  # issue 27, item 5: it was missing (NaN in the table)
    stages = json.loads(init["stages_json"])
    assert set(stages) == {"hover", "fewest_slots", "init"}
    nocache = sw.execute({**spec, "scheme": "initial", "cache_dir": None})
    assert nocache["pipeline_source"] == "computed" and nocache["sbar_bps_hz"] == pytest.approx(init["sbar_bps_hz"])


def test_infeasible_scenario_is_a_failed_row_and_its_error_is_cached(tmp_path):
    """An honest failure: two noise-limited UAVs that must swap places in a 0.5 m altitude band
    with 2 flying slots (as in test_cli). The pipeline row carries the InfeasibleScenarioError
    line; a derived scheme then fails with the same line from the cache instead of solving again."""
    fields = {**_tiny_fields(2, 5), "h_max_m": 100.5, "uav_start_m": [[0, 0, 100], [20, 0, 100]],
              "bs_m": [[20, 0, 0], [0, 0, 0]], "p_max_w": 1e-4}
    spec = _spec("pipeline", scenario=Scenario(**fields).to_dict(), settings=sw.Settings().to_dict(),
                 cache_dir=str(tmp_path))
    out = sw.run_task(spec)
    assert out["status"] == "failed" and "\n" not in out["error"]
    assert out["error"].startswith("InfeasibleScenarioError: stage 'fewest slots'")
    derived = sw.run_isolated({**spec, "scheme": "orthogonal"}, 60)
    assert derived["status"] == "failed"
    assert derived["error"] == f"PipelinePrerequisiteError: the pipeline failed on this scenario (cached): {out['error']}"


# ---- the results table -------------------------------------------------------------------------------------


def test_result_table_is_locked_atomic_and_resumable(tmp_path):
    out = tmp_path / "out"
    with sw.ResultTable(out) as table:
        (out / f".{sw.RESULTS_FILE}.999.tmp").write_bytes(b"half a table")
        with pytest.raises(sw.SweepError, match="another sweep is writing to it"):
            sw.ResultTable(out)
        table.put({"task_id": "a", "status": "ok", "sbar_bps_hz": 1.5, "check_ok": True, "K": 2})
        table.put({"task_id": "b", "status": "failed", "error": "boom"})
        table.put({"task_id": "b", "status": "ok", "sbar_bps_hz": 2.0})
        # each row is a part at once; the table is not rewritten per row
        assert sorted(p.name for p in out.iterdir()) == sorted([f".{sw.RESULTS_FILE}.999.tmp", ".lock", sw.PARTS_DIR])
        assert len(list((out / sw.PARTS_DIR).glob("*.parquet"))) == 3
        seen = sw.read_table(out)  # a reader sees the finished rows while the sweep runs
        assert seen.task_id.tolist() == ["a", "b"] and seen.sbar_bps_hz.tolist() == [1.5, 2.0]
        assert table.row("b") == {"task_id": "b", "status": "ok", "outcome": None}
    assert not list((out / sw.PARTS_DIR).iterdir())  # merged when the table closed
    df = sw.read_table(out)
    assert list(df.columns) == list(sw.COLUMN_NAMES)
    assert df.task_id.tolist() == ["a", "b"] and df.status.tolist() == ["ok", "ok"]
    assert pd.read_parquet(out / sw.RESULTS_FILE).equals(df)  # results.parquet alone holds every row
    with sw.ResultTable(out) as again:  # reopened: rows back, the stale temp file gone
        assert again.row("a")["status"] == "ok" and again.row("c") is None and len(again) == 2
        assert not list(out.glob(f".{sw.RESULTS_FILE}.*.tmp"))
    (out / sw.RESULTS_FILE).write_bytes(b"not parquet")
    with pytest.raises(sw.SweepError, match="cannot be read"):
        sw.ResultTable(out)


def test_result_table_merges_parts_in_batches_keeping_places(tmp_path, monkeypatch):
    """Issue 25 item 16: rows are appended as parts and merged every MERGE_EVERY_ROWS rows in one
    streamed rewrite; a replaced row keeps its place; parts a killed sweep left are merged when
    the folder is opened again."""
    monkeypatch.setattr(sw.table, "MERGE_EVERY_ROWS", 3)
    monkeypatch.setattr(sw.table, "MERGE_TIME_FACTOR", 0.0)  # not timed here
    monkeypatch.setattr(sw.table, "MERGE_BATCH_ROWS", 2)  # several batches per merge
    out = tmp_path / "out"
    with sw.ResultTable(out) as table:
        for i in range(7):
            table.put({"task_id": f"t{i}", "status": "failed", "error": "x", "K": i})
        assert pd.read_parquet(out / sw.RESULTS_FILE).task_id.tolist() == [f"t{i}" for i in range(6)]
        assert len(list((out / sw.PARTS_DIR).glob("*.parquet"))) == 1
        table.put({"task_id": "t1", "status": "ok", "K": 10})
    df = pd.read_parquet(out / sw.RESULTS_FILE)
    assert df.task_id.tolist() == [f"t{i}" for i in range(7)] and df.K.tolist() == [0, 10, 2, 3, 4, 5, 6]
    assert df.status.tolist() == ["failed", "ok"] + ["failed"] * 5
    # a sweep killed after writing parts: they are read back (read_table and resume) and merged at open
    table = sw.ResultTable(out)
    table.put({"task_id": "t9", "status": "ok"})
    table.put({"task_id": "t2", "status": "ok"})
    table.close(merge=False)  # as SIGKILL leaves it: two parts, the table as it was
    assert len(pd.read_parquet(out / sw.RESULTS_FILE)) == 7
    assert sw.read_table(out).task_id.tolist() == [f"t{i}" for i in range(7)] + ["t9"]
    with sw.ResultTable(out) as again:
        assert again.row("t9")["status"] == again.row("t2")["status"] == "ok"
        assert not list((out / sw.PARTS_DIR).glob("*.parquet"))
    assert pd.read_parquet(out / sw.RESULTS_FILE).status.tolist()[2] == "ok"


def _foreign_tables(folder: Path) -> dict:
    """Tables a sweep must refuse, by what is wrong with them."""
    return {
        "other columns": pd.DataFrame({"x": [1, 2], "y": ["a", "b"]}),
        "an extra column": pd.DataFrame({"task_id": ["a"], "status": ["ok"], "my_notes": ["keep me"]}),
        "integer task_id": pd.DataFrame({"task_id": [1, 2], "status": ["ok", "ok"]}),
        "float K": pd.DataFrame({"task_id": ["a"], "status": ["ok"], "K": [2.5]}),
        "no status": pd.DataFrame({"task_id": ["a"]}),
        "duplicate task_id": pd.DataFrame({"task_id": ["a", "a"], "status": ["ok", "ok"]}),
    }


@pytest.mark.parametrize("kind", list(_foreign_tables(Path("."))) + ["a folder", "a symlink"])
def test_a_foreign_results_table_is_refused_before_any_task(tmp_path, capsys, test_schemes, kind):
    """Issue 25 item 3: a results.parquet this package did not write (other columns, a task_id of
    another type, ...) is exit 2 with one line before any task runs, and is left byte for byte."""
    from tpc.cli import main

    path = write_sweep(tmp_path, schemes=("_test-raise",), draws=1, grid="p_max_w = [1.0]")
    out = tmp_path / "out"
    out.mkdir()
    table = out / sw.RESULTS_FILE
    if kind == "a folder":
        table.mkdir()
        (table / "part-0.parquet").write_bytes(b"mine")
    elif kind == "a symlink":
        pd.DataFrame({"task_id": ["a"], "status": ["ok"]}).to_parquet(tmp_path / "elsewhere.parquet", index=False)
        table.symlink_to(tmp_path / "elsewhere.parquet")
    else:
        _foreign_tables(tmp_path)[kind].to_parquet(table, index=False)
    before = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("tpc sweep: error: results table") and "move it away" in err, err
    assert "running on" not in captured.out and not (out / sw.CACHE_DIR).exists()  # no task ran
    after = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert {k: v for k, v in after.items() if k.name != sw.LOCK_FILE} == before
    assert not (out / sw.PARTS_DIR).exists()


def test_an_older_table_without_some_columns_is_resumed_and_kept(tmp_path):
    """A table of the sweep's columns with some missing (an older tpc) is ours: resumed, and its
    rows kept with the missing columns as nulls when the parts are merged."""
    out = tmp_path / "out"
    out.mkdir()
    pd.DataFrame({"task_id": ["a", "b"], "status": ["ok", "failed"], "sbar_bps_hz": [1.0, None]}).to_parquet(
        out / sw.RESULTS_FILE, index=False)
    with sw.ResultTable(out) as table:
        assert table.row("a") == {"task_id": "a", "status": "ok", "outcome": None}
        table.put({"task_id": "b", "status": "ok", "sbar_bps_hz": 2.0})
    df = sw.read_table(out)
    assert list(df.columns) == list(sw.COLUMN_NAMES)
    assert df.task_id.tolist() == ["a", "b"] and df.sbar_bps_hz.tolist() == [1.0, 2.0]


def _constant_table(path: Path, rows: int, text_chars: int) -> None:
    """``rows`` equal rows in the sweep's schema, the JSON columns ``text_chars`` long each:
    dictionary-encoded, so a few MB on disk for gigabytes of text once decoded."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    index = pa.array(np.zeros(rows, dtype=np.int32))
    values = {"string": None, "int64": pa.array([1], pa.int64()), "float64": pa.array([1.5]),
              "bool": pa.array([True])}
    cols = []
    for name, kind in sw.COLUMNS:
        value = values[kind] if kind != "string" else pa.array(
            ["ok" if name == "status" else "x" * (text_chars if name.endswith("_json") else 16)])
        cols.append(pa.DictionaryArray.from_arrays(index, value))
    pq.write_table(pa.Table.from_arrays(cols, names=list(sw.COLUMN_NAMES)), path, store_schema=False)


def test_a_table_beyond_the_row_bound_is_refused_from_its_footer(tmp_path, capsys):
    """Issue 25 item 16: 2 M constant rows in the sweep's schema (about 1.5 MB on disk) are refused
    (exit 2, one line) from the footer's row count, without decoding them; the table is untouched."""
    from tpc.cli import main

    path = write_sweep(tmp_path, schemes=("pipeline",), draws=1, grid="p_max_w = [1.0]")
    out = tmp_path / "out"
    out.mkdir()
    _constant_table(out / sw.RESULTS_FILE, 2_000_000, 64)
    before = (out / sw.RESULTS_FILE).read_bytes()
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"more than the {sw.MAX_TABLE_ROWS}" in err and "2000000 rows" in err, err
    assert (out / sw.RESULTS_FILE).read_bytes() == before


_OPEN_A_LARGE_TABLE = """
import json, os, sys
from tpc import sweep as sw


def peak_kib():  # this image's peak RSS (ru_maxrss would count the forking parent's too)
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:"))


out = sys.argv[1]
stamp = os.stat(os.path.join(out, sw.RESULTS_FILE))
with sw.ResultTable(out) as table:
    opened = peak_kib()
    for i in range(3):
        table.put({"task_id": f"new{i}", "status": "ok"})
    now = os.stat(os.path.join(out, sw.RESULTS_FILE))
    rewritten = (now.st_ino, now.st_mtime_ns) != (stamp.st_ino, stamp.st_mtime_ns)
    rows = len(table)
print(json.dumps({"opened_kib": opened, "closed_kib": peak_kib(),
                  "rewritten_per_row": rewritten, "rows": rows}))
"""


def test_a_large_table_is_resumed_in_bounded_memory_and_never_rewritten_per_row(tmp_path):
    """Issue 25 item 16: 100 000 rows whose text would be about 1 GB decoded: opening reads only
    the resume columns, a finished row does not rewrite the table, and the merge at close streams
    (peak memory well under what decoding the table would take)."""
    out = tmp_path / "out"
    out.mkdir()
    _constant_table(out / sw.RESULTS_FILE, 100_000, 2_000)
    ids = pd.read_parquet(out / sw.RESULTS_FILE, columns=["task_id"])
    assert ids.task_id.nunique() == 1
    # a valid table has unique ids: give each row its own (a rewrite of that one column)
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pq.read_table(out / sw.RESULTS_FILE, read_dictionary=[c for c, k in sw.COLUMNS if k == "string"])
    t = t.set_column(0, "task_id", pa.array([f"{i:016x}" for i in range(t.num_rows)]))
    pq.write_table(t, out / sw.RESULTS_FILE, store_schema=False)
    del t
    done = subprocess.run([sys.executable, "-c", _OPEN_A_LARGE_TABLE, str(out)], cwd=REPO, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["rows"] == 100_003 and not got["rewritten_per_row"]
    decoded_mib = 100_000 * 5 * 2_000 / 2**20  # the five JSON columns alone
    assert got["opened_kib"] / 1024 < decoded_mib / 2 and got["closed_kib"] / 1024 < decoded_mib / 2, got
    final = pq.ParquetFile(out / sw.RESULTS_FILE)
    assert final.metadata.num_rows == 100_003
    tail = final.read_row_group(final.metadata.num_row_groups - 1, columns=["task_id"]).column(0).to_pylist()
    assert tail[-3:] == ["new0", "new1", "new2"]


# ---- whole sweeps on dask ---------------------------------------------------------------------------------


def test_local_cluster_sweep_records_rows_verdicts_and_failures(tmp_path, test_schemes):
    path = write_sweep(tmp_path, schemes=("pipeline", "initial", "orthogonal", "_test-raise"))
    tasks = sw.load_sweep(path).tasks()
    assert len(tasks) == 6 * 4
    log = io.StringIO()
    rc = sw.run_sweep(path, tmp_path / "out", workers=2, stream=log)
    assert rc == 1, log.getvalue()  # completed, but the injected failures are rows
    df = sw.read_table(tmp_path / "out")
    assert len(df) == len(tasks) and df.task_id.is_unique
    assert set(df.task_id) == {t.task_id for t in tasks}
    real = df[df.scheme != "_test-raise"]
    assert (real.status == "ok").all(), real[real.status != "ok"].error.tolist()
    assert real.check_ok.notna().all() and real.worst_violation.notna().all()
    assert real[real.scheme != "initial"].check_ok.all()  # returned solutions passed the checker
    assert (real.sbar_bps_hz > 0).all() and (real.K == 2).all() and (real.N == 21).all()
    assert set(real.draw) == {0, 1, 2} and set(real.p_max_w) == {0.1, 1.0}
    assert set(real[real.scheme != "pipeline"].pipeline_source) <= {"cache", "computed"}
    for row in real.itertuples():
        assert json.loads(row.stages_json) and len(json.loads(row.bs_m_json)) == 2
        assert Scenario(**json.loads(row.scenario_json)).p_max_w == row.p_max_w
    bad = df[df.scheme == "_test-raise"]
    assert (bad.status == "failed").all() and bad.sbar_bps_hz.isna().all()
    assert all(e.startswith("RuntimeError: injected failure") and "\n" not in e for e in bad.error)
    out = log.getvalue()
    assert f"[{len(tasks)}/{len(tasks)}]" in out and "ETA" in out and "6 failed" in out
    assert f"{len(tasks) - 6} ok, 6 failed, 0 timeout" in out

    log = io.StringIO()  # rerun: nothing to do
    assert sw.run_sweep(path, tmp_path / "out", stream=log) == 1
    assert f"{len(tasks)} already in" in log.getvalue() and "0 to run" in log.getvalue()
    before = sw.read_table(tmp_path / "out").set_index("task_id")
    log = io.StringIO()  # --retry-failed: the failed rows are rerun and replaced, the rest untouched
    assert sw.run_sweep(path, tmp_path / "out", retry_failed=True, workers=1, stream=log) == 1
    assert f"{len(tasks) - 6} already in" in log.getvalue()
    after = sw.read_table(tmp_path / "out").set_index("task_id")
    assert after.index.is_unique and set(after.index) == set(before.index)
    ok = before.status == "ok"
    pd.testing.assert_frame_equal(after[ok.reindex(after.index)], before[ok], check_like=True)


def _sweep_cmd(path: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "tpc.sweep", str(path), "--out", str(out), "--workers", "2"]


def _rows(out: Path) -> pd.DataFrame | None:
    return sw.read_table(out) if out.is_dir() else None


def test_killed_sweep_resumes_without_lost_or_duplicated_rows(tmp_path, test_schemes):
    gate = tmp_path / "gate"
    env = {**os.environ, sw.SCHEME_MODULES_ENV: sweep_faults.MODULE, sweep_faults.GATE_ENV: str(gate)}
    # 2 scenarios x (pipeline, initial) + one task per scenario that waits for the gate file: the
    # first run cannot finish, so the kill always lands mid-sweep.
    path = write_sweep(tmp_path, schemes=("pipeline", "initial", "_test-wait"), grid="p_max_w = [1.0]",
                       draws=2)
    tasks = sw.load_sweep(path).tasks()
    out = tmp_path / "out"
    proc = subprocess.Popen(_sweep_cmd(path, out), cwd=REPO, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 300  # a safety net against a hang, not a timing assertion
        while time.monotonic() < deadline and proc.poll() is None:
            df = _rows(out)
            if df is not None and len(df) >= 1:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stdout.read().decode()
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    killed = sw.read_table(out)
    assert len(killed) >= 1 and killed.task_id.is_unique
    assert "_test-wait" not in set(killed.scheme)  # the gate was closed

    gate.write_text("open")
    done = subprocess.run(_sweep_cmd(path, out), cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{len(killed)} already in" in done.stdout
    final = sw.read_table(out)
    assert len(final) == len(tasks) == 6 and final.task_id.is_unique
    assert set(final.task_id) == {t.task_id for t in tasks}
    assert (final.status == "ok").all(), final.error.tolist()
    # rows finished before the kill were kept as they were, not recomputed
    kept = final.set_index("task_id").loc[killed.task_id, "finished_at"]
    assert kept.tolist() == killed.finished_at.tolist()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def external_cluster():
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.is_file():
        pytest.skip("the 'dask' command is not installed next to this Python")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = []
    procs = []
    try:
        for args in (["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                     ["worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                      "--host", "127.0.0.1"]):
            log = open(os.devnull, "wb")
            logs.append(log)
            procs.append(subprocess.Popen([str(dask_cli), *args], cwd=REPO, stdout=log, stderr=log,
                                          start_new_session=True))
        import distributed

        with distributed.Client(address, timeout="60s") as client:
            client.wait_for_workers(1, timeout=60)
        yield address, procs
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for log in logs:
            log.close()


def test_external_scheduler_is_used_and_left_unchanged(tmp_path, external_cluster):
    import distributed

    address, procs = external_cluster
    path = write_sweep(tmp_path, schemes=("pipeline", "orthogonal"), draws=2, grid="p_max_w = [1.0]")
    log = io.StringIO()
    rc = sw.run_sweep(path, tmp_path / "out", scheduler=address, stream=log)
    assert rc == 0, log.getvalue()
    assert f"the cluster at {address}: 1 worker(s)" in log.getvalue()
    df = sw.read_table(tmp_path / "out")
    assert len(df) == 4 and (df.status == "ok").all() and df.check_ok.all()
    assert df.worker.nunique() == 1
    assert all(p.poll() is None for p in procs)  # the scheduler and worker still run
    with distributed.Client(address, timeout="30s") as client:
        assert len(client.scheduler_info()["workers"]) == 1


# ---- command line -----------------------------------------------------------------------------------------


def test_add_parser_and_run_exit_codes(tmp_path, capsys):
    ap = argparse.ArgumentParser(prog="tpc")
    sub = ap.add_subparsers(dest="command")
    sw.add_parser(sub)
    args = ap.parse_args(["sweep", "s.toml", "--out", "d", "--scheduler", "tcp://127.0.0.1:1"])
    assert args.sweep == Path("s.toml") and args.out == Path("d") and args.workers is None
    assert sw.run(ap.parse_args(["sweep", "s.toml", "--out", "d", "--scheduler", "x", "--workers", "2"])) == 2
    assert "--workers applies to the embedded LocalCluster only" in capsys.readouterr().err
    bad = write_sweep(tmp_path, draws=0)
    assert sw.run(ap.parse_args(["sweep", str(bad), "--out", str(tmp_path / "o")])) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tpc sweep: error: sweep file") and "'sweep.draws'" in err and "\n" not in err
    assert not (tmp_path / "o").exists()  # nothing is created for a bad sweep file
    with pytest.raises(SystemExit) as exc:
        sw.main(["--help"])
    assert exc.value.code == 0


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


def test_base_scenario_settings_apply_under_the_sweeps_own(tmp_path):
    """The base scenario file's [settings] are the sweep's defaults; the sweep's [settings] win."""
    path = write_sweep(tmp_path, settings="[settings]\nsca_max_iter = 7\n")
    (tmp_path / "base.toml").write_text(BASE + "\n[settings]\nsca_max_iter = 3\nhover_max_iter = 4\n")
    loaded = sw.load_sweep(path)
    assert (loaded.settings.sca_max_iter, loaded.settings.hover_max_iter) == (7, 4)
    (tmp_path / "base.toml").write_text(BASE + "\n[settings]\nhover_max_iter = 0\n")
    with pytest.raises(sw.SweepError, match=r"'sweep.base'.*\[settings\]: setting 'hover_max_iter' = 0"):
        sw.load_sweep(path)


def test_sweep_file_with_byte_order_mark_loads(tmp_path):
    path = write_sweep(tmp_path)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    (tmp_path / "base.toml").write_bytes(b"\xef\xbb\xbf" + (tmp_path / "base.toml").read_bytes())
    assert sw.load_sweep(path).name == "t"


# ---- task ids that survive new fields, and the source hash ---------------------------------------------


def _with_field(cls, name, default):
    """``cls`` with one more field ``name`` (a default): what adding a setting does to the code."""
    import dataclasses

    params = cls.__dataclass_params__
    return dataclasses.make_dataclass(cls.__name__, [(name, type(default), dataclasses.field(default=default))],
                                      bases=(cls,), frozen=params.frozen, kw_only=True)


def test_a_new_field_with_a_default_leaves_task_ids_unchanged(tmp_path, monkeypatch):
    import tpc.model.setting_specs

    monkeypatch.setitem(tpc.model.setting_specs.SPECS, "dummy_tolerance", tpc.model.setting_specs.SPECS["sca_tol"])  # its rule
    s = sw.load_sweep(write_sweep(tmp_path))
    task = s.tasks()[0]
    sc = Scenario(**task.scenario)
    assert task.task_id == sw.task_id(s.name, sc, task.scheme, s.settings)
    Wider = _with_field(sw.Settings, "dummy_tolerance", 0.5)
    wider = Wider(**s.settings.to_dict())
    assert "dummy_tolerance" in wider.to_dict()
    assert sw.task_id(s.name, sc, task.scheme, wider) == task.task_id
    # ... while a setting that differs from its default, in the old or the new field, is part of the id
    assert sw.task_id(s.name, sc, task.scheme, Wider(**s.settings.to_dict(), dummy_tolerance=0.25)) != task.task_id
    assert sw.task_id(s.name, sc, task.scheme, s.settings.replace(sca_max_iter=6)) != task.task_id
    assert sw.task_id(s.name, sc, task.scheme, s.settings.replace(sca_max_iter=sw.Settings().sca_max_iter)) \
        != task.task_id  # sca_max_iter = 5 in the sweep file; the default is another task
    WiderScenario = _with_field(Scenario, "dummy_margin_m", 0.0)
    assert sw.task_id(s.name, WiderScenario(**task.scenario), task.scheme, s.settings) == task.task_id
    assert sw.defining_fields(s.settings) == {"sca_max_iter": 5, "hover_max_iter": 10}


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
SWEEP_TASK_NOT_HASHED = {"core/storage.py": "atomic writes of the pipeline cache", "core/exits.py": "exit codes, CLI text"}


@pytest.mark.parametrize("what", ["solve", "sweep task"])
def test_source_hash_covers_every_module_a_solve_imports(what):
    """A solve (every scheme; in a fresh interpreter) imports only modules in
    tpc.io.results.solver_source_files, the replication cache's hash; a sweep task only modules in
    the sweep's hash (solver + tpc/sweep/) or the short list above. A new module is hashed unless
    it is named in tpc.io.results.NON_SOLVER_MODULES, so this fails when a solver module is listed
    there (or when a solve starts to import output code)."""
    from tpc.io.results import solver_source_files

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


_FILL_UNDER_A_FILE_SIZE_LIMIT = """
import hashlib, resource, sys
from tpc import sweep as sw
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[2]), int(sys.argv[2])))
try:
    with sw.ResultTable(sys.argv[1]) as table:
        for i in range(60):
            table.put({"task_id": f"x{i:02d}", "status": "failed",
                       "error": hashlib.sha256(str(i).encode()).hexdigest() * 4})  # incompressible
except sw.SweepError as exc:
    print(exc)
    sys.exit(2)
"""


def test_a_merge_that_cannot_be_written_keeps_every_row_as_parts(tmp_path):
    """Fault injection (issue 25): under a file-size limit that lets each one-row part (~11 KB)
    through but not the merged table (~16 KB: each row's error is 256 incompressible characters),
    the sweep's close is one SweepError line (exit 2), the parts stay and the next open merges all
    60 rows."""
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-c", _FILL_UNDER_A_FILE_SIZE_LIMIT, str(out), "13312"], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "cannot be rewritten" in done.stdout and "merged by the next sweep" in done.stdout
    assert len(done.stdout.strip().splitlines()) == 1
    assert not (out / sw.RESULTS_FILE).exists() and not list(out.rglob("*.tmp"))
    assert len(list((out / sw.PARTS_DIR).glob("*.parquet"))) == 60
    assert sw.read_table(out).task_id.tolist() == [f"x{i:02d}" for i in range(60)]
    with sw.ResultTable(out) as table:
        assert len(table) == 60
    assert pd.read_parquet(out / sw.RESULTS_FILE).task_id.tolist() == [f"x{i:02d}" for i in range(60)]
    assert not list((out / sw.PARTS_DIR).glob("*.parquet"))


def test_objective_axis_ids_rows_and_values(tmp_path):
    """[sweep] objectives (model §10): every scheme runs under each objective; a sum task keeps the
    id it had without the axis; a max-min row serves every UAV at least as well as the sum row's
    smallest UAV, and its objective_value is the min of the exact average rates; an unknown
    objective is a one-line error naming the field."""
    plain = sw.load_sweep(write_sweep(tmp_path, schemes=("pipeline", "orthogonal"), draws=1, grid=None))
    axis = sw.load_sweep(write_sweep(tmp_path, schemes=("pipeline", "orthogonal"), draws=1, grid=None,
                                     extra_sweep='objectives = ["sum", "max-min"]', file="axis.toml"))
    ids_plain = {t.task_id for t in plain.tasks()}
    tasks = axis.tasks()
    assert len(tasks) == 4 and ids_plain <= {t.task_id for t in tasks}
    assert {t.objective for t in tasks if t.task_id in ids_plain} == {"sum"}
    spec = _spec("pipeline", cache_dir=str(tmp_path))
    rows = {(s, o): sw.execute({**spec, "scheme": s, "objective": o}) for s in ("pipeline", "orthogonal")
            for o in ("sum", "max-min")}
    for (s, o), row in rows.items():
        assert row["check_ok"], (s, o)
    assert rows["pipeline", "max-min"]["min_rate_bps_hz"] >= rows["pipeline", "sum"]["min_rate_bps_hz"] - 1e-9
    assert rows["pipeline", "max-min"]["objective_value"] == pytest.approx(rows["pipeline", "max-min"]["min_rate_bps_hz"])
    assert rows["pipeline", "sum"]["objective_value"] == pytest.approx(rows["pipeline", "sum"]["sbar_bps_hz"])
    assert rows["orthogonal", "max-min"]["min_rate_bps_hz"] >= rows["orthogonal", "sum"]["min_rate_bps_hz"] - 1e-9
    with pytest.raises(sw.SweepError, match="sweep.objectives"):
        sw.load_sweep(write_sweep(tmp_path, extra_sweep='objectives = ["fairest"]', file="bad.toml"))


def _report_table(rng) -> pd.DataFrame:
    """A synthetic sweep table: two sweeps on the same 4 layouts (their scenarios' names differ),
    pipeline / orthogonal / initial in one, joint in the other, under two P_max; one failed row and
    one checker-violating initial row."""
    rows = []
    for P in (0.5, 1.0):
        for d in range(4):
            layout = {"slots": 21, "p_max_w": P, "bs_m": [[d, 0, 0]]}
            for sweep, scheme in (("a", "pipeline"), ("a", "orthogonal"), ("a", "initial"), ("b", "joint")):
                status = "failed" if (scheme == "orthogonal" and d == 3 and P == 1.0) else "ok"
                rows.append({"task_id": f"{sweep}{scheme}{P}{d}", "sweep": sweep, "scheme": scheme, "status": status,
                             "K": 2, "N": 21, "p_max_w": P, "draw": d, "objective": "sum",
                             "scenario_json": json.dumps({"name": f"{sweep}/draw-{d}", **layout}),
                             "check_ok": None if status != "ok" else not (scheme == "initial" and d == 0),
                             "sbar_bps_hz": None if status != "ok" else float(rng.uniform(2, 9)),
                             "wall_time_s": float(rng.uniform(0.1, 2)), "outcome": "ok"})
    return pd.DataFrame(rows)


def test_sweep_report_writes_the_table_and_figures_for_any_reference(tmp_path, capsys):
    """Issue 27, item 5: ``tpc sweep-report DIR [--reference SCHEME]`` (replication.fig_sweep
    worked on any table but was offered nowhere and fixed its reference to the pipeline): the
    summary pairs layouts across sweeps, only usable rows count, the figures are PNGs."""
    from tpc.cli import main
    from tpc.sweep import report

    df = _report_table(np.random.default_rng(3))
    folder = tmp_path / "sweep"
    folder.mkdir()
    df.to_parquet(folder / sw.RESULTS_FILE, index=False)
    assert main(["sweep-report", str(folder), "--reference", "joint"]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines()[0].split()[:4] == ["objective", "scheme", "rows", "usable"]
    summary = pd.read_csv(folder / "report" / report.SUMMARY_CSV)
    assert list(summary.columns) == list(report.SUMMARY_COLUMNS)
    rows = summary.set_index("scheme")
    assert rows.loc["orthogonal", "rows"] == 8 and rows.loc["orthogonal", "usable"] == 7
    assert rows.loc["initial", "left_out"] == 2  # the checker-violating rows (two P_max)
    good = df[(df.status == "ok") & df.check_ok.fillna(False).astype(bool)]
    for scheme in ("pipeline", "orthogonal", "initial"):
        ref = good[good.scheme == "joint"].set_index(["p_max_w", "draw"]).sbar_bps_hz
        other = good[good.scheme == scheme].set_index(["p_max_w", "draw"]).sbar_bps_hz
        both = pd.concat([ref, other], axis=1, join="inner").dropna()
        gains = 100.0 * (both.iloc[:, 0] / both.iloc[:, 1] - 1.0)
        assert rows.loc[scheme, "paired_with_reference"] == len(gains)
        assert rows.loc[scheme, "reference_gain_median_pct"] == pytest.approx(float(np.median(gains)), rel=1e-12)
        assert rows.loc[scheme, "sbar_median_bps_hz"] == pytest.approx(float(other.median()), rel=1e-12)
    assert np.isnan(rows.loc["joint", "reference_gain_median_pct"])
    names = sorted(p.name for p in (folder / "report").iterdir())
    assert names == ["summary.csv", "sweep_gain.png", "sweep_sbar_cdf.png", "sweep_sbar_vs_pmax.png"]
    for name in names[1:]:
        assert (folder / "report" / name).read_bytes().startswith(b"\x89PNG")
    assert "reference joint" in err
    # the default reference is the pipeline; a table file works as well as its folder
    assert main(["sweep-report", str(folder / sw.RESULTS_FILE), "--out", str(tmp_path / "r2")]) == 0
    capsys.readouterr()
    assert pd.read_csv(tmp_path / "r2" / report.SUMMARY_CSV).set_index("scheme").loc["joint", "paired_with_reference"] == 8
    for argv, needle in ((["--reference", "seed"], "option '--reference seed'"), ([], "no results.parquet")):
        target = folder if argv else tmp_path / "r2"
        assert main(["sweep-report", str(target), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, err


def test_sweep_report_lives_in_the_installed_package():
    """The command must work from an installed tpc: tpc/ never imports ``replication``, and
    replication.fig_sweep draws its figures with tpc.sweep.report's functions."""
    import ast

    from replication import fig_sweep
    from tpc.sweep import report

    for f in sorted((REPO / "tpc").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n == "replication" or n.startswith("replication.") for n in names), f
    assert fig_sweep.usable is report.usable and fig_sweep.SCHEME_COLOURS is report.SCHEME_COLOURS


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


# ---- warm task processes (issue 27, item 7) ---------------------------------------------------------------


def test_tasks_fork_from_one_warm_process_each_in_a_process_of_its_own(test_schemes):
    """Each task runs in a new child of the worker's warm process, which imported the solver once;
    a task's crash, its hang (killed at its timeout) or its state do not reach the next task;
    another environment gets another warm process; warm=False is a fresh interpreter."""
    first = sw.run_isolated(_spec("_test-whoami"), 60)
    second = sw.run_isolated(_spec("_test-whoami"), 60)
    assert first["status"] == second["status"] == "ok", (first, second)
    warm = first["ppid"]
    assert second["ppid"] == warm != os.getpid() and first["pid"] != second["pid"]
    assert first["preloaded"] and second["leak"] is None  # the solver was imported; nothing leaked
    assert sw.run_isolated(_spec("_test-exit"), 60)["error"].startswith("task process exited with code 3")
    assert sw.run_isolated(_spec("_test-hang"), 1.5)["status"] == "timeout"
    after = sw.run_isolated(_spec("_test-whoami"), 60)
    assert after["status"] == "ok" and after["ppid"] == warm and after["leak"] is None
    os.environ["TPC_SWEEP_TEST_OTHER"] = "1"
    try:
        other = sw.run_isolated(_spec("_test-whoami"), 60)
    finally:
        del os.environ["TPC_SWEEP_TEST_OTHER"]
    assert other["status"] == "ok" and other["ppid"] != warm  # a warm process of the new environment
    fresh = sw.run_isolated(_spec("_test-whoami"), 60, warm=False)
    assert fresh["status"] == "ok" and fresh["ppid"] == os.getpid() and not fresh["preloaded"]


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def test_a_killed_worker_takes_its_warm_process_and_task_along(tmp_path):
    """SIGKILL of the process that runs tasks (a dask worker) while a task hangs: its warm
    process and that task's process are gone soon after (each has the parent-death signal)."""
    code = ("from tests.test_sweep import _spec; from tpc import sweep as sw; "
            "print(sw.run_isolated(_spec('_test-hang'), 600))")
    env = {**os.environ, sw.SCHEME_MODULES_ENV: sweep_faults.MODULE}
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120  # a safety net, not a timing assertion
        tree: list[int] = []
        while time.monotonic() < deadline and len(tree) < 2:
            warm = _children(proc.pid)
            tree = warm + [c for w in warm for c in _children(w)]
            time.sleep(0.1)
        assert len(tree) == 2, tree  # the warm process and the hanging task
    finally:
        proc.kill()
        proc.wait()

    def alive(pid: int) -> bool:
        try:
            return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
        except (OSError, IndexError):
            return False

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and any(alive(p) for p in tree):
        time.sleep(0.1)
    left = [p for p in tree if alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return ""


def test_sigterm_of_a_sweep_ends_its_workers_warm_processes_and_tasks(tmp_path):
    """SIGTERM of `tpc sweep` while its tasks hang: it exits 130, and every process it started
    (dask workers, their warm processes, the tasks forked from them) is gone soon after."""
    from tests.test_faults import _alive, _descendants

    path = write_sweep(tmp_path, schemes=("_test-hang",), grid="p_max_w = [1.0, 2.0]", draws=1)
    env = {**os.environ, sw.SCHEME_MODULES_ENV: sweep_faults.MODULE}
    proc = subprocess.Popen([sys.executable, "-m", "tpc.sweep", str(path), "--out", str(tmp_path / "o"),
                             "--workers", "2"], cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 180  # a safety net, not a timing assertion
        seen: list[int] = []
        while time.monotonic() < deadline and proc.poll() is None:
            seen = _descendants(proc.pid)
            hanging = [p for p in seen if "s.server_main()" in _cmdline(p) and _descendants(p)]
            if len(hanging) == 2:  # both warm processes have a task (their child) running
                break
            time.sleep(0.2)
        assert proc.poll() is None and len(hanging) == 2, (seen, hanging)
        seen = _descendants(proc.pid)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and any(_alive(p) for p in seen):
        time.sleep(0.2)
    left = [p for p in seen if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, left
