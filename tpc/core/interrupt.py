"""Ctrl-C and SIGTERM during a long native solver call.

Python runs a signal handler only between bytecodes of the main thread, so a signal that arrives
while Clarabel factorises a large KKT system waits until ``solve()`` returns (seconds at K = 64).
Clarabel calls a termination callback once per interior-point iteration, and that callback is
Python: the pending handler runs there. :func:`native_call` swaps the Python-level SIGINT/SIGTERM
handlers for one that only records the signal, hands Clarabel a callback that then asks it to
stop (status ``CallbackTerminated``), and when the call returns restores the handlers and replays
the signal to the one that was installed (``KeyboardInterrupt`` for SIGINT, the CLI's SIGTERM
handler). So the stop comes one interior-point iteration after the signal, not one solve.

A signal whose disposition is not a Python handler (ignored, or the default action, as in the
local worker processes of :mod:`tpc.run.pool`) is left alone: it is either ignored or ends the
process at once. Outside the main thread nothing is swapped (Python delivers signals to the main
thread only).

:func:`deferred_signals` is the same context for code that must not be interrupted half-way but
ends soon on its own (starting and stopping worker processes, :class:`tpc.run.pool.LocalPool`):
a signal that arrives inside it is raised when it ends, not lost.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Callable, Iterator

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_pending: list[int] = []
_depth = 0


def _record(signum, frame) -> None:  # the handler while a native call runs
    _pending.append(signum)


def stop_requested(_info=None) -> bool:
    """The termination callback: True once a signal arrived during the native call."""
    return bool(_pending)


@contextlib.contextmanager
def native_call() -> Iterator[Callable[..., bool] | None]:
    """Context for one native solver call; yields the termination callback to hand the solver
    (None outside the main thread, where nothing can be interrupted this way)."""
    global _depth
    if threading.current_thread() is not threading.main_thread():
        yield None
        return
    saved: dict[int, Callable] = {}
    if _depth == 0:
        for sig in _SIGNALS:
            handler = signal.getsignal(sig)
            if callable(handler):
                saved[sig] = handler
                signal.signal(sig, _record)
    _depth += 1
    try:
        yield stop_requested
    finally:
        _depth -= 1
        if _depth == 0:
            for sig, handler in saved.items():
                signal.signal(sig, handler)
            if _pending:
                sig = _pending[0]
                _pending.clear()
                handler = saved.get(sig)
                if handler is not None:
                    handler(sig, None)  # raises KeyboardInterrupt (or the CLI's _Terminated)


def deferred_signals():
    """Context: SIGINT/SIGTERM that arrive inside it are raised (to the handler that was
    installed) when it ends; for short sections that must not stop half-way."""
    return native_call()


def forget() -> None:
    """In a new worker process (forked, maybe inside one of these contexts): no signal pending,
    no context open, so that its own solver calls are not stopped by its parent's signal."""
    global _depth
    _pending.clear()
    _depth = 0


__all__ = ["deferred_signals", "forget", "native_call", "stop_requested"]
