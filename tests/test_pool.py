"""tpc.run.pool: the local worker pool and signals (in-process; the end-to-end signal runs of
``tpc solve`` are in tests/test_signals.py)."""

from __future__ import annotations

import multiprocessing.connection
import os
import signal
import struct
import time

import pytest

from tests.helpers import blas_threads as _blas_threads
from tpc.run import pool as run_pool
from tpc.run.pool import LocalPool, WorkerLost


def _nap(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def test_a_signal_while_the_pool_waits_is_raised_between_polls_not_inside_the_wait(monkeypatch):
    """A SIGINT that arrives while :meth:`LocalPool.map` waits is raised after the wait returned,
    never inside it (a handler raising inside library code can leave a lock or a half-read
    message behind: ``concurrent.futures.wait``, which the pool used before, takes the futures'
    locks one by one, and a KeyboardInterrupt between two of them left one held for the
    shutdown to wait on forever); the signal is not lost, and the workers are stopped."""
    real_wait = multiprocessing.connection.wait
    raised_inside: list[bool] = []
    calls: list[int] = []

    def wait_with_a_signal(objects, timeout=None):
        if not calls:
            calls.append(1)
            try:
                signal.raise_signal(signal.SIGINT)  # its Python handler runs before this returns
            except KeyboardInterrupt:
                raised_inside.append(True)
                raise
        return real_wait(objects, timeout=timeout)

    monkeypatch.setattr(multiprocessing.connection, "wait", wait_with_a_signal)
    # Ctrl-C's own handler, whatever this process was started with (a background job, as a CI
    # runner or `nohup make test` starts it, has SIGINT ignored)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        pool = LocalPool(1)
        t0 = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            pool.map(_nap, [0.5, 30.0])
        assert calls and not raised_inside
        assert pool.closed and time.monotonic() - t0 < 30.0  # the workers were killed, not waited for
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the pool's swap undone
    finally:
        signal.signal(signal.SIGINT, previous)


def _half_a_message(_task) -> None:
    """Write the start of a 1 MB message up this worker's pipe, then die: a worker killed while it
    sends (the out-of-memory killer, the pool's own kill after a signal)."""
    conn = run_pool._progress_conn
    os.write(conn.fileno(), struct.pack("!i", 1 << 20) + b"x" * 100)
    os._exit(3)


def test_a_worker_that_dies_mid_message_ends_the_map_with_worker_lost_not_a_hang():
    """The reader of a worker's pipe gets an end of file when the worker dies half-way through a
    message, because no other process holds the worker's end: WorkerLost, at once. (The pool
    used before shared one result pipe whose write end the parent held too: there the reader
    waited for the rest of the message forever, the hang of a SIGINT at a random moment of
    ``tpc solve``, about one in a hundred; tests/test_signals.py.)"""
    pool = LocalPool(2, progress=True)
    t0 = time.monotonic()
    with pytest.raises(WorkerLost, match="exited with code 3"):
        pool.map(_half_a_message, [0, 1])
    assert pool.closed and time.monotonic() - t0 < run_pool.EXIT_WAIT_S * 3


def test_a_task_error_is_raised_in_task_order_and_the_pool_serves_on():
    with LocalPool(2) as pool:
        with pytest.raises(ValueError, match="task 1"):
            pool.map(_fail_odd, [0, 1, 2, 3])
        assert pool.map(_nap, [0.0, 0.0]) == [0.0, 0.0]


def _fail_odd(i: int) -> int:
    if i % 2:
        raise ValueError(f"task {i}")
    return i


def test_a_map_without_signals_returns_in_task_order():
    with LocalPool(2) as pool:
        assert pool.map(_nap, [0.2, 0.0, 0.1]) == [0.2, 0.0, 0.1]
        assert pool.map(_nap, [0.0]) == [0.0]  # a second map on the same workers


def test_parallel_names_only_the_flight_mode_and_its_settings():
    """Issue 28, names: "parallel" meant three things. The worker-process pool is tpc.run.pool
    (no tpc.run.parallel), the helpers are named for what they run (the joint scheme's
    ``_run_candidates_in_workers``, the flight choice's ``use_jacobi``), and every name in the
    code that still says "parallel" is a user setting of the flight mode (tpc.model.setting_specs,
    kept for users' scenario files and sweep task ids); docs/architecture.md says which is which."""
    import importlib.util

    from tests.helpers import REPO_ROOT, package_identifiers
    from tpc.model.setting_specs import SPECS
    from tpc.schemes import flight, joint

    assert importlib.util.find_spec("tpc.run.parallel") is None
    assert callable(joint._run_candidates_in_workers) and callable(flight.use_jacobi)
    said = sorted(n for n in package_identifiers() if "parallel" in n.lower())
    assert said and all(n in SPECS for n in said), [n for n in said if n not in SPECS]
    doc = (REPO_ROOT / "docs" / "architecture.md").read_text()
    glossary = doc.split('## Which "parallel" is which', 1)[1].split("\n## ", 1)[0]
    for name in ('flight_mode = "parallel"', "parallel_workers", "tpc/run/pool.py", "_run_candidates_in_workers"):
        assert name in glossary, name


def test_every_local_pool_worker_and_its_parent_run_one_blas_thread(monkeypatch):
    """Issue 28 item 5, one BLAS-thread policy: a LocalPool's workers run one BLAS thread whoever
    made the pool (the joint scheme's candidates make it directly, with no initializer; before,
    only TaskRunner's workers were limited), the process that started them runs one while the
    pool is open and gets its own limit back when it closes; the sweep's task processes get the
    same policy through their environment (tpc.run.cores.one_blas_thread_env)."""
    from tpc.run.cores import BLAS_THREAD_VARS
    from tpc.sweep import isolation

    before = _blas_threads()
    assert before, "NumPy's BLAS is not visible to threadpoolctl"
    with LocalPool(2) as pool:
        inside = pool.map(_blas_threads, [0, 1, 2])
        here = _blas_threads()
    assert inside == [[1] * len(before)] * 3 and here == [1] * len(before)
    assert _blas_threads() == before
    for var in BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")  # a value the user set is theirs
    env = isolation._child_env()
    assert {v: env[v] for v in BLAS_THREAD_VARS} == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                                                            "MKL_NUM_THREADS": "3"}
