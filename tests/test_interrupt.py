"""tpc.core.interrupt: Ctrl-C and SIGTERM during a native solver call are recorded, turned into the
solver's termination callback, and raised to the handler that was installed once the call ends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import pytest

from tpc.core import interrupt


@pytest.fixture
def handlers():
    """Record every SIGINT / SIGTERM the test's own handlers receive; restore the old handlers."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    got: list[int] = []

    def handler(signum, frame):
        got.append(signum)

    for sig in saved:
        signal.signal(sig, handler)
    try:
        yield handler, got
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_native_call_stops_the_solver_and_reaches_the_handler_after(handlers, sig):
    handler, got = handlers
    with interrupt.native_call() as callback:
        assert callback is interrupt.stop_requested and not callback(None)
        assert signal.getsignal(signal.SIGINT) is not handler and signal.getsignal(signal.SIGTERM) is not handler
        os.kill(os.getpid(), sig)
        assert got == [] and callback(None)  # recorded, not handled yet: the solver is asked to stop
    assert got == [sig]  # replayed once, to the handler that was installed
    assert signal.getsignal(signal.SIGINT) is handler and signal.getsignal(signal.SIGTERM) is handler
    assert not interrupt.stop_requested()


def test_without_a_signal_nothing_is_replayed(handlers):
    handler, got = handlers
    with interrupt.native_call() as callback:
        assert not callback(None)
    assert got == [] and signal.getsignal(signal.SIGINT) is handler


def test_nested_calls_replay_when_the_outermost_ends(handlers):
    _, got = handlers
    with interrupt.native_call():
        with interrupt.native_call() as inner:
            os.kill(os.getpid(), signal.SIGTERM)
            assert inner(None)
        assert got == []  # the inner call ended: still deferred
    assert got == [signal.SIGTERM]


def test_a_deferred_section_raises_ctrl_c_when_it_ends_not_half_way():
    saved = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    reached = []
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupt.deferred_signals():
                os.kill(os.getpid(), signal.SIGINT)
                reached.append("the end of the section")
    finally:
        signal.signal(signal.SIGINT, saved)
    assert reached == ["the end of the section"]


def test_an_ignored_signal_is_left_alone(handlers):
    handler, _ = handlers
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    with interrupt.native_call():
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) is not handler  # a Python handler: swapped
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN and signal.getsignal(signal.SIGINT) is handler


def test_outside_the_main_thread_nothing_is_swapped(handlers):
    handler, _ = handlers
    seen = []

    def worker():
        with interrupt.native_call() as callback:
            seen.append((callback, signal.getsignal(signal.SIGINT)))

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen == [(None, handler)]


def test_a_forked_worker_forgets_its_parent_s_pending_signal():
    """forget() in a child forked inside a native call: no signal pending there, and the parent
    still gets its own once its call ends."""
    code = """
import os, signal, sys
from tpc.core import interrupt
got = []
signal.signal(signal.SIGINT, lambda s, f: got.append(s))
with interrupt.native_call():
    os.kill(os.getpid(), signal.SIGINT)
    pid = os.fork()
    if pid == 0:
        before = interrupt.stop_requested()
        interrupt.forget()
        os._exit(0 if before and not interrupt.stop_requested() else 1)
    _, status = os.waitpid(pid, 0)
print(os.waitstatus_to_exitcode(status), got)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["0", f"[{int(signal.SIGINT)}]"]
