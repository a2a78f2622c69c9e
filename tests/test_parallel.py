"""tpc.run.parallel: the local worker pool and signals (in-process; the end-to-end signal runs of
``tpc solve`` are in tests/test_signals.py)."""

from __future__ import annotations

import concurrent.futures
import signal
import time

import pytest

from tpc.run.parallel import LocalPool


def _nap(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def test_a_signal_while_the_pool_waits_is_raised_between_polls_not_inside_concurrent_futures(monkeypatch):
    """A SIGINT that arrives while :meth:`LocalPool.map` waits is raised after the wait returned,
    never inside ``concurrent.futures.wait`` (which takes the futures' locks one by one: a
    KeyboardInterrupt between two of them leaves a lock held, and the shutdown that follows waits
    for it forever: a KeyboardInterrupt injected there made the old code's map hang for good; that
    this is the rare hang of test_signals' random trials is our explanation, not a proof); the
    signal is not lost, and the workers are stopped."""
    real_wait = concurrent.futures.wait
    raised_inside: list[bool] = []
    calls: list[int] = []

    def wait_with_a_signal(fs, timeout=None, return_when=concurrent.futures.ALL_COMPLETED):
        if not calls:
            calls.append(1)
            try:
                signal.raise_signal(signal.SIGINT)  # its Python handler runs before this returns
            except KeyboardInterrupt:
                raised_inside.append(True)
                raise
        return real_wait(fs, timeout=timeout, return_when=return_when)

    monkeypatch.setattr(concurrent.futures, "wait", wait_with_a_signal)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    pool = LocalPool(1)
    with pytest.raises(KeyboardInterrupt):
        pool.map(_nap, [0.5, 30.0])
    assert calls and not raised_inside
    assert pool._executor is None  # closed: the workers were killed, not waited for (30 s)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_map_without_signals_returns_in_task_order():
    with LocalPool(2) as pool:
        assert pool.map(_nap, [0.2, 0.0, 0.1]) == [0.2, 0.0, 0.1]
        assert pool.map(_nap, [0.0]) == [0.0]  # a second map on the same workers
