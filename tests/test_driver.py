"""Whole sweeps on dask (tpc.sweep.driver): a LocalCluster run, kill and resume, an external scheduler."""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests import sweep_faults
from tests.helpers import REPO_ROOT as REPO
from tests.helpers import SEED_K4
from tests.helpers import write_sweep
from tpc import sweep as sw
from tpc.model.scenario import Scenario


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


def test_stale_settings_are_the_result_settings_both_know_that_differ():
    from tpc.model.settings import Settings
    from tpc.sweep.driver import stale_settings

    now = json.loads(json.dumps(Settings().to_dict()))
    old = {**now, "sca_tol": 1e-3, "candidate_workers": 7, "a_removed_setting": 1}
    del old["objective_met_start"]  # a setting the row predates
    assert stale_settings(json.dumps(old), now) == ["sca_tol"]  # workers choose where, not what
    assert stale_settings(json.dumps(now), now) == [] and stale_settings(None, now) == []
    three = json.dumps({**now, "hover_candidates": 3})  # before the auto default, 3 was written out
    big = now["parallel_min_k"]
    assert stale_settings(three, now, K=4) == [] and stale_settings(three, now, K=big) == ["hover_candidates"]
    assert stale_settings(three, now) == ["hover_candidates"]  # without K: as written


def test_a_row_older_than_a_setting_ran_at_its_former_default_where_it_acts():
    """tpc.model.settings.FORMER_DEFAULTS: a row that predates objective_jump (on by default since
    2026-12-22, acting under max-min in the objective stage) ran without the jump, so today's
    default makes it stale, but only for a max-min row of a scheme that runs the objective stage;
    a row that states the setting is compared as written."""
    from tpc.model.settings import FORMER_DEFAULTS, Settings
    from tpc.sweep.driver import stale_settings

    now = json.loads(json.dumps(Settings().to_dict()))
    former, objectives = FORMER_DEFAULTS["objective_jump"]
    assert now["objective_jump"] != former and objectives == ("max-min",)
    old = json.dumps({k: v for k, v in now.items() if k != "objective_jump"})
    assert stale_settings(old, now, 4, "max-min", "joint") == ["objective_jump"]
    assert stale_settings(old, now, 4, "max-min", "pipeline") == ["objective_jump"]  # its answer goes on to the stage
    assert stale_settings(old, now, 4, "sum", "joint") == []  # the jump does not act under the sum
    assert stale_settings(old, now, 4, "max-min", "orthogonal") == []  # TDMA poses max-min itself: no stage
    assert stale_settings(old, now) == []  # without the row's objective and scheme: left out, as before
    assert stale_settings(json.dumps(now), now, 4, "max-min", "joint") == []


def test_a_resumed_sweep_reruns_rows_older_than_a_former_default_with_rerun_stale(tmp_path):
    """A kept max-min row of the default scheme without objective_jump in its settings_json (a
    row older than the setting) is named stale and, with --rerun-stale, re-solved; the sum row and
    TDMA's max-min row beside it are kept as they are."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = write_sweep(tmp_path, schemes=("joint", "orthogonal"), draws=1, grid="p_max_w = [1.0]",
                       extra_sweep='objectives = ["sum", "max-min"]')
    out = tmp_path / "out"
    assert sw.run_sweep(path, out, workers=1, stream=io.StringIO()) == 0
    table = pq.read_table(out / sw.RESULTS_FILE)
    settings = [json.dumps({k: v for k, v in json.loads(t).items() if k != "objective_jump"}, sort_keys=True)
                for t in table.column("settings_json").to_pylist()]  # every row as if older than the setting
    i = table.schema.get_field_index("settings_json")
    pq.write_table(table.set_column(i, table.schema.field(i), pa.array(settings, pa.string())), out / sw.RESULTS_FILE)
    before = sw.read_table(out).set_index("task_id")

    log = io.StringIO()
    assert sw.run_sweep(path, out, workers=1, stream=log) == 0
    assert "note: 1 of the rows were computed with other settings than this sweep runs today (objective_jump" in log.getvalue()
    log = io.StringIO()
    assert sw.run_sweep(path, out, workers=1, rerun_stale=True, stream=log) == 0
    assert "3 already in" in log.getvalue() and "1 to run" in log.getvalue()
    after = sw.read_table(out).set_index("task_id")
    rerun = after.index[(after.scheme == "joint") & (after.objective == "max-min")]
    assert len(rerun) == 1 and "objective_jump" in json.loads(after.loc[rerun[0], "settings_json"])
    kept = after.index.difference(rerun)
    assert (after.loc[kept, "settings_json"] == before.loc[kept, "settings_json"]).all()


def test_a_resumed_sweep_names_rows_of_other_settings_and_reruns_them_on_request(tmp_path):
    """A row whose recorded settings differ from the sweep's today keeps its task id (an older
    default: ids leave defaults out); resuming names it in a note and keeps it, --rerun-stale
    re-solves it and replaces its row, and the next resume says nothing."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = write_sweep(tmp_path, schemes=("pipeline",), draws=2, grid="p_max_w = [1.0]")
    out = tmp_path / "out"
    assert sw.run_sweep(path, out, workers=1, stream=io.StringIO()) == 0
    table = pq.read_table(out / sw.RESULTS_FILE)
    settings = table.column("settings_json").to_pylist()
    older = json.loads(settings[0])
    older["sca_tol"] = older["sca_tol"] * 10  # as if computed under another default
    settings[0] = json.dumps(older, sort_keys=True)
    i = table.schema.get_field_index("settings_json")
    pq.write_table(table.set_column(i, table.schema.field(i), pa.array(settings, pa.string())), out / sw.RESULTS_FILE)

    log = io.StringIO()
    assert sw.run_sweep(path, out, workers=1, stream=log) == 0
    assert "2 already in" in log.getvalue() and "0 to run" in log.getvalue()
    assert "note: 1 of the rows were computed with other settings than this sweep runs today (sca_tol" in log.getvalue()
    assert "kept; --rerun-stale re-solves them" in log.getvalue()
    log = io.StringIO()
    assert sw.run_sweep(path, out, workers=1, rerun_stale=True, stream=log) == 0
    assert "1 already in" in log.getvalue() and "1 to run" in log.getvalue() and "rerunning them" in log.getvalue()
    df = sw.read_table(out)
    assert len(df) == 2 and df.settings_json.nunique() == 1 and df.task_id.is_unique
    log = io.StringIO()
    assert sw.run_sweep(path, out, workers=1, stream=log) == 0
    assert "note:" not in log.getvalue() and "0 to run" in log.getvalue()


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


@pytest.mark.parametrize("workers", [0, -3, 10**3, 10**6])
def test_sweep_workers_beyond_a_sane_multiple_of_the_cores_are_refused(reliability, tmp_path, capsys, workers):
    from tpc.cli import main

    (tmp_path / "s.toml").write_text(SEED_K4.read_text())
    (tmp_path / "w.toml").write_text('[sweep]\nname = "w"\nbase = "s.toml"\nschemes = ["pipeline"]\n')
    assert main(["sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o"), "--workers", str(workers)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--workers" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()
    reliability("[12.6] sweep --workers 0, negative, 1000, 1e6", "refused (exit 2), no process started")


class _Listener:
    """A TCP listener on loopback that accepts and then is silent, or answers like an HTTP server."""

    def __init__(self, kind: str):
        import socket
        import threading

        self.kind = kind
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.conns = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.kind == "http":
                c.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nhi")
            elif self.kind == "close":
                c.close()

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("kind", ["silent", "http", "close", "garbage", "unreachable", "no port"])
def test_scheduler_that_is_not_dask_fails_fast(reliability, tmp_path, capsys, monkeypatch, kind):
    """--scheduler at a silent listener, an HTTP server, a closing one, a malformed or unreachable
    address: one line, exit 2, within the connect timeout (1 s here), never a hang or a
    multi-exabyte allocation."""
    from tpc import sweep as sw
    from tpc.cli import main

    monkeypatch.setattr(sw.driver, "CONNECT_TIMEOUT_S", 1.0)
    listener = _Listener(kind) if kind in ("silent", "http", "close") else None
    address = {"garbage": "garbage", "no port": "tcp://127.0.0.1", "unreachable": "tcp://127.0.0.1:1"}.get(
        kind, f"tcp://127.0.0.1:{listener.port if listener else 0}")
    (tmp_path / "s.toml").write_text(SEED_K4.read_text())
    (tmp_path / "w.toml").write_text('[sweep]\nname = "w"\nbase = "s.toml"\nschemes = ["pipeline"]\n')
    t0 = time.perf_counter()
    try:
        code = main(["sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o"), "--scheduler", address])
    finally:
        if listener:
            listener.close()
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "scheduler" in err, err
    assert elapsed < 30.0  # a generous bound: it used to hang until killed
    reliability("[12.6] --scheduler silent, HTTP, closing, garbage, unreachable", "exit 2 within the connect timeout")
