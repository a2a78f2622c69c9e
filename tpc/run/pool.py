"""Worker processes and dask clusters, shared by the joint scheme's hover candidates
(:mod:`tpc.schemes.joint`), the segment method's red-black schedule (:mod:`tpc.algorithms.segments`), the
parallel flight mode (:mod:`tpc.algorithms.jacobi`) and the sweeps (:mod:`tpc.sweep`): how local
workers are started, and :class:`TaskRunner`, which maps independent subproblems in this process, in local worker
processes or on a dask cluster, and :class:`LocalPool`, the local worker processes themselves.
Imports no other tpc module but the errors, :mod:`tpc.core.interrupt`, :mod:`tpc.run.cores` and
:mod:`tpc.run.schedulers` (the check that an address is a dask scheduler).

Local workers (:class:`LocalPool`) and signals, processes:

- a worker leaves Ctrl-C (SIGINT) to the process that started it and dies on SIGTERM; it is
  started with both signals blocked, and sets these dispositions before it unblocks them, so it
  never runs the parent's handlers (no worker tracebacks, nothing printed at shutdown);
- every worker runs one BLAS thread, and so does the process that started the workers while they
  run (:func:`tpc.run.cores.limit_blas_threads`: the one BLAS-thread policy of every process tpc
  starts: the candidates, detours, segments and groups here, the sweep's task processes by their
  environment, :func:`tpc.run.cores.one_blas_thread_env`);
- a worker dies with its parent, even on SIGKILL: Linux's parent-death signal
  (:func:`set_pdeathsig`, the sweep's mechanism), armed first thing, and then a check that the
  parent is still the one that started it (it could have died before the signal was armed). A
  fork server's worker has the fork server as its parent, which dies with the process that
  started it in the same way (:mod:`tpc.run.forkserver_preload`), and in any case ends once the
  workers let go of its "alive" pipe (:func:`_release_fork_server`);
- each worker has a pipe of its own to the process that started it, which holds no copy of the
  worker's end: tasks go down it, results and progress come up it, so a worker that dies while it
  writes (killed, out of memory) ends the pipe, and the reader gets an end of file instead of
  waiting for the rest of the message. (``concurrent.futures.ProcessPoolExecutor``, used before,
  shares one result pipe whose write end the parent holds as well: a worker killed while it sent
  a large result left the executor's reading thread waiting for the rest forever, and its
  shutdown with it, about one SIGINT in a hundred at a random moment of a run);
- the process that waits on the workers polls (:data:`POLL_S`) with SIGINT/SIGTERM only recorded
  meanwhile, and raises a recorded signal between two polls; it starts no thread;
- a worker that dies mid-task breaks the pool instead of losing its task:
  :class:`WorkersInterrupted` (exit 130) when SIGTERM or SIGINT killed it, else
  :class:`WorkerLost` (a solver failure, exit 4);
- on any exception in the waiting process (Ctrl-C, SIGTERM, a lost worker) the workers are
  killed at once, not waited for; signals that arrive while the pool is being started or shut
  down are held and raised afterwards (:func:`tpc.core.interrupt.deferred_signals`), never lost.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
from typing import Any, Callable

from tpc.core.errors import SettingsError, SolverError
from tpc.core.interrupt import deferred_signals, forget
from tpc.run.cores import capped_workers, limit_blas_threads
from tpc.run.schedulers import probe_scheduler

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


#: seconds between two looks at the workers' results: the latency of a SIGINT/SIGTERM that arrived
#: meanwhile, which the waiting process records and raises between two polls (see the module docstring).
POLL_S = 0.2

_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: True in a local worker process of :class:`LocalPool` (which may not start workers of its own).
_in_worker = False
#: In a worker of a :class:`LocalPool` made with ``progress=True``: its pipe to the parent.
_progress_conn = None
#: Seconds a worker gets to exit after the pool asked it to (a clean close), and to be reaped
#: after it was killed; then it is killed (again) and left to the kernel.
EXIT_WAIT_S = 5.0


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
    conn = _progress_conn
    return None if conn is None else (lambda item: conn.send(("progress", None, item)))


def _worker_start(parent_pid: int | None, initializer: Callable[[], object] | None) -> None:
    """First thing in every local worker: its signal dispositions (SIGINT ignored, SIGTERM the
    default), then the signals unblocked (they were blocked when it was started), the death
    signal armed and its parent checked; one BLAS thread (:func:`limit_blas_threads`); then
    ``initializer``."""
    global _in_worker
    _in_worker = True
    forget()  # a signal this worker's parent held while forking it is the parent's
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)  # a SIGTERM held until now ends it here
    set_pdeathsig()
    _release_fork_server()
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)  # the parent died before the death signal was armed: do not run as an orphan
    limit_blas_threads()
    if initializer is not None:
        initializer()


def _worker_main(conn, parent_pid: int | None, initializer: Callable[[], object] | None, progress: bool) -> None:
    """A local worker: set up (:func:`_worker_start`), then run the tasks that come down ``conn``
    (``(index, fn, task)``; None: exit) and send each answer up it, ``("ok", index, value)`` or
    ``("error", index, exception)``."""
    global _progress_conn
    _worker_start(parent_pid, initializer)
    _progress_conn = conn if progress else None
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if message is None:
            return
        index, fn, task = message
        try:
            answer = ("ok", index, fn(task))
        except BaseException as exc:  # noqa: BLE001 - the task's error is the parent's to raise
            answer = ("error", index, exc)
        try:
            conn.send(answer)
        except Exception as exc:  # noqa: BLE001 - the answer cannot be pickled: say so instead
            conn.send(("error", index, RuntimeError(f"a local worker could not send its answer back: "
                                                    f"{type(exc).__name__}: {exc}")))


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


class _Worker:
    """One local worker process and this process's end of its pipe."""

    def __init__(self, process, conn):
        self.process, self.conn = process, conn
        self.task: int | None = None  # the index of the task it runs, in the current map


@dataclasses.dataclass
class _Job:
    """A submitted map (:meth:`LocalPool.submit`): the function, its tasks, the indices not yet
    handed out (last first) and the answers so far (index -> ("ok" | "error", value))."""

    fn: Callable[[Any], Any]
    tasks: list
    queue: list[int]
    answers: dict[int, tuple[str, Any]]


class LocalPool:
    """``workers`` local worker processes that map a function over tasks, results in task order;
    signals and worker deaths as the module docstring says. The workers start at the first map
    (no more than it has tasks) and serve every later one. ``record``: a recording is open (the
    workers then come from a fork server, :func:`start_method`), whose ``preload`` modules it
    imports once; ``initializer`` runs in each worker after its own set-up; ``progress``: the
    workers may send items to this process as they happen (:func:`progress_sink`, on their own
    pipe, so nothing is left unsent when a worker ends). Every worker, and this process until the
    pool closes, runs one BLAS thread (:func:`limit_blas_threads`). Close it (or use it as a context
    manager) to stop the workers: cleanly after a map, killed after an exception."""

    def __init__(self, workers: int, *, record: bool = False, preload: tuple[str, ...] = (),
                 initializer: Callable[[], object] | None = None, progress: bool = False):
        method = start_method(record)
        self._ctx = multiprocessing.get_context(method)
        self._parent: int | None = os.getpid()
        self.workers = max(1, int(workers))
        self._initializer, self._progress = initializer, progress
        self._workers: list[_Worker] = []
        self._job: _Job | None = None
        self.closed = False
        with deferred_signals():
            if self._ctx.get_start_method() == "forkserver":
                from multiprocessing import forkserver, resource_tracker

                # first the fork server's own death signal (tpc.run.forkserver_preload), then the modules
                self._ctx.set_forkserver_preload(["tpc.run.forkserver_preload", *preload])
                resource_tracker.ensure_running()  # before the mask: it unblocks the signals itself
                with _SignalsBlocked():  # the fork server's children inherit its mask
                    forkserver.ensure_running()
                self._parent = getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)
        self._blas = limit_blas_threads()  # in this process while the workers run (restored by close)

    def _start(self, n: int) -> None:
        """Up to ``n`` workers running (started with the signals blocked, so that a fork never
        runs this process's handlers; a signal meanwhile is raised afterwards)."""
        with deferred_signals(), _SignalsBlocked():
            while len(self._workers) < min(n, self.workers):
                mine, theirs = self._ctx.Pipe(duplex=True)
                proc = self._ctx.Process(target=_worker_main, daemon=True,
                                         args=(theirs, self._parent, self._initializer, self._progress))
                proc.start()
                theirs.close()  # the worker's end lives in the worker only: its death ends the pipe
                self._workers.append(_Worker(proc, mine))

    def map(self, fn: Callable[[Any], Any], tasks: list, on_progress: Callable[[Any], None] | None = None) -> list:
        """``[fn(t) for t in tasks]`` on the workers. Raises what a task raised (the first in task
        order), :class:`WorkerLost` or :class:`WorkersInterrupted`. With ``progress``, every item a
        worker sent reaches ``on_progress`` in this process as it comes."""
        if not tasks:
            if self.closed:
                raise RuntimeError("LocalPool is closed")
            return []
        self.submit(fn, tasks)
        return self.collect(on_progress)

    def submit(self, fn: Callable[[Any], Any], tasks: list) -> None:
        """Give ``tasks`` to the workers and return at once, so that this process can go on with
        other work meanwhile (one job at a time): :meth:`poll` hands over what the workers have
        sent so far without waiting, :meth:`collect` waits for the answers (:meth:`map` is the
        two in a row). Any exception here kills the workers."""
        if self.closed:
            raise RuntimeError("LocalPool is closed")
        if self._job is not None:
            raise RuntimeError("LocalPool: a job is still running; collect it first")
        dead = [w for w in self._workers if w.process.exitcode is not None]
        if dead:  # a worker died since the last map
            raise self._broken(dead[0])
        try:
            self._start(len(tasks))
            job = _Job(fn, tasks, list(range(len(tasks)))[::-1], {})
            with deferred_signals():
                for w in self._workers:
                    self._give(w, fn, tasks, job.queue)
            self._job = job
        except BaseException:  # Ctrl-C or SIGTERM here, a lost worker: the workers are killed, not waited for
            self.close(kill=True)
            raise

    def poll(self, on_progress: Callable[[Any], None] | None = None) -> None:
        """Read what the workers of the submitted job have sent so far, without waiting: progress
        items to ``on_progress``, answers kept for :meth:`collect` (and the next tasks handed
        out). A dead worker breaks the pool (:meth:`collect`'s errors); no job: nothing."""
        job = self._job
        if job is None or self.closed:
            return
        try:
            for w in [w for w in self._workers if w.task is not None]:
                self._serve(w, job, w.conn.poll(), on_progress)
        except BaseException:
            self.close(kill=True)
            raise

    def collect(self, on_progress: Callable[[Any], None] | None = None) -> list:
        """Wait for every answer of the submitted job (:meth:`submit`), in task order; raises as
        :meth:`map` does."""
        job = self._job
        if job is None:
            raise RuntimeError("LocalPool: no job was submitted")
        answers = job.answers
        try:
            # polled, with SIGINT/SIGTERM only recorded meanwhile and raised between two polls
            with deferred_signals() as stop:
                while len(answers) < len(job.tasks) and not (stop is not None and stop()):
                    busy = [w for w in self._workers if w.task is not None]
                    ready = multiprocessing.connection.wait([w.conn for w in busy], timeout=POLL_S)
                    for w in busy:
                        self._serve(w, job, w.conn in ready, on_progress)
        except BaseException:  # Ctrl-C or SIGTERM here, a lost worker: the workers are killed, not waited for
            self.close(kill=True)
            raise
        self._job = None
        for i in range(len(job.tasks)):
            kind, value = answers[i]
            if kind == "error":
                raise value
        return [answers[i][1] for i in range(len(job.tasks))]

    def _serve(self, w: _Worker, job: _Job, ready: bool, on_progress) -> None:
        """One busy worker of ``job``: what it sent (``ready``) read, and its next task given once it
        answered; one that died with nothing (more) to read breaks the pool."""
        if ready:
            self._read(w, job.answers, on_progress)
            if w.task is None:
                self._give(w, job.fn, job.tasks, job.queue)
        elif w.process.exitcode is not None:
            raise self._broken(w)

    def _give(self, w: _Worker, fn: Callable[[Any], Any], tasks: list, queue: list[int]) -> None:
        """The next task of ``queue`` to ``w`` (a worker that died meanwhile breaks the pool)."""
        if queue:
            w.task = queue.pop()
            try:
                w.conn.send((w.task, fn, tasks[w.task]))
            except OSError:  # its pipe is broken: it died
                raise self._broken(w) from None

    def _read(self, w: _Worker, answers: dict[int, tuple[str, Any]], on_progress) -> None:
        """Every message ``w`` has sent so far (one at least): progress items to ``on_progress``,
        its answer into ``answers``. The end of its pipe (it died, maybe mid-message) breaks the pool."""
        while True:
            try:
                kind, index, value = w.conn.recv()
            except (EOFError, OSError):
                raise self._broken(w) from None
            if kind == "progress":
                if on_progress is not None:
                    on_progress(value)
            else:
                answers[index] = (kind, value)
                w.task = None
            if not w.conn.poll():
                return

    def _broken(self, w: _Worker) -> BaseException:
        """Worker ``w`` died: why (its exit code), with every worker killed."""
        w.process.join(timeout=EXIT_WAIT_S)
        code = w.process.exitcode
        self.close(kill=True)
        if code in (-signal.SIGTERM, -signal.SIGINT):
            return WorkersInterrupted(f"a worker process was stopped by {signal.Signals(-code).name}")
        how = _how_died(code)
        return WorkerLost(f"a local worker process {how}" + (" (out of memory?)" if "SIGKILL" in how else "")
                          + "; its task is lost, so the run stops (nothing was written)")

    def close(self, kill: bool = False) -> None:
        """Stop the workers: ask them to exit (after a map), or ``kill`` them at once; either
        way none is left running (a worker that does not exit within EXIT_WAIT_S is killed)."""
        if self.closed:
            return
        self.closed = True
        self._job = None
        workers, self._workers = self._workers, []
        try:
            self._stop(workers, kill)
        finally:
            self._blas.restore_original_limits()

    @staticmethod
    def _stop(workers: list[_Worker], kill: bool) -> None:
        with deferred_signals():  # a signal now is raised once the workers are gone
            for w in workers:
                try:
                    if kill:
                        w.process.kill()
                    else:
                        w.conn.send(None)
                except (OSError, ValueError):  # already gone
                    pass
            for w in workers:
                w.process.join(timeout=EXIT_WAIT_S)
                if w.process.exitcode is None:
                    w.process.kill()
                    w.process.join(timeout=EXIT_WAIT_S)
                w.conn.close()
                try:
                    w.process.close()
                except ValueError:  # still running after all: the kernel reaps it with us
                    pass

    def __enter__(self) -> "LocalPool":
        return self

    def __exit__(self, exc_type, *exc: object) -> None:
        self.close(kill=exc_type is not None)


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
            self.pool = LocalPool(workers, record=recording, preload=preload)  # one BLAS thread, here too
            self.workers = workers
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
            pool.close(kill=kill)
        if self.client is not None:
            self.client.close()
            self.client = None

    def __enter__(self) -> "TaskRunner":
        return self

    def __exit__(self, exc_type, *exc: object) -> None:
        self.close(kill=exc_type is not None)
