"""Process isolation: each task runs in a process of its own, killed at its timeout.

:func:`run_task` is the dask task. It runs :func:`run_isolated`, which gives the spec to a task
process that runs :func:`tpc.sweep.tasks.execute` and hands back the result columns; whatever a
library prints goes to a log of that task (its last line names a crash). A timeout, a crash or a
dead process becomes a result with ``status`` "timeout" or "failed" and a one-line ``error``.

Warm start (issue 27, item 7): a fresh interpreter per task cost each task 0.2-0.4 s of start-up
(its imports; README, "Costs"). Each worker thread now keeps one *warm* process
(:class:`WarmServer`, :func:`server_main`): started once, with the same environment a task
process gets, it imports what a solving task imports (:data:`PRELOAD`) and then forks one
child per task. Isolation is kept: every task still runs in a process of its own that runs
nothing else, a crash or a hang of a task ends that child only (the warm process kills it at the
task's timeout and reports how it ended), and the next task gets a new child. The warm process
stays single-threaded, so forking it is safe; one that is not (a preloaded library started a
thread) is not used. A warm process whose environment no longer matches the worker's (a changed
variable, working directory or interpreter) is replaced. Processes: the warm process gets
``PR_SET_PDEATHSIG`` (dies with its worker; it is started from one long-lived thread of the
worker, since the signal follows the thread that started it) and checks that the worker is still
its parent; each child gets the signal against the warm process and checks it too; the warm
process also ends when its worker closes its pipe. So SIGTERM or SIGKILL of the driver still
ends its workers, their warm processes and their tasks. If the warm process itself stops
answering (``timeout_s`` + :data:`GRACE_S`), it is killed (its child with it) and the task is a
timeout. Without ``fork`` (not Linux) or with ``warm=False`` a task gets a fresh interpreter
(``python -c``, :func:`child_main`), as before.
"""

from __future__ import annotations

import atexit
import concurrent.futures
import json
import os
import queue
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from tpc.run.cores import one_blas_thread_env  # the one BLAS-thread policy of every process tpc starts
from tpc.run.pool import set_pdeathsig  # the one parent-death mechanism of every worker tpc starts
from tpc.sweep.spec import one_line
from tpc.sweep.tasks import error_line, execute

#: What a warm process imports before it forks its first task: what every solving task imports.
PRELOAD = ("tpc.sweep.tasks", "tpc.schemes.pipeline", "tpc.model.checker", "tpc.schemes.baselines")
#: Seconds past a task's timeout that its warm process may take to report it; then it is killed.
GRACE_S = 30.0
#: Seconds a warm process may take to start (its imports) before the worker gives up on it.
START_TIMEOUT_S = 300.0


def _execute_spec(spec_text: bytes, t0: float) -> dict[str, Any]:
    """The result columns of a task (never raising): ``execute`` of the JSON spec."""
    try:
        spec = json.loads(spec_text.decode("utf-8"))
        out = {"status": "ok", "error": None, **execute(spec)}
    except BaseException as exc:  # noqa: BLE001 - every failure becomes a row
        out = {"status": "failed", "error": error_line(exc)}
    out["task_wall_time_s"] = time.perf_counter() - t0
    return out


def child_main() -> None:
    """Entry point of a fresh task process (``warm=False``): the spec as JSON on stdin, the result
    as JSON on the original stdout; anything a library prints goes to stderr instead."""
    set_pdeathsig()
    parent = os.environ.get(_PARENT_ENV)
    if parent and parent.isdigit() and os.getppid() != int(parent):
        os._exit(1)  # the worker died before the death signal was armed: do not run as an orphan
    t0 = time.perf_counter()
    result_fd = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    out = _execute_spec(sys.stdin.buffer.read(), t0)
    with os.fdopen(result_fd, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(out))


#: How a worker starts a fresh task process (a fresh interpreter, so nothing of the worker's state,
#: threads or __main__ leaks in, and it can be killed as a whole).
_CHILD_CODE = "import tpc.sweep.isolation as s; s.child_main()"
#: How a worker starts its warm process.
_SERVER_CODE = "import tpc.sweep.isolation as s; s.server_main()"


#: The worker's PID, given to its task process, which checks it after arming PR_SET_PDEATHSIG.
_PARENT_ENV = "TPC_SWEEP_PARENT_PID"


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env[_PARENT_ENV] = str(os.getpid())
    root = str(Path(__file__).resolve().parents[2])  # the folder holding this tpc package
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return one_blas_thread_env(env)  # one core per task: the local workers' policy


def _tail(data: bytes, limit: int = 300) -> str:
    lines = [ln for ln in data.decode("utf-8", "replace").splitlines() if ln.strip()]
    text = one_line(lines[-1]) if lines else ""
    return text[-limit:]


def _how(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"was killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


def _result(stdout: bytes, code: int | None, stderr: bytes, t0: float) -> dict[str, Any]:
    """The task's result columns from what its process wrote, or a failed row saying how it ended."""
    try:
        out = json.loads(stdout.decode("utf-8"))
        if not isinstance(out, dict):
            raise ValueError("not an object")
        return out
    except ValueError:
        tail = _tail(stderr)
        return {"status": "failed",
                "error": f"task process {_how(code)} before reporting a result" + (f" (stderr: {tail})" if tail else ""),
                "task_wall_time_s": time.perf_counter() - t0}


def _timeout(timeout_s: float, t0: float) -> dict[str, Any]:
    return {"status": "timeout", "error": f"timeout after {timeout_s:g} s", "task_wall_time_s": time.perf_counter() - t0}


def _run_fresh(spec: dict[str, Any], timeout_s: float) -> dict[str, Any]:
    """:func:`execute` in a fresh interpreter, killed after ``timeout_s``."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", _CHILD_CODE], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_child_env())
    try:
        stdout, stderr = proc.communicate(json.dumps(spec).encode("utf-8"), timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return _timeout(timeout_s, t0)
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    return _result(stdout, proc.returncode, stderr, t0)


# ---- the warm process -----------------------------------------------------------------------------


def _single_threaded() -> bool:
    try:
        return len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return threading.active_count() == 1


def _send(fh, message: dict[str, Any]) -> None:
    fh.write(json.dumps(message).encode("utf-8") + b"\n")
    fh.flush()


def server_main() -> None:
    """Entry point of a worker's warm process: preload, then for each request line on stdin
    (``{"spec": ..., "timeout_s": ..., "log": PATH}``) fork a child that runs the task with its
    output in ``log``, wait for it (killing it at the timeout), and answer with one line
    (``{"code": exit status, "result": its JSON or null, "timed_out": bool}``). Ends when stdin
    closes."""
    set_pdeathsig()
    parent = os.environ.get(_PARENT_ENV)
    if parent and parent.isdigit() and os.getppid() != int(parent):
        os._exit(1)  # the worker died before the death signal was armed: do not run as an orphan
    requests, replies = sys.stdin.buffer, os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # whatever an import prints goes to stderr, not into the replies
    sys.stdout = sys.stderr
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    if not _single_threaded():  # forking next to another thread is not safe: fresh interpreters instead
        _send(replies, {"ready": False, "why": f"{threading.active_count()} threads after the imports"})
        return
    _send(replies, {"ready": True, "pid": os.getpid()})
    me = os.getpid()
    while line := requests.readline():
        req = json.loads(line)
        r, w = os.pipe()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the task's own process
            code = 1
            try:
                os.close(r)
                set_pdeathsig()
                if os.getppid() != me:
                    os._exit(1)
                t0 = time.perf_counter()
                log = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
                os.dup2(log, 1)
                os.dup2(log, 2)
                os.close(log)
                null = os.open(os.devnull, os.O_RDONLY)
                os.dup2(null, 0)
                os.close(null)
                replies.close()
                if "numpy" in sys.modules:  # as a fresh process would: its own entropy, not the warm one's
                    sys.modules["numpy"].random.seed()
                out = _execute_spec(json.dumps(req["spec"]).encode("utf-8"), t0)
                data = json.dumps(out).encode("utf-8")
                while data:
                    data = data[os.write(w, data):]
                code = 0
            finally:
                try:
                    sys.stdout.flush()
                    sys.stderr.flush()
                finally:
                    os._exit(code)
        os.close(w)
        deadline = time.monotonic() + float(req["timeout_s"])
        chunks, timed_out = [], False
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                timed_out = True
                os.kill(pid, signal.SIGKILL)
                break
            ready, _, _ = select.select([r], [], [], left)
            if ready:
                chunk = os.read(r, 1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
        os.close(r)
        _, status = os.waitpid(pid, 0)
        code = os.waitstatus_to_exitcode(status)
        result = b"".join(chunks).decode("utf-8", "replace") if not timed_out else None
        _send(replies, {"code": code, "result": result, "timed_out": timed_out})


def _server_key(env: dict[str, str]) -> tuple:
    """What a warm process must share with a fresh task process: interpreter, directory, environment."""
    return sys.executable, os.getcwd(), tuple(sorted((k, v) for k, v in env.items() if k != _PARENT_ENV))


_starts: queue.SimpleQueue | None = None
_starts_lock = threading.Lock()


def _in_starter_thread(fn):
    """``fn()`` run in one long-lived thread of this process (PR_SET_PDEATHSIG fires when the
    *thread* that started a process ends, and a dask worker's task threads may come and go)."""
    global _starts
    with _starts_lock:
        if _starts is None:
            _starts = queue.SimpleQueue()

            def loop(q: queue.SimpleQueue) -> None:
                while True:
                    job, fut = q.get()
                    try:
                        fut.set_result(job())
                    except BaseException as exc:  # noqa: BLE001 - handed to the caller
                        fut.set_exception(exc)

            threading.Thread(target=loop, args=(_starts,), name="tpc-sweep-starter", daemon=True).start()
    fut: concurrent.futures.Future = concurrent.futures.Future()
    _starts.put((fn, fut))
    return fut.result()


class WarmServer:
    """A worker's warm process (see the module docstring): :meth:`run` one task at a time."""

    def __init__(self) -> None:
        env = _child_env()
        self.key = _server_key(env)
        self.error: str | None = None  # why it cannot be used, if so
        self.proc = _in_starter_thread(lambda: subprocess.Popen(
            [sys.executable, "-c", _SERVER_CODE], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, env=env))
        reply = self._reply(START_TIMEOUT_S)
        if reply is None or not reply.get("ready"):
            self.error = (reply or {}).get("why") or "it did not start"
            self.close(kill=True)

    @property
    def alive(self) -> bool:
        return self.error is None and self.proc.poll() is None

    def _reply(self, timeout_s: float) -> dict[str, Any] | None:
        """The next line from the warm process within ``timeout_s``, or None (silent, or gone)."""
        fd = self.proc.stdout.fileno()
        deadline = time.monotonic() + timeout_s
        line = b""
        while not line.endswith(b"\n"):
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                return None
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                return None
            line += chunk
        try:
            reply = json.loads(line)
        except ValueError:
            return None
        return reply if isinstance(reply, dict) else None

    def run(self, spec: dict[str, Any], timeout_s: float) -> dict[str, Any]:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="tpc-task-") as tmp:
            log = Path(tmp) / "output.log"
            try:
                _send(self.proc.stdin, {"spec": spec, "timeout_s": timeout_s, "log": str(log)})
            except OSError:
                reply = None
            else:
                reply = self._reply(timeout_s + GRACE_S)
            if reply is None:  # the warm process died or hangs: it goes, and its child with it
                self.error = "it stopped answering"
                self.close(kill=True)
                return (_timeout(timeout_s, t0) if time.perf_counter() - t0 >= timeout_s else
                        {"status": "failed", "error": "the task's warm process died before reporting a result",
                         "task_wall_time_s": time.perf_counter() - t0})
            if reply["timed_out"]:
                return _timeout(timeout_s, t0)
            stderr = log.read_bytes()[-4096:] if log.is_file() else b""
            return _result((reply["result"] or "").encode("utf-8"), reply["code"], stderr, t0)

    def close(self, kill: bool = False) -> None:
        """End the warm process: closing its pipe ends it (killed if it does not within 5 s), or
        ``kill`` it at once (its task process, if any, dies with it)."""
        if kill and self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc.stdout.close()


_idle: list[WarmServer] = []
_idle_lock = threading.Lock()


def _checkout() -> WarmServer | None:
    """An idle warm process of this environment (or a new one); None if none can be had."""
    if not hasattr(os, "fork") or not sys.platform.startswith("linux"):
        return None
    key = _server_key(_child_env())
    with _idle_lock:
        while _idle:
            server = _idle.pop()
            if server.alive and server.key == key:
                return server
            server.close()  # another environment, or gone
    try:
        server = WarmServer()
    except (OSError, ValueError):  # it could not be started: a fresh interpreter instead
        return None
    return server if server.alive else None


def _checkin(server: WarmServer) -> None:
    if server.alive:
        with _idle_lock:
            _idle.append(server)


@atexit.register
def _close_idle() -> None:
    """At exit, the idle warm processes are ended (they would end anyway: their pipe closes)."""
    with _idle_lock:
        servers = list(_idle)
        _idle.clear()
    for server in servers:
        server.close()


def prestart() -> None:
    """Start this process's first warm process now (a dask worker's preload), not at its first task."""
    server = _checkout()
    if server is not None:
        _checkin(server)


def run_isolated(spec: dict[str, Any], timeout_s: float, *, warm: bool = True) -> dict[str, Any]:
    """Run :func:`execute` in a process of its own, killed after ``timeout_s`` (counted from its
    start: the fork of a warm process, or a fresh interpreter's start-up with ``warm=False``);
    always returns result columns with ``status`` and ``error``."""
    server = _checkout() if warm else None
    if server is None:
        return _run_fresh(spec, timeout_s)
    try:
        return server.run(spec, timeout_s)
    finally:
        _checkin(server)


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


__all__ = ["GRACE_S", "PRELOAD", "START_TIMEOUT_S", "WarmServer", "child_main", "prestart", "run_isolated", "run_task",
           "server_main", "set_pdeathsig", "worker_probe"]
