"""Observers: how the solver reports progress without knowing who listens.

The solver calls an :class:`Observer` at stage boundaries and after every iteration. The default
:class:`Observer` does nothing (no cost when off); :class:`ProgressPrinter` is what ``tpc solve``
shows; a Rerun recorder implements the same three methods.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from tpc.algorithms.sca import IterationRecord


class Observer:
    """Receives solver events. Subclass and override what you need; every method is optional."""

    def stage_started(self, stage: str, info: dict[str, Any]) -> None:
        """A stage (e.g. ``"hover"``, ``"fpp/m=42"``, ``"flight"``) begins."""

    def iteration(self, stage: str, record: "IterationRecord", q: np.ndarray, p: np.ndarray | None) -> None:
        """An iteration of ``stage`` finished; q [3, K, T] and p [K, T] are its iterate with anchors
        (metres, watts; p is None for FPP-SCA, which has no power)."""

    def stage_finished(self, stage: str, outcome: str, info: dict[str, Any]) -> None:
        """A stage ended with ``outcome`` (e.g. ``"converged"``, ``"feasible"``)."""


class ProgressPrinter(Observer):
    """One line per stage and per iteration, on stderr by default."""

    def __init__(self, stream: TextIO | None = None, every: int = 1):
        self.stream = stream or sys.stderr
        self.every = max(1, every)

    def stage_started(self, stage: str, info: dict[str, Any]) -> None:
        extra = ", ".join(f"{k}={v}" for k, v in info.items())
        print(f"[{stage}] start {extra}".rstrip(), file=self.stream, flush=True)

    def iteration(self, stage: str, record: "IterationRecord", q: np.ndarray, p: np.ndarray | None) -> None:
        if record.iteration % self.every:
            return
        print(f"[{stage}] it {record.iteration:3d}  {record.describe()}", file=self.stream, flush=True)

    def stage_finished(self, stage: str, outcome: str, info: dict[str, Any]) -> None:
        extra = ", ".join(f"{k}={v}" for k, v in info.items())
        print(f"[{stage}] {outcome} {extra}".rstrip(), file=self.stream, flush=True)


class Fanout(Observer):
    """Forward every event to several observers."""

    def __init__(self, *observers: Observer):
        self.observers = [o for o in observers if o is not None]

    def stage_started(self, stage, info):
        for o in self.observers:
            o.stage_started(stage, info)

    def iteration(self, stage, record, q, p):
        for o in self.observers:
            o.iteration(stage, record, q, p)

    def stage_finished(self, stage, outcome, info):
        for o in self.observers:
            o.stage_finished(stage, outcome, info)
