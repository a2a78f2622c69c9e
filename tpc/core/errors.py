"""Error hierarchy.

Every error the package raises on purpose derives from :class:`TPCError`, carries a one-line
message that names the field or stage at fault and says what to try, and is printed by the CLI
without a traceback.
"""

from __future__ import annotations


class TPCError(Exception):
    """Base class of every deliberate error in ``tpc``."""


class ScenarioError(TPCError, ValueError):
    """A scenario file or value is malformed or breaks a rule (names the field)."""


class InputError(TPCError, ValueError):
    """An array or file handed to the package has the wrong shape, type or content."""


class SettingsError(TPCError, ValueError):
    """A solver setting is out of its documented range (names the setting)."""


class InfeasibleScenarioError(TPCError):
    """The scenario admits no solution of the fly-hover-fly form (names the stage)."""


class SolverError(TPCError):
    """A convex subproblem failed in a way the stage cannot recover from (names stage, iteration,
    raw solver status)."""


class CheckFailedError(TPCError):
    """A trajectory failed the exact constraint checker; it is never returned silently."""


class OutputExistsError(TPCError):
    """The output folder exists already; pass ``--overwrite`` to replace it."""


class OutputError(TPCError, ValueError):
    """The result folder or recording cannot, or must not, be written (one line: the path and why);
    checked before any compute (:mod:`tpc.io.output_claim`)."""


class ScenarioWarning(UserWarning):
    """A scenario value that is legal but probably a unit slip (``bandwidth_hz = 10``: MHz meant?);
    the command line prints it as one ``warning:`` line and goes on."""


def did_you_mean(name: object, known) -> str:
    """``"; did you mean 'slots'?"`` for the known name closest to ``name`` (difflib's
    ``get_close_matches``, cutoff 0.6), or ``""`` when none is close."""
    import difflib

    if not isinstance(name, str):
        return ""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f"; did you mean '{close[0]}'?" if close else ""
