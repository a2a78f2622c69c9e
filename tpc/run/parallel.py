"""Worker processes and dask clusters, shared by the joint scheme's hover candidates
(:mod:`tpc.schemes.joint`), the segment method's red-black schedule (:mod:`tpc.algorithms.segments`), the
parallel flight mode (:mod:`tpc.algorithms.jacobi`) and the sweeps (:mod:`tpc.sweep`): how local
workers are started, a check that an address is a dask scheduler before distributed waits on it,
and :class:`TaskRunner`, which maps independent subproblems in this process, in local worker
processes or on a dask cluster, and :class:`LocalPool`, the local worker processes themselves.
Imports no other tpc module but the errors and :mod:`tpc.core.interrupt`.

Local workers (:class:`LocalPool`) and signals, processes:

- a worker leaves Ctrl-C (SIGINT) to the process that started it and dies on SIGTERM; it is
  started with both signals blocked, and sets these dispositions before it unblocks them, so it
  never runs the parent's handlers (no worker tracebacks, nothing printed at shutdown);
- a worker dies with its parent, even on SIGKILL: Linux's parent-death signal
  (:func:`set_pdeathsig`, the sweep's mechanism), armed first thing, and then a check that the
  parent is still the one that started it (it could have died before the signal was armed). A
  fork server's worker has the fork server as its parent, which dies with the process that
  started it in the same way (:mod:`tpc.run.forkserver_preload`), and in any case ends once the
  workers let go of its "alive" pipe (:func:`_release_fork_server`);
- the process that waits on the workers polls (:data:`POLL_S`), so that its own SIGINT/SIGTERM
  handler runs even when the kernel delivered the signal to one of its helper threads (a lock
  wait without a timeout is not interrupted then: the hang of issue 25, item 9); while it waits,
  the signals are only recorded and then raised between two polls, never inside
  ``concurrent.futures.wait``, which takes the futures' locks one by one (a handler raising there
  left one held, and the shutdown then waited for it forever);
- a worker that dies mid-task breaks the pool (``concurrent.futures``' ``BrokenProcessPool``)
  instead of losing its task: :class:`WorkersInterrupted` (exit 130) when SIGTERM or SIGINT
  killed it, else :class:`WorkerLost` (a solver failure, exit 4);
- on any exception in the waiting process (Ctrl-C, SIGTERM, a lost worker) the workers are
  killed at once, not waited for; signals that arrive while the pool is being started or shut
  down are held and raised afterwards (:func:`tpc.core.interrupt.deferred_signals`), never lost.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import socket
import sys
from typing import Any, Callable

from tpc.core.errors import SettingsError, SolverError, TPCError
from tpc.core.interrupt import deferred_signals, forget
from tpc.run.cores import capped_workers

#: seconds to wait for a scheduler's TCP connection and its first dask frame.
CONNECT_TIMEOUT_S = 10.0
#: The settings that name a dask scheduler, probed by :func:`probe_schedulers` before a solve.
SCHEDULER_SETTINGS = ("parallel_scheduler", "segment_scheduler")


class SchedulerError(TPCError, ValueError):
    """An address is malformed, unreachable, silent or not a dask scheduler (one line)."""


def start_method(record: bool) -> str | None:
    """"fork" (cheap), except while a recording may be open (``record``: an observer listens, and
    Rerun is loaded in this process): Rerun's sink runs threads of its own, and forking then can
    copy a lock another thread holds and hang the child (seen once in a fresh-clone `make test`),
    so a single-threaded fork server starts the workers instead. A progress printer alone keeps
    "fork" (the fork server cost a small solve 3.7 s, README's costs). (NumPy's OpenBLAS threads are
    fork-safe: OpenBLAS registers fork handlers.) None: the platform default."""
    methods = multiprocessing.get_all_start_methods()
    if not (record and "rerun" in sys.modules) and "fork" in methods:
        return "fork"
    return "forkserver" if "forkserver" in methods else None


def limit_blas_threads():
    """A local worker's initializer: one BLAS thread (returns the limit, to restore); the process that started the workers keeps
    one too while they run (:class:`TaskRunner`). NumPy's OpenBLAS starts one thread per core in
    every process, and its threads spin for a while after each call, so two workers on two cores
    contended with four or six such threads: one K = 32 parallel flight iteration (32 one-UAV
    group steps on 2 workers) took 2.0-2.3 s with OpenBLAS's default threads and 1.2-1.35 s with
    OPENBLAS_NUM_THREADS=1 (2026-12-15, scratch measurement; BENCHMARKS.md, issue 16). A dask
    cluster's workers already start with OPENBLAS_NUM_THREADS=1 (distributed's default
    pre-spawn environment)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


#: seconds between two looks at the workers' results: the latency of a SIGINT/SIGTERM that the
#: kernel delivered to a helper thread of the waiting process (see the module docstring).
POLL_S = 0.2

_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: True in a local worker process of :class:`LocalPool` (which may not start workers of its own).
_in_worker = False
#: In a worker of a :class:`LocalPool` made with ``progress=True``: the queue its progress goes to.
_progress_queue = None


class WorkerLost(SolverError):
    """A local worker process died (killed, e.g. by the out-of-memory killer, or crashed): a task
    of it may be lost and the pool is broken, so the run stops (one line; exit 4, nothing written)."""


class WorkersInterrupted(KeyboardInterrupt):
    """A local worker process was stopped by SIGTERM or SIGINT: handled as Ctrl-C (exit 130)."""


def in_worker() -> bool:
    """True inside a local worker process (:class:`LocalPool`) or a ``multiprocessing`` daemon."""
    return _in_worker or multiprocessing.current_process().daemon


def set_pdeathsig() -> None:
    """Linux: die with SIGKILL when the parent goes (``PR_SET_PDEATHSIG``), so that nothing solves
    on as an orphan. Used by the local workers, the sweep's dask workers (tpc.sweep.preload) and
    its task processes (tpc.sweep.isolation). Elsewhere a no-op."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except Exception:  # noqa: BLE001 - not Linux: the timeout still applies
        pass


def progress_sink() -> Callable[[Any], None] | None:
    """In a worker of a :class:`LocalPool` made with ``progress=True``: a function that sends one
    picklable item to the parent as it happens (:meth:`LocalPool.map`'s ``on_progress``); else None."""
    return None if _progress_queue is None else _progress_queue.put


def _worker_start(parent_pid: int | None, initializer: Callable[[], object] | None, progress=None) -> None:
    """First thing in every local worker: its signal dispositions (SIGINT ignored, SIGTERM the
    default), then the signals unblocked (they were blocked when it was started), the death
    signal armed and its parent checked; then ``initializer``."""
    global _in_worker, _progress_queue
    _in_worker = True
    _progress_queue = progress
    forget()  # a signal this worker's parent held while forking it is the parent's
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)  # a SIGTERM held until now ends it here
    set_pdeathsig()
    _release_fork_server()
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)  # the parent died before the death signal was armed: do not run as an orphan
    if initializer is not None:
        initializer()


def _release_fork_server() -> None:
    """Close this worker's copy of the fork server's "alive" pipe. The fork server runs until
    every holder of that pipe's write end is gone, and it hands one to each process it starts:
    so its workers, whose death signal is armed against the fork server (their parent), kept it
    alive and it them, after the process that started them was SIGKILLed. Without the copy the
    fork server ends with that process, and its workers with it. (A worker starts no processes.)"""
    from multiprocessing import forkserver

    server = getattr(forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if fd is not None:
        try:
            os.close(fd)
        except OSError:
            pass
        server._forkserver_alive_fd = None


class _SignalsBlocked:
    """SIGINT and SIGTERM blocked in this thread (inherited by the processes it forks)."""

    def __enter__(self):
        self._old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        return self

    def __exit__(self, *exc: object) -> None:
        signal.pthread_sigmask(signal.SIG_SETMASK, self._old)


def _how_died(code: int | None) -> str:
    if code is None:
        return "died"
    if code < 0:
        try:
            return f"was killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


class LocalPool:
    """``workers`` local worker processes (a ``concurrent.futures.ProcessPoolExecutor``) that map
    a function over tasks, results in task order; signals and worker deaths as the module
    docstring says. ``record``: a recording is open (the workers then come from a fork server,
    :func:`start_method`), whose ``preload`` modules it imports once; ``initializer`` runs in
    each worker after its own set-up; ``progress``: the workers may send items to this process as
    they happen (:func:`progress_sink`; a ``SimpleQueue``, whose ``put`` writes straight to its
    pipe, so nothing is left unsent when a worker ends). Close it (or use it as a context manager)
    to stop the workers: cleanly after a map, killed after an exception."""

    def __init__(self, workers: int, *, record: bool = False, preload: tuple[str, ...] = (),
                 initializer: Callable[[], object] | None = None, progress: bool = False):
        method = start_method(record)
        ctx = multiprocessing.get_context(method)
        parent: int | None = os.getpid()
        self.workers = workers
        self._processes: list = []
        self._progress = ctx.SimpleQueue() if progress else None
        with deferred_signals():
            if ctx.get_start_method() == "forkserver":
                from multiprocessing import forkserver, resource_tracker

                # first the fork server's own death signal (tpc.run.forkserver_preload), then the modules
                ctx.set_forkserver_preload(["tpc.run.forkserver_preload", *preload])
                resource_tracker.ensure_running()  # before the mask: it unblocks the signals itself
                with _SignalsBlocked():  # the fork server's children inherit its mask
                    forkserver.ensure_running()
                parent = getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)
            self._executor = concurrent.futures.ProcessPoolExecutor(
                workers, mp_context=ctx, initializer=_worker_start, initargs=(parent, initializer, self._progress))

    def _drain(self, on_progress: Callable[[Any], None] | None) -> None:
        q = self._progress
        while q is not None and not q.empty():
            item = q.get()
            if on_progress is not None:
                on_progress(item)

    def map(self, fn: Callable[[Any], Any], tasks: list, on_progress: Callable[[Any], None] | None = None) -> list:
        """``[fn(t) for t in tasks]`` on the workers. Raises what a task raised (the first in task
        order), :class:`WorkerLost` or :class:`WorkersInterrupted`. With ``progress``, every item a
        worker sent reaches ``on_progress`` in this process while it waits (every :data:`POLL_S`)
        and before this returns."""
        ex = self._executor
        if ex is None:
            raise RuntimeError("LocalPool is closed")
        broken = concurrent.futures.process.BrokenProcessPool
        try:
            with deferred_signals(), _SignalsBlocked():  # forked workers start with the signals blocked
                futures = [ex.submit(fn, t) for t in tasks]
                self._processes = list(getattr(ex, "_processes", {}).values()) or self._processes
        except broken:  # a worker died since the last map
            raise self._broken() from None
        try:
            # polled, with SIGINT/SIGTERM only recorded meanwhile and raised between two polls: a
            # handler that raised inside concurrent.futures.wait could leave a future's lock held
            # (it takes them one by one), and the executor's shutdown would then wait forever
            with deferred_signals() as stop:
                pending = set(futures)
                while pending and not (stop is not None and stop()):
                    _, pending = concurrent.futures.wait(pending, timeout=POLL_S)
                    self._drain(on_progress)
                self._drain(on_progress)
        except BaseException:  # Ctrl-C or SIGTERM here: the workers are killed, not waited for
            self.close(kill=True)
            raise
        try:
            return [f.result() for f in futures]
        except broken:
            raise self._broken() from None

    def _broken(self) -> BaseException:
        """The pool broke: why (:meth:`_lost`), with the workers killed."""
        known = getattr(self._executor, "_processes", None)  # also when it broke during the submits
        if known:
            self._processes = list(known.values())
        lost = self._lost()
        self.close(kill=True)
        return lost

    def _lost(self) -> BaseException:
        """Why the pool broke: the first worker death that was not the executor's own SIGTERM to
        the workers left over (it terminates them once one died)."""
        for p in self._processes:
            p.join(timeout=5.0)
        codes = [p.exitcode for p in self._processes]
        other = [c for c in codes if c is not None and c != -signal.SIGTERM]
        if not other and -signal.SIGTERM in codes:
            return WorkersInterrupted("a worker process was stopped by SIGTERM")
        if -signal.SIGINT in other:
            return WorkersInterrupted("a worker process was stopped by SIGINT")
        how = _how_died(other[0] if other else None)
        return WorkerLost(f"a local worker process {how}" + (" (out of memory?)" if "SIGKILL" in how else "")
                          + "; its task is lost, so the run stops (nothing was written)")

    def close(self, kill: bool = False) -> None:
        """Stop the workers: let them finish and exit (after a map), or ``kill`` them at once."""
        ex, self._executor = self._executor, None
        if ex is None:
            return
        with deferred_signals():  # a signal now is raised once the workers are gone
            if kill:
                for p in list(getattr(ex, "_processes", {}).values()):
                    try:
                        p.kill()
                    except (OSError, ValueError):  # already gone
                        pass
            ex.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> "LocalPool":
        return self

    def __exit__(self, exc_type, *exc: object) -> None:
        self.close(kill=exc_type is not None)


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def probe_scheduler(address: str, timeout_s: float | None = None, *, what: str = "option '--scheduler'") -> None:
    """Check that ``address`` is a dask scheduler before handing it to distributed, whose client
    waits forever on a listener that never answers and allocates whatever an HTTP server's first
    bytes read as a frame length. For tcp://: connect, then read the scheduler's first frame
    header (dask speaks first, a little-endian uint64 byte count); tls://: connect only.
    :class:`SchedulerError` (one line; ``what`` names the option or setting) if it is malformed, unreachable, silent or not dask."""
    from distributed.comm import parse_address, parse_host_port

    timeout_s = CONNECT_TIMEOUT_S if timeout_s is None else timeout_s
    try:
        scheme, loc = parse_address(address)
        host, port = parse_host_port(loc) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as exc:
        raise SchedulerError(f"{what} = {address!r}: not a scheduler address like "
                         f"tcp://HOST:PORT ({_one_line(str(exc))})") from None
    if scheme not in ("tcp", "tls"):
        return
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            if scheme == "tls":
                return
            sock.settimeout(timeout_s)
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise SchedulerError(f"scheduler '{address}': closed the connection without a dask handshake")
                head += chunk
    except socket.timeout:
        raise SchedulerError(f"scheduler '{address}': no dask handshake within {timeout_s:g} s "
                         "(is it a dask scheduler?)") from None
    except OSError as exc:
        raise SchedulerError(f"scheduler '{address}': cannot connect ({exc.strerror or exc})") from None
    n = int.from_bytes(head, "little")
    if not 0 < n < 64 * 2**20:
        raise SchedulerError(f"scheduler '{address}': does not speak the dask protocol (first bytes {head!r})")


def probe_schedulers(settings: Any) -> None:
    """Probe every scheduler a ``tpc.model.settings.Settings`` names (:data:`SCHEDULER_SETTINGS`) with
    :func:`probe_scheduler`, so that an address that is not a reachable dask scheduler is a
    :class:`SettingsError` (exit 2) when the solve starts, not when its flight stage does
    (``tpc.schemes.pipeline.solve`` calls this first). Every non-empty address is probed, whether or not
    the run reaches a stage that uses it."""
    for name in SCHEDULER_SETTINGS:
        address = getattr(settings, name, "")
        if address:
            try:
                probe_scheduler(address, what=f"setting '{name}'")
            except SchedulerError as exc:
                text = str(exc)
                if not text.startswith(f"setting '{name}'"):
                    text = f"setting '{name}' = {address!r}: {text}"
                raise SettingsError(text) from None


class TaskRunner:
    """Maps a function over independent tasks: in this process, in ``workers`` local processes (0:
    :func:`tpc.run.cores.usable_cores`), or
    on the dask cluster at ``scheduler`` (an address; "" = local). Results come back in task order
    and do not depend on where they ran. ``setting`` names the setting that gave the address, for
    the one-line error when it is not a scheduler; ``preload`` lists modules a fork server
    imports once (the module of the mapped function). ``tasks`` is the most tasks one map will
    run (the groups, the segments of a colour, ...): the local pool is capped by
    :func:`tpc.run.cores.capped_workers`. Inside a local worker (a hover-candidate
    worker of tpc.schemes.joint may not start processes) the tasks run serially. Close it (or use it as a
    context manager) to stop the workers (killed at once when it exits on an exception).
    Local workers are a :class:`LocalPool`, with its signal handling."""

    def __init__(self, workers: int = 1, scheduler: str = "", *, setting: str = "scheduler",
                 preload: tuple[str, ...] = (), recording: bool = False, tasks: int | None = None):
        workers = capped_workers(workers, tasks)
        self.client = self.pool = None
        self.where = "serial"
        self.workers = 1  # how many tasks can run at once (a dask cluster: its worker threads)
        if scheduler:
            import distributed

            try:
                probe_scheduler(scheduler, what=f"setting '{setting}'")  # fails fast, in one line
                self.client = distributed.Client(scheduler, timeout="10s")
            except Exception as exc:  # noqa: BLE001 (any failure to connect is reported the same way)
                text = (str(exc).splitlines() or [type(exc).__name__])[0]
                raise SettingsError(f"setting '{setting}' = {scheduler!r}: {text}") from None
            self.where = f"dask {scheduler}"
            self.workers = max(1, sum(self.client.nthreads().values()))
        elif workers > 1 and not in_worker():
            # while a recording is open, a fork server, not fork (start_method)
            self.pool = LocalPool(workers, record=recording, preload=preload, initializer=limit_blas_threads)
            self.workers = workers
            self._blas = limit_blas_threads()  # and in this process while the workers run
            self.where = f"{workers} processes"

    def map(self, fn: Callable[[Any], Any], tasks: list) -> list:
        if self.client is not None and len(tasks) > 1:
            return self.client.gather(self.client.map(fn, tasks, pure=False))
        if self.pool is not None and len(tasks) > 1:
            return self.pool.map(fn, tasks)
        return [fn(t) for t in tasks]

    def close(self, kill: bool = False) -> None:
        """Stop the workers: cleanly, or ``kill`` them at once (after an exception)."""
        if self.pool is not None:
            pool, self.pool = self.pool, None
            try:
                pool.close(kill=kill)
            finally:
                self._blas.restore_original_limits()
        if self.client is not None:
            self.client.close()
            self.client = None

    def __enter__(self) -> "TaskRunner":
        return self

    def __exit__(self, exc_type, *exc: object) -> None:
        self.close(kill=exc_type is not None)
