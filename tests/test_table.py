"""The sweep's Parquet table (tpc.sweep.table): locked, atomic, resumable, bounded; a foreign table is refused."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers import REPO_ROOT as REPO
from tests.helpers import write_sweep
from tpc import sweep as sw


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
        assert table.row("b") == {"task_id": "b", "status": "ok", "outcome": None, "settings_json": None}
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
        assert table.row("a") == {"task_id": "a", "status": "ok", "outcome": None, "settings_json": None}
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
