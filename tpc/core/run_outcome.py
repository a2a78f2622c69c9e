"""The overall outcome of a run, from its stage reports: never a silent degradation.

Every returned trajectory has passed the exact checker, but a stage can still have failed on the
way (a convex solve with no usable answer, or one whose point broke a constraint): the stage then
kept its last feasible iterate, and the result may be far from what the method reaches when it
works. Such a run is "degraded". A run in which the method found no flight at all returns the
stay-at-start trajectory instead (:func:`tpc.schemes.pipeline.stay_at_start`): "fallback".

    ok        every stage ran as designed (converged, reached its cap, or stopped at a tiny loss)
    degraded  a result was returned, but some loop ended 'solver_failed' or 'rejected_iterate'
    fallback  no fly-hover-fly flight was found; the result is the trivially feasible one

``summary.json`` carries it (``outcome``, ``failures``), the CLI prints it on its last line and
exits 0 / 5 / 3 for the three (README, exit codes). A 'stalled' loop is not a failure: it stops
when a step loses more than 1e-9 of the objective, which happens at convergence too (on random
layouts a stalled hover start typically lost 1e-8 relative).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable, Mapping

OK, DEGRADED, FALLBACK = "ok", "degraded", "fallback"
#: Loop outcomes (tpc.core.records.LoopOutcome values) that make a run degraded.
FAILED_LOOP_OUTCOMES = ("solver_failed", "rejected_iterate")


@dataclasses.dataclass(frozen=True)
class RunOutcome:
    """``outcome`` is OK, DEGRADED or FALLBACK; ``failures`` lists each failed loop as
    {stage, loop, outcome, reason}; ``reason`` says why a fallback was returned."""

    outcome: str
    failures: tuple[dict[str, str], ...] = ()
    reason: str = ""

    @property
    def failed_stages(self) -> list[str]:
        """The stages with a failed loop, in run order, each once."""
        return list(dict.fromkeys(f["stage"] for f in self.failures))

    def to_dict(self) -> dict[str, Any]:
        return {"outcome": self.outcome, "failed_stages": self.failed_stages,
                "failures": [dict(f) for f in self.failures], "fallback_reason": self.reason or None}

    def line(self) -> str:
        """The outcome in words, for the CLI's last line."""
        if self.outcome == FALLBACK:
            return f"outcome FALLBACK (no flight found, stayed at the start: {self.reason})"
        if self.outcome == DEGRADED:
            parts = "; ".join(f"{f['stage']}: {f['loop']} {f['outcome']}" for f in self.failures[:4])
            more = f"; +{len(self.failures) - 4} more" if len(self.failures) > 4 else ""
            return f"outcome DEGRADED ({parts}{more}; see summary.json)"
        return "outcome ok"


def assess(stages: Mapping[str, Any], fallback_reason: str | None = None) -> RunOutcome:
    """The outcome of a run with these StageReports (``stages`` may hold several schemes' stages,
    e.g. with the full-horizon benchmark); ``fallback_reason`` marks a fallback result."""
    failures = []
    for name, stage in stages.items():
        for loop in _loops(stage):
            if loop.outcome.value in FAILED_LOOP_OUTCOMES:
                failures.append({"stage": name, "loop": loop.stage, "outcome": loop.outcome.value,
                                 "reason": loop.reason})
        more = getattr(getattr(stage, "info", None), "failures", None)
        if callable(more):  # failures a stage records outside its loops (the joint candidate pool)
            failures += more()
    if fallback_reason:
        return RunOutcome(FALLBACK, tuple(failures), fallback_reason)
    return RunOutcome(DEGRADED if failures else OK, tuple(failures))


def _loops(stage: Any) -> Iterable[Any]:
    return getattr(stage, "loops", ()) or ()


__all__ = ["OK", "DEGRADED", "FALLBACK", "FAILED_LOOP_OUTCOMES", "RunOutcome", "assess"]
