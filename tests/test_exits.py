"""tpc.core.exits: the exit-code table and run_guarded, the one place exceptions become exit
codes and one stderr line."""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest

from tpc.core import exits
from tpc.core.errors import (CheckFailedError, InfeasibleScenarioError, InputError, OutputExistsError, ScenarioError,
                             ScenarioWarning, SettingsError, SolverError, TPCError)


def _raise(exc: BaseException):
    def command() -> int:
        raise exc
    return command


@pytest.mark.parametrize("exc, code, kind", [
    (ScenarioError("'slots': must be >= 1"), exits.BAD_INPUT, "error"),
    (SettingsError("'solver_tol': must be in [1e-12, 1e-3]"), exits.BAD_INPUT, "error"),
    (InputError("'q': shape (3, 2) is not [3, K, N+2]"), exits.BAD_INPUT, "error"),
    (OutputExistsError("'r' exists; pass --overwrite"), exits.BAD_INPUT, "error"),
    (TPCError("a sweep option"), exits.BAD_INPUT, "error"),
    (InfeasibleScenarioError("stage 'fewest slots': no m fits"), exits.NO_FLIGHT, "no flight found"),
    (SolverError("stage 'hover': solver_error"), exits.SOLVER_FAILURE, "solver failure"),
    (CheckFailedError("speed limit broken"), exits.SOLVER_FAILURE, "solver failure"),
])
def test_deliberate_errors_are_their_code_and_one_line(capsys, exc, code, kind):
    assert exits.run_guarded(_raise(exc), prog="tpc solve") == code
    out, err = capsys.readouterr()
    assert out == "" and err == f"tpc solve: {kind}: {exc}\n"


def test_only_the_first_line_of_a_message_is_printed(capsys):
    assert exits.run_guarded(_raise(ScenarioError("'bs_m': bad\n  a second line\n")), prog="tpc") == exits.BAD_INPUT
    assert capsys.readouterr().err == "tpc: error: 'bs_m': bad\n"


def test_a_command_s_own_code_is_returned_as_it_is(capsys):
    assert exits.run_guarded(lambda: exits.DEGRADED) == exits.DEGRADED
    assert capsys.readouterr() == ("", "")


@pytest.mark.parametrize("exc", [RuntimeError("boom"), ZeroDivisionError("float division by zero"), KeyError("q"),
                                 MemoryError()])
def test_unexpected_errors_are_exit_70_and_the_traceback_only_with_debug(capsys, exc):
    assert exits.run_guarded(_raise(exc), prog="tpc") == exits.INTERNAL_ERROR
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tpc: internal error: ") and "--debug" in err
    assert exits.run_guarded(_raise(exc), prog="tpc", debug=True) == exits.INTERNAL_ERROR
    assert "Traceback (most recent call last)" in capsys.readouterr().err


def test_interrupts_are_130_with_the_command_s_words(capsys):
    class Stop(Exception):
        pass

    assert exits.run_guarded(_raise(KeyboardInterrupt())) == exits.INTERRUPTED
    assert capsys.readouterr().err == "tpc: interrupted; no partial result was written\n"
    assert exits.run_guarded(_raise(Stop()), prog="tpc sweep", interrupts=(KeyboardInterrupt, Stop),
                             interrupted_text="interrupted; the rows so far are kept") == exits.INTERRUPTED
    assert capsys.readouterr().err == "tpc sweep: interrupted; the rows so far are kept\n"
    assert exits.run_guarded(_raise(Stop())) == exits.INTERNAL_ERROR  # not named: a bug


def test_a_broken_pipe_is_141_and_silent():
    """The reader of stdout went away: exit 141, nothing more printed (a fresh process: run_guarded
    points stdout at /dev/null)."""
    code = ("import sys; from tpc.core.exits import run_guarded\n"
            "def command():\n    raise BrokenPipeError\n"
            "sys.exit(run_guarded(command))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == exits.BROKEN_PIPE == 141 and out.stdout == "" and out.stderr == ""


def test_a_scenario_warning_is_one_line_and_other_warnings_are_left_alone(capsys):
    """A ScenarioWarning is one ``PROG: warning:`` line; any other warning goes to the handler that
    was installed before, which is back in place afterwards."""
    seen = []

    def command() -> int:
        warnings.warn(ScenarioWarning("'bandwidth_hz' = 10: MHz meant?\nmore"), stacklevel=1)
        warnings.warn("something else", UserWarning, stacklevel=1)
        return exits.OK

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = lambda message, category, *rest: seen.append((category, str(message)))
        before = warnings.showwarning
        assert exits.run_guarded(command, prog="tpc check") == exits.OK
        assert warnings.showwarning is before
    assert capsys.readouterr().err == "tpc check: warning: 'bandwidth_hz' = 10: MHz meant?\n"
    assert seen == [(UserWarning, "something else")]


@pytest.mark.parametrize("text, shown", [
    ("plain name", "plain name"),
    ("tab\tkept", "tab\tkept"),
    ("\x1b[31mred\x1b[0m", "\\x1b[31mred\\x1b[0m"),
    ("back\rover", "back\\rover"),
    ("c1 \x9b control", "c1 \\x9b control"),
    ("line\u2028separator", "line\\u2028separator"),
    ("accents éü and ∑", "accents éü and ∑"),
])
def test_safe_text_escapes_control_characters_only(text, shown):
    assert exits.safe_text(text) == shown


def test_one_line_is_the_first_line_or_the_type_name():
    assert exits.one_line(ValueError("first\nsecond")) == "first"
    assert exits.one_line(ValueError("  \n")) == "ValueError"
    assert exits.one_line(RuntimeError("\x1b]0;title\x07")) == "\\x1b]0;title\\x07"


def test_the_table_has_every_code_once_and_the_epilog_lists_it():
    codes = [code for code, _ in exits.TABLE]
    assert codes == [exits.OK, exits.VIOLATION, exits.BAD_INPUT, exits.NO_FLIGHT, exits.SOLVER_FAILURE,
                     exits.DEGRADED, exits.INTERNAL_ERROR, exits.INTERRUPTED, exits.BROKEN_PIPE]
    assert codes == [0, 1, 2, 3, 4, 5, 70, 130, 141]
    lines = exits.epilog_lines().splitlines()
    assert lines[0] == "exit codes:" and len(lines) == len(codes) + 1
    assert [int(line.split()[0]) for line in lines[1:]] == codes


def test_solve_outcomes_map_to_their_codes():
    assert [exits.code_of_outcome(o) for o in ("ok", "degraded", "fallback")] == [0, 5, 3]
    with pytest.raises(KeyError):
        exits.code_of_outcome("solver_failed")


def test_debug_flag():
    import argparse

    parser = argparse.ArgumentParser()
    exits.add_debug_flag(parser)
    assert parser.parse_args(["--debug"]).debug is True and parser.parse_args([]).debug is False
