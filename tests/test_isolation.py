"""Task processes (tpc.sweep.isolation): a timeout, a crash or a bad spec is a one-line row; tasks fork
from one warm process each, in a process of their own, and die with their worker."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests import sweep_faults
from tests.helpers import REPO_ROOT as REPO
from tests.helpers import children as _children
from tests.helpers import cmdline as _cmdline
from tests.helpers import sweep_task_spec as _spec
from tests.helpers import write_sweep
from tpc import sweep as sw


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


def test_a_killed_worker_takes_its_warm_process_and_task_along(tmp_path):
    """SIGKILL of the process that runs tasks (a dask worker) while a task hangs: its warm
    process and that task's process are gone soon after (each has the parent-death signal)."""
    code = ("from tests.helpers import sweep_task_spec as _spec; from tpc import sweep as sw; "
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


def test_sigterm_of_a_sweep_ends_its_workers_warm_processes_and_tasks(tmp_path):
    """SIGTERM of `tpc sweep` while its tasks hang: it exits 130, and every process it started
    (dask workers, their warm processes, the tasks forked from them) is gone soon after."""
    from tests.helpers import alive as _alive, descendants as _descendants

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
