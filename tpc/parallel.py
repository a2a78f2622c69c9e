"""Worker processes and dask clusters, shared by the joint scheme's hover candidates
(:mod:`tpc.joint`), the segment method's red-black schedule (:mod:`tpc.algorithms.segments`), the
parallel flight mode (:mod:`tpc.algorithms.jacobi`) and the sweeps (:mod:`tpc.sweep`): how local
workers are started, a check that an address is a dask scheduler before distributed waits on it,
and :class:`TaskRunner`, which maps independent subproblems in this process, in local worker
processes or on a dask cluster. Imports no other tpc module but the errors."""

from __future__ import annotations

import multiprocessing
import os
import socket
from typing import Any, Callable

from tpc.errors import SettingsError, TPCError

#: seconds to wait for a scheduler's TCP connection and its first dask frame.
CONNECT_TIMEOUT_S = 10.0
#: A local pool gets at most this many worker processes per CPU core (and never more than its
#: tasks): parallel_workers = 256 for K = 8 groups started 258 processes (issue 25).
MAX_WORKERS_PER_CORE = 4
#: The settings that name a dask scheduler, probed by :func:`probe_schedulers` before a solve.
SCHEDULER_SETTINGS = ("parallel_scheduler", "segment_scheduler")


class SchedulerError(TPCError, ValueError):
    """An address is malformed, unreachable, silent or not a dask scheduler (one line)."""


def start_method(record: bool) -> str | None:
    """"fork" (cheap), except while a recording is open: its Rerun sink runs threads of its own,
    and forking then can copy a lock another thread holds and hang the child (seen once in a
    fresh-clone `make test`), so a single-threaded fork server starts the workers instead. (NumPy's
    OpenBLAS threads are fork-safe: OpenBLAS registers fork handlers.) None: the platform default."""
    methods = multiprocessing.get_all_start_methods()
    if not record and "fork" in methods:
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
    """Probe every scheduler a ``tpc.settings.Settings`` names (:data:`SCHEDULER_SETTINGS`) with
    :func:`probe_scheduler`, so that an address that is not a reachable dask scheduler is a
    :class:`SettingsError` (exit 2) when the solve starts, not when its flight stage does
    (``tpc.pipeline.solve`` calls this first). Every non-empty address is probed, whether or not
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


def capped_workers(workers: int, tasks: int | None = None) -> int:
    """How many local worker processes to start for ``workers`` asked: at most ``tasks`` (the most
    tasks one map will run at once; None: not known) and :data:`MAX_WORKERS_PER_CORE` per core,
    at least 1. Results do not depend on it (each task's answer is computed alone)."""
    cap = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    if tasks is not None:
        cap = min(cap, tasks)
    return max(1, min(workers, cap))


class TaskRunner:
    """Maps a function over independent tasks: in this process, in ``workers`` local processes, or
    on the dask cluster at ``scheduler`` (an address; "" = local). Results come back in task order
    and do not depend on where they ran. ``setting`` names the setting that gave the address, for
    the one-line error when it is not a scheduler; ``preload`` lists modules a fork server
    imports once (the module of the mapped function). ``tasks`` is the most tasks one map will
    run (the groups, the segments of a colour, ...): the local pool is capped by
    :func:`capped_workers`. Inside a daemon process (a hover-candidate
    worker of tpc.joint may not start processes) the tasks run serially. Close it (or use it as a
    context manager) to stop the workers."""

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
        elif workers > 1 and not multiprocessing.current_process().daemon:
            # while a recording is open, a fork server, not fork (start_method)
            method = start_method(recording)
            ctx = multiprocessing.get_context(method)
            if method == "forkserver" and preload:
                ctx.set_forkserver_preload(list(preload))
            self.pool = ctx.Pool(workers, initializer=limit_blas_threads)
            self.workers = workers
            self._blas = limit_blas_threads()  # and in this process while the workers run
            self.where = f"{workers} processes"

    def map(self, fn: Callable[[Any], Any], tasks: list) -> list:
        if self.client is not None and len(tasks) > 1:
            return self.client.gather(self.client.map(fn, tasks, pure=False))
        if self.pool is not None and len(tasks) > 1:
            return self.pool.map(fn, tasks, chunksize=1)
        return [fn(t) for t in tasks]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None
            self._blas.restore_original_limits()
        if self.client is not None:
            self.client.close()
            self.client = None

    def __enter__(self) -> "TaskRunner":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
