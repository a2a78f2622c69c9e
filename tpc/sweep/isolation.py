"""Process isolation: each task runs in its own fresh Python process, killed at its timeout.

:func:`run_task` is the dask task. It runs :func:`run_isolated`, which starts a new interpreter
(``python -c``) that reads the spec as JSON on stdin, runs :func:`tpc.sweep.tasks.execute` and
writes the result columns as JSON on its original stdout (:func:`child_main`); whatever a library
prints goes to stderr. The task process gets ``PR_SET_PDEATHSIG`` (dies with its worker) and
checks that the worker that started it is still its parent. A timeout, a crash or a dead
process becomes a result with ``status`` "timeout" or "failed" and a one-line ``error``.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tpc.parallel import set_pdeathsig  # the one parent-death mechanism of every worker tpc starts
from tpc.sweep.spec import one_line
from tpc.sweep.tasks import error_line, execute


def child_main() -> None:
    """Entry point of a task process: the spec as JSON on stdin, the result as JSON on the
    original stdout; anything a library prints goes to stderr instead."""
    set_pdeathsig()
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
_CHILD_CODE = "import tpc.sweep.isolation as s; s.child_main()"


#: The worker's PID, given to its task process, which checks it after arming PR_SET_PDEATHSIG.
_PARENT_ENV = "TPC_SWEEP_PARENT_PID"


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env[_PARENT_ENV] = str(os.getpid())
    root = str(Path(__file__).resolve().parents[2])  # the folder holding this tpc package
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")  # one core per task, as dask's nanny sets for its workers
    return env


def _tail(data: bytes, limit: int = 300) -> str:
    lines = [ln for ln in data.decode("utf-8", "replace").splitlines() if ln.strip()]
    text = one_line(lines[-1]) if lines else ""
    return text[-limit:]


def run_isolated(spec: dict[str, Any], timeout_s: float) -> dict[str, Any]:
    """Run :func:`execute` in a fresh Python process, killed after ``timeout_s`` (counted from its
    start, interpreter start-up included); always returns result columns with ``status`` and
    ``error``."""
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


def worker_probe() -> str:
    """Run on each worker before a sweep: proves the worker imports this tpc."""
    return f"{socket.gethostname()}:{os.getpid()}"


__all__ = ["child_main", "run_isolated", "run_task", "set_pdeathsig", "worker_probe"]
