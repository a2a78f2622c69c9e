"""Observers: how the solver reports progress without knowing who listens.

The solver calls an :class:`Observer` at stage boundaries and after every iteration. The default
:class:`Observer` does nothing (no cost when off); :class:`ProgressPrinter` is what ``tpc solve``
shows; a Rerun recorder implements the same three methods.
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
import sys
import threading
import time
from typing import TYPE_CHECKING, Any, Callable, TextIO

import numpy as np

from tpc.core.records import FieldMapping

if TYPE_CHECKING:  # pragma: no cover
    from tpc.core.records import IterationRecord


@dataclasses.dataclass(frozen=True, eq=True)
class StageStart(FieldMapping):
    """What :meth:`Observer.stage_started` is told about a loop that begins."""

    free_slots: int  # the decision slots the loop moves
    slot_weight: float | None = None  # their total slot weight (progress shows objective / weight); sum rate only
    objective: str | None = None  # the objective's name, when it is not the sum rate
    flight_mode: str | None = None  # "parallel" or "segments" (tpc.algorithms.jacobi, segments)
    groups: int | None = None  # flight mode "parallel": the UAV groups
    segment_slots: int | None = None  # flight mode "segments": the slots of a segment
    schedule: str | None = None  # flight mode "segments": the segment schedule


@dataclasses.dataclass(frozen=True, eq=True)
class StageEnd(FieldMapping):
    """What :meth:`Observer.stage_finished` is told about a loop that ended."""

    iterations: int
    objective: float | None = None  # the loop's last true objective (rounded to 6 decimals); rate loops


class Observer:
    """Receives solver events. Subclass and override what you need; every method is optional.

    Events of work done in worker processes (the joint scheme's hover candidates) are replayed
    afterwards in a fixed order (:meth:`replay`), so a recording does not depend on the workers.
    An observer with ``shows_live`` also receives them as they happen (:meth:`live`) and is then
    spared the replay of those already shown.
    """

    #: Receives worker events as they happen (:meth:`live`), e.g. a progress printer.
    shows_live = False

    def live(self, event: str, args: tuple) -> None:
        """A worker's event (``"stage_started"``, ``"iteration"`` with q = p = None, or
        ``"stage_finished"`` and its arguments) as it happens; only when ``shows_live``."""
        getattr(self, event)(*args)

    def replay(self, event: str, args: tuple, shown_live: bool) -> None:
        """A worker's event in the fixed order; ``shown_live``: it already reached :meth:`live`."""
        if not (shown_live and self.shows_live):
            getattr(self, event)(*args)

    def stage_started(self, stage: str, info: StageStart) -> None:
        """A stage (e.g. ``"hover"``, ``"fpp/m=42"``, ``"flight"``) begins."""

    def iteration(self, stage: str, record: "IterationRecord", q: np.ndarray, p: np.ndarray | None) -> None:
        """An iteration of ``stage`` finished; q [3, K, T] and p [K, T] are its iterate with anchors
        (metres, watts; p is None for FPP-SCA, which has no power)."""

    def stage_finished(self, stage: str, outcome: str, info: StageEnd) -> None:
        """A stage ended with ``outcome`` (e.g. ``"converged"``, ``"feasible"``)."""


#: solver_status of a loop's final power pass (tpc.core.records.POWER_PASS; not imported: this module
#: sits below the records only for typing).
_POWER_PASS = "power_pass"

#: ``tpc solve``'s heartbeat: a status line when no progress line came for this long (s), checked
#: every HEARTBEAT_POLL_S. The issue-26 target is no gap longer than 5 s; one step of a K = 8 solve
#: can take longer than that on a loaded machine (BENCHMARKS.md's issue-26 profile measures steps).
HEARTBEAT_S = 3.5
HEARTBEAT_POLL_S = 0.5

#: How many of a loop's last relative changes its convergence rate is taken over (the ETA).
ETA_RATE_WINDOW = 4


def stage_kind(stage: str) -> str:
    """Which iteration budget a stage's ETA uses: ``"hover"`` (``hover``, ``hover/...``),
    ``"fpp"`` (FPP-SCA: ``fpp/m=...``, ``fpp-back/...``; no ETA) or ``"sca"`` (every other rate
    loop), after any ``candidate-N/`` prefix."""
    bare = stage.split("/", 1)[1] if stage.startswith("candidate-") and "/" in stage else stage
    if bare == "hover" or bare.startswith("hover/"):
        return "hover"
    if bare.startswith("fpp"):
        return "fpp"
    return "sca"


def remaining_steps(changes: list[float], tol: float, left: int) -> tuple[int, bool]:
    """A rate loop's remaining steps from the relative changes of its true objective so far.

    The loop stops when a change is at most ``tol``. With the last :data:`ETA_RATE_WINDOW` changes
    shrinking at a geometric rate rho (their ratio per step, averaged geometrically), the changes
    reach ``tol`` after ``ceil(log(tol / c_last) / log(rho))`` more steps; at most ``left`` (the
    iteration budget still unused).

    Returns
    -------
    (int, bool)
        The steps, and whether they are the budget itself (the changes are not shrinking): an
        upper bound rather than an estimate.
    """
    if left <= 0 or (changes and changes[-1] <= tol):
        return 0, False
    window = changes[-ETA_RATE_WINDOW:]
    if len(window) >= 2 and window[0] > 0 and window[-1] > 0:
        rho = (window[-1] / window[0]) ** (1.0 / (len(window) - 1))
        if rho < 1.0:
            return min(left, max(1, math.ceil(math.log(tol / window[-1]) / math.log(rho)))), False
    return left, True


class _Loop:
    """What the printer keeps of one open stage for its ETA (times from the printer's clock)."""

    def __init__(self, now: float) -> None:
        self.last_event = now
        self.step_s: list[float] = []  # clock time between successive steps' reports
        self.values: list[float] = []  # true objective of each accepted iterate
        self.changes: list[float] = []  # relative change of each accepted step


class ProgressPrinter(Observer):
    """One line per stage and per iteration, on stderr by default.

    Rate stages print their objective per slot: the stage's objective (a weighted sum of the sum
    rate S[n] over its free slots; in the default scheme the hover slot carries the weight of the
    (N + 2 - 2m)/2 hover slots it stands for) divided by the sum of those weights, the
    ``slot_weight`` of the stage's start. That is an S-bar over the slots the stage optimises, in
    bit/s/Hz, comparable across the hover, flight and refinement stages and with the final S-bar;
    each iteration also shows its change from the last accepted iterate.

    With ``budgets`` each step of a rate stage from its second on also shows the stage's ETA, an
    estimate marked ``~``: its remaining steps (:func:`remaining_steps`: the relative change of its true objective
    extrapolated at its recent geometric rate down to the stage's tolerance, at most its unused
    iteration budget; ``<=`` and the budget itself where the change is not shrinking) times its
    median step time so far (the ``clock`` time between its steps' reports, so a step's power pass
    and checks are in it, and a candidate in a worker process is timed as its lines arrive). Stages
    after the current one are not included.

    Parameters
    ----------
    stream : TextIO, optional
        Where the lines go (default stderr).
    every : int
        Print every ``every``-th iteration.
    budgets : dict, optional
        ``{"hover": (tol, max_iter), "sca": (tol, max_iter)}``: each kind of stage's
        (:func:`stage_kind`) stopping tolerance on the relative change of its true objective and
        its iteration cap (``hover_tol``, ``hover_max_iter``; ``sca_tol``, ``sca_max_iter``); without
        it no ETA is shown.
    clock : callable, optional
        Seconds, monotone (default :func:`time.perf_counter`); tests inject a fake one.
    heartbeat_s : float, optional
        With :meth:`start`: a ``[status]`` line (what is running, for how long) whenever no line
        was printed for this long (:meth:`beat`, called by a daemon thread every :data:`HEARTBEAT_POLL_S`;
        Clarabel releases the GIL while it solves, so the thread runs then too). :meth:`close`
        stops the thread.
    """

    shows_live = True

    def __init__(self, stream: TextIO | None = None, every: int = 1,
                 budgets: dict[str, tuple[float, int]] | None = None,
                 clock: Callable[[], float] | None = None, heartbeat_s: float | None = None):
        self.stream = stream or sys.stderr
        self.heartbeat_s = heartbeat_s
        self._lock = threading.RLock()  # the heartbeat thread prints too
        self._last_line: float | None = None
        self._last_stage = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.every = max(1, every)
        self.budgets = dict(budgets or {})
        self.clock = clock or time.perf_counter
        self._weight: dict[str, float] = {}
        self._last: dict[str, float] = {}
        self._loops: dict[str, _Loop] = {}
        self._explained = False

    def _emit(self, text: str, stage: str) -> None:
        print(text, file=self.stream, flush=True)
        self._last_line, self._last_stage = self.clock(), stage

    def start(self) -> "ProgressPrinter":
        """Start the heartbeat thread (with ``heartbeat_s``); returns self."""
        if self.heartbeat_s and self._thread is None:
            # a worker forked meanwhile (tpc.run.pool) must not inherit a stream lock this thread holds:
            # every line is written under self._lock, held across the fork
            os.register_at_fork(before=self._lock.acquire, after_in_parent=self._lock.release,
                                after_in_child=self._lock.release)
            self._thread = threading.Thread(target=self._beat_loop, name="tpc-progress-heartbeat", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Stop the heartbeat thread (if any)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def _beat_loop(self) -> None:
        while not self._stop.wait(HEARTBEAT_POLL_S):
            self.beat()

    def beat(self) -> bool:
        """Print a ``[status]`` line if none was printed for ``heartbeat_s`` on the clock: the time
        since the last line, and each open stage with its step and how long that step has run
        (or, between stages, the stage of the last line). Returns whether it printed."""
        with self._lock:
            now = self.clock()
            if not self.heartbeat_s or self._last_line is None or now - self._last_line < self.heartbeat_s:
                return False
            running = [f"{stage} step {len(loop.step_s) + 1} ({_duration(now - loop.last_event)} so far)"
                       for stage, loop in self._loops.items()]
            what = ("running: " + ", ".join(running) if running else
                    f"between stages (after {self._last_stage or 'the start'})")
            self._emit(f"[status] {_duration(now - self._last_line)} since the last line; {what}", self._last_stage)
            return True

    def stage_started(self, stage: str, info: StageStart) -> None:
        with self._lock:
            self._stage_started(stage, info)

    def iteration(self, stage: str, record: "IterationRecord", q: np.ndarray, p: np.ndarray | None) -> None:
        with self._lock:
            self._iteration(stage, record)

    def stage_finished(self, stage: str, outcome: str, info: StageEnd) -> None:
        with self._lock:
            self._stage_finished(stage, outcome, info)

    def _stage_started(self, stage: str, info: StageStart) -> None:
        if not self._explained:
            self._emit("progress: S/slot = a stage's objective over its slots' total weight, in bit/s/Hz "
                       "(an S-bar over the slots it optimises); change = from the last accepted iterate", stage)
            if self.budgets:
                self._emit("progress: ~N s left = the stage's remaining steps (its objective's relative change "
                           "extrapolated at its recent rate down to its tolerance, at most its iteration budget; "
                           "'<=': the budget, the change not shrinking) x its median step time; later stages "
                           "not included", stage)
            self._explained = True
        self._last.pop(stage, None)
        self._loops[stage] = _Loop(self.clock())
        if info.get("slot_weight"):
            self._weight[stage] = float(info["slot_weight"])
        else:
            self._weight.pop(stage, None)
        extra = ", ".join(f"{k}={_fmt(v)}" for k, v in info.items())
        self._emit(f"[{stage}] start {extra}".rstrip(), stage)

    def _iteration(self, stage: str, record: "IterationRecord") -> None:
        weight = self._weight.get(stage)
        line = record.describe(weight, self._last.get(stage))
        if weight and record.accepted and record.true_objective is not None:
            self._last[stage] = record.true_objective / weight
        eta = self._eta(stage, record)
        if record.iteration % self.every:
            return
        self._emit(f"[{stage}] it {record.iteration:3d}  {line}{eta}", stage)

    def _eta(self, stage: str, record: "IterationRecord") -> str:
        """The stage's ETA after ``record`` (", ~N s left in stage (...)"), or "" when none is known."""
        loop = self._loops.get(stage)
        if loop is None or record.solver_status == _POWER_PASS:
            return ""
        now = self.clock()
        if record.iteration > 0:
            loop.step_s.append(now - loop.last_event)
        loop.last_event = now
        if not record.accepted or record.true_objective is None:
            return ""
        if loop.values:
            prev = loop.values[-1]
            loop.changes.append(abs(record.true_objective - prev) / max(abs(prev), 1e-12))
        loop.values.append(record.true_objective)
        budget = self.budgets.get(stage_kind(stage))
        if budget is None or len(loop.changes) < 2:  # no rate after one change: nothing to say yet
            return ""
        tol, max_iter = budget
        steps, bound = remaining_steps(loop.changes, tol, max_iter - record.iteration)
        if steps == 0:
            return ""
        step = statistics.median(loop.step_s)
        return (f", {'<=' if bound else '~'}{_duration(steps * step)} left in stage "
                f"({steps} {'budget ' if bound else ''}step{'' if steps == 1 else 's'} x {step:.2f} s)")

    def _stage_finished(self, stage: str, outcome: str, info: StageEnd) -> None:
        self._loops.pop(stage, None)
        weight = self._weight.get(stage)
        parts = []
        for k, v in info.items():
            if k == "objective" and weight and isinstance(v, (int, float)):
                parts.append(f"S/slot {v / weight:.6f} bit/s/Hz")
            else:
                parts.append(f"{k}={_fmt(v)}")
        self._emit(f"[{stage}] {outcome} {', '.join(parts)}".rstrip(), stage)


def _duration(seconds: float) -> str:
    """``4.2 s``, ``37 s``, ``12 min``."""
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 600:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} min"


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


class Fanout(Observer):
    """Forward every event to several observers."""

    def __init__(self, *observers: Observer):
        self.observers = [o for o in observers if o is not None]
        self.shows_live = any(o.shows_live for o in self.observers)

    def live(self, event, args):
        for o in self.observers:
            if o.shows_live:
                o.live(event, args)

    def replay(self, event, args, shown_live):
        for o in self.observers:
            o.replay(event, args, shown_live)

    def stage_started(self, stage, info):
        for o in self.observers:
            o.stage_started(stage, info)

    def iteration(self, stage, record, q, p):
        for o in self.observers:
            o.iteration(stage, record, q, p)

    def stage_finished(self, stage, outcome, info):
        for o in self.observers:
            o.stage_finished(stage, outcome, info)
