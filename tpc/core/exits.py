"""The exit codes every ``tpc`` command follows, and the one place exceptions become them.

=====  ==================  ==========================================================================
code   name                meaning
=====  ==================  ==========================================================================
0      OK                  success (``check``: every constraint holds)
1      VIOLATION           ``check``: a constraint is violated; ``sweep``: it finished, but some rows
                           are "failed" or "timeout"
2      BAD_INPUT           bad input: scenario, settings, sweep file, result file, option, or an
                           output location that cannot or must not be written (nothing is solved)
3      NO_FLIGHT           ``solve``: the method found no flight (not a proof that none exists); the
                           stay-at-start trajectory was written instead (outcome "fallback")
4      SOLVER_FAILURE      ``solve``: a solver stage failed with nothing usable (or a local worker died
                           mid-task, or no trajectory meeting the minimum rates was found); nothing
                           was written
5      DEGRADED            ``solve``: a result was written and passed the checker, but a solver stage
                           failed on the way (outcome "degraded" in summary.json and on the last line),
                           or its ``--record`` recording could not be written (one warning line; the
                           result and its outcome untouched); ``sweep``: every row is "ok" but some
                           are degraded
70     INTERNAL_ERROR      an unexpected error (a bug): one line; the traceback with ``--debug``
130    INTERRUPTED         Ctrl-C or SIGTERM; nothing half-written is left (a sweep keeps its rows)
141    BROKEN_PIPE         the reader of standard output went away (``tpc export ... | head``)
=====  ==================  ==========================================================================

70 is EX_SOFTWARE of BSD's sysexits.h; 130 and 141 are the shell's 128 + SIGINT / SIGPIPE.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import traceback
import warnings
from typing import Callable, Iterator

from tpc.core.errors import (CheckFailedError, InfeasibleScenarioError, InputError, OutputExistsError,
                        ScenarioError, ScenarioWarning, SettingsError, SolverError, TPCError)

OK = 0
VIOLATION = 1
BAD_INPUT = 2
NO_FLIGHT = 3
SOLVER_FAILURE = 4
DEGRADED = 5
INTERNAL_ERROR = 70
INTERRUPTED = 130
BROKEN_PIPE = 141

#: (code, short meaning), in the README's order.
TABLE: tuple[tuple[int, str], ...] = (
    (OK, "success (check: feasible)"),
    (VIOLATION, "check: a constraint is violated; sweep: some rows failed or timed out"),
    (BAD_INPUT, "bad input or output location (nothing solved)"),
    (NO_FLIGHT, "solve: no flight found; the stay-at-start trajectory was written"),
    (SOLVER_FAILURE, "solve: a solver stage failed; nothing written"),
    (DEGRADED, "solve: result written, but a solver stage or the recording failed; sweep: some rows degraded"),
    (INTERNAL_ERROR, "unexpected error (a bug): one line, traceback with --debug"),
    (INTERRUPTED, "interrupted (Ctrl-C / SIGTERM); nothing half-written"),
    (BROKEN_PIPE, "the reader of standard output went away (e.g. tpc export | head)"),
)


def epilog_lines() -> str:
    """The exit-code table for a --help epilog."""
    return "exit codes:\n" + "\n".join(f"  {code:>3}  {text}" for code, text in TABLE)


def add_debug_flag(parser: argparse.ArgumentParser) -> None:
    """``--debug``: print the traceback of an unexpected error (exit 70 either way)."""
    parser.add_argument("--debug", action="store_true",
                        help="on an unexpected error (exit 70) also print its traceback")


def safe_text(text: object) -> str:
    """``text`` with control characters (terminal escapes, carriage returns, ...) shown as
    escapes, so that nothing read from a file can drive the terminal."""
    out = []
    for ch in str(text):
        code = ord(ch)
        if (code < 0x20 and ch != "\t") or 0x7F <= code < 0xA0 or ch in "\u2028\u2029":
            out.append(ch.encode("unicode_escape").decode("ascii"))
        else:
            out.append(ch)
    return "".join(out)


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type name when the message is empty)."""
    text = str(exc).strip()
    return safe_text(text.splitlines()[0] if text else type(exc).__name__)


@contextlib.contextmanager
def warning_lines(prog: str) -> Iterator[None]:
    """While inside: a :class:`~tpc.core.errors.ScenarioWarning` is one stderr line ``PROG: warning:
    ...`` (not Python's two-line form with the source file); other warnings as before."""
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, ScenarioWarning):
            print(f"{prog}: warning: {one_line(message)}", file=sys.stderr)
        else:
            previous(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


def run_guarded(command: Callable[[], int], *, prog: str = "tpc", debug: bool = False,
                interrupts: tuple[type[BaseException], ...] = (KeyboardInterrupt,),
                interrupted_text: str = "interrupted; no partial result was written") -> int:
    """Run ``command`` and turn what it raises into one stderr line and the exit code above (and
    a scenario's unit-slip warning into one line, :func:`warning_lines`)."""
    try:
        with warning_lines(prog):
            return command()
    except (ScenarioError, SettingsError, InputError, OutputExistsError) as exc:
        _say(prog, "error", exc)
        return BAD_INPUT
    except InfeasibleScenarioError as exc:
        _say(prog, "no flight found", exc)
        return NO_FLIGHT
    except (SolverError, CheckFailedError) as exc:
        _say(prog, "solver failure", exc)
        return SOLVER_FAILURE
    except TPCError as exc:  # e.g. SweepError: an input or option
        _say(prog, "error", exc)
        return BAD_INPUT
    except interrupts:
        print(f"{prog}: {interrupted_text}", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:  # e.g. `tpc export ... | head`: the reader left; say nothing more
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return BROKEN_PIPE
    except MemoryError:
        print(f"{prog}: internal error: out of memory (MemoryError); rerun with --debug for the traceback",
              file=sys.stderr)
        if debug:
            traceback.print_exc()
        return INTERNAL_ERROR
    except Exception as exc:  # noqa: BLE001 - the point: no unexpected error escapes as a traceback
        print(f"{prog}: internal error: {type(exc).__name__}: {one_line(exc)} (a bug in tpc; rerun with "
              "--debug for the traceback and report it)", file=sys.stderr)
        if debug:
            traceback.print_exc()
        return INTERNAL_ERROR


class Terminated(BaseException):
    """SIGTERM, raised inside :func:`sigterm_raises`; caught where Ctrl-C's KeyboardInterrupt is
    (exit 130, INTERRUPTED)."""


def _raise_terminated(signum, frame):  # pragma: no cover - exercised by subprocess tests
    raise Terminated()


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """Context: a SIGTERM inside it raises :class:`Terminated` in the main thread, so that the
    code it interrupts unwinds (a sweep's cluster closes, its finished rows stay) instead of the
    process dying at once by the signal's default action; the previous handler is back afterwards.
    Outside the main thread (where Python cannot install a handler) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _say(prog: str, kind: str, exc: BaseException) -> None:
    print(f"{prog}: {kind}: {one_line(exc)}", file=sys.stderr)


__all__ = ["OK", "VIOLATION", "BAD_INPUT", "NO_FLIGHT", "SOLVER_FAILURE", "DEGRADED", "INTERNAL_ERROR",
           "INTERRUPTED", "BROKEN_PIPE", "TABLE", "Terminated", "epilog_lines", "add_debug_flag", "safe_text", "one_line",
           "run_guarded", "sigterm_raises", "warning_lines"]


def code_of_outcome(outcome: str) -> int:
    """The exit code of a ``solve`` that wrote a result with this tpc.core.run_outcome outcome."""
    return {"ok": OK, "degraded": DEGRADED, "fallback": NO_FLIGHT}[outcome]
