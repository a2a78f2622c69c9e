"""What the solver reports, as typed records: one loop (:class:`LoopResult` and its
:class:`IterationRecord` history), one stage (:class:`StageReport` with a stage-specific ``info``
dataclass) and the enums that say how each ended.

This module imports nothing from the rest of :mod:`tpc`, so every layer (the SCA loops, the
observers, the recording, the pipeline, the result writer) can use these types without importing
a layer above it. ``summary.json`` is written from :meth:`StageReport.to_dict` and
:meth:`LoopResult.to_dict`: the field names of the ``info`` dataclasses are its keys (``m_l`` is
written ``m_L``), in field order.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar

import numpy as np

#: solver_status of the record of the final power pass (positions fixed, no convex solve).
POWER_PASS = "power_pass"


class LoopOutcome(str, enum.Enum):
    """How an SCA or FPP-SCA loop ended. "Did not converge" is never reported as "infeasible"."""

    CONVERGED = "converged"  # relative change of the true objective <= tolerance
    MAX_ITER = "max_iter"  # iteration cap reached; last iterate is feasible
    STALLED = "stalled"  # a step lost objective (solver inaccuracy); previous iterate kept
    SOLVER_FAILED = "solver_failed"  # the convex solver returned no usable solution; last iterate kept
    REJECTED = "rejected_iterate"  # the solver's point failed the exact check; last iterate kept
    FEASIBLE = "feasible"  # FPP-SCA reached a collision-free point
    INFEASIBLE = "infeasible"  # FPP-SCA slack stalled above delta (or cap reached)
    SKIPPED = "skipped"  # nothing to optimise (e.g. zero flight slots)


class InfeasibleCause(str, enum.Enum):
    """Why an FPP-SCA run ended :attr:`LoopOutcome.INFEASIBLE` (``LoopResult.infeasible_cause``)."""

    SLACK_STALLED = "slack_stalled"  # the slack sum stopped decreasing above delta
    ITERATION_CAP = "iteration_cap"  # fpp_max_iter iterations, slack still above delta
    STEP_INFEASIBLE = "step_infeasible"  # the convex step itself is infeasible (no slack can help)


class LegSource(str, enum.Enum):
    """Where a leg's collision-free start came from (step 2)."""

    LAYERED = "layered"  # the layered path is collision-free as it is
    FPP_SCA = "fpp-sca"  # FPP-SCA from the layered path


def _plain(value: Any) -> Any:
    """Dataclasses to dicts, enums to their values, tuples to lists (recursively)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


class FieldMapping(Mapping):
    """A typed record that also reads as the mapping of its set fields (None fields left out), in
    field order: ``r.status``, and ``r["status"]``, ``r.get("group")``, ``dict(r)``, ``{**r}`` as
    with the dicts of earlier versions (solver retries here; the observer's stage payloads,
    :mod:`tpc.model.observe`)."""

    def _set(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}

    def __getitem__(self, key: str) -> Any:
        return self._set()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._set())

    def __len__(self) -> int:
        return len(self._set())


@dataclasses.dataclass(frozen=True)
class Retry(FieldMapping):
    """One solver attempt of a convex step that was not used (:mod:`tpc.conic.step_solver`):
    which attempt, its status, why, and what the attempt policy decided."""

    attempt: str  # e.g. "clarabel", "clarabel-relaxed", "scs", "inexact (tol 1e-05)"
    status: str  # CVXPY's status names
    detail: str
    decision: str  # "retry" or "stop" (tpc.conic.step_solver.STATUS_POLICY)
    group: str | None = None  # the parallel flight mode's group step: its UAVs


@dataclasses.dataclass
class IterationRecord:
    """One iteration. Objectives are sums over the block's slots in bit/s/Hz (slack in m^2)."""

    iteration: int
    true_objective: float | None
    surrogate_objective: float | None
    slack_m2: float | None
    min_separation_m: float
    solver_status: str
    accepted: bool
    solve_time_s: float
    compile_time_s: float
    wall_time_s: float
    solver_iterations: int | None
    retries: list[Retry] = dataclasses.field(default_factory=list)  # failed solve attempts before this point
    kept_pairs: int | None = None  # segment runs (tpc.algorithms.segments): pair rows built this sweep
    pairs_total: int | None = None  # ... and the rows an unpruned sweep would build
    segments: str | None = None  # segment runs: the sweep (schedule, segments, cuts)
    segment_cuts: list | None = None  # segment runs: free-slot index where each segment after the first starts
    step_size: float | None = None  # parallel runs (tpc.algorithms.jacobi): the step length taken along the groups' joint step
    groups: str | None = None  # parallel runs: the step (groups, where they ran, which move was kept)

    def describe(self, slot_weight: float | None = None, previous: float | None = None) -> str:
        """One line. With ``slot_weight`` (the sum of the block's slot weights) the objectives are
        shown per slot, objective / slot_weight in bit/s/Hz (an S-bar over the block's slots), with
        the change from ``previous`` (the last accepted per-slot value)."""
        parts = []
        if slot_weight:
            if self.true_objective is not None:
                per = self.true_objective / slot_weight
                change = "" if previous is None else f" (change {per - previous:+.3e})"
                parts.append(f"S/slot {per:.6f} bit/s/Hz{change}")
            if self.surrogate_objective is not None:
                parts.append(f"surrogate {self.surrogate_objective / slot_weight:.6f} bit/s/Hz")
        else:
            if self.true_objective is not None:
                parts.append(f"objective {self.true_objective:.6f}")
            if self.surrogate_objective is not None:
                parts.append(f"surrogate {self.surrogate_objective:.6f}")
        if self.slack_m2 is not None:
            parts.append(f"slack {self.slack_m2:.3e} m^2")
        parts.append(f"min sep {self.min_separation_m:.2f} m")
        parts.append(f"{self.solver_status}{'' if self.accepted else ' (rejected)'}")
        if self.segments:
            parts.append(self.segments)
        if self.groups:
            parts.append(self.groups)
        if self.kept_pairs is not None:
            parts.append(f"pairs kept {self.kept_pairs}/{self.pairs_total}")
        if self.retries:
            parts.append("retries: " + "; ".join(f"{r['attempt']} -> {r['status']}" for r in self.retries))
        parts.append(f"solve {self.solve_time_s * 1e3:.0f} ms / wall {self.wall_time_s * 1e3:.0f} ms")
        return ", ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["retries"] = [dict(r) for r in self.retries]  # a Retry's set fields, as in summary.json before
        return out


@dataclasses.dataclass
class LoopResult:
    """The outcome, the final (feasible) iterate and the history of one loop."""

    stage: str
    outcome: LoopOutcome
    q: np.ndarray  # [3, K, M] metres (free slots only)
    p: np.ndarray | None  # [K, M] watts
    history: list[IterationRecord]
    reason: str = ""
    slack: np.ndarray | None = None  # [pairs, M] m^2, FPP-SCA only
    #: FPP-SCA only: why an INFEASIBLE run ended (None otherwise); not written to summary.json
    infeasible_cause: InfeasibleCause | None = None

    @property
    def iterations(self) -> int:
        """Convex subproblems solved (accepted or not), excluding the initial point."""
        return sum(1 for r in self.history if r.iteration > 0 and r.solver_status != POWER_PASS)

    def timing(self) -> dict[str, float]:
        return {
            "solve_time_s": float(sum(r.solve_time_s for r in self.history)),
            "compile_time_s": float(sum(r.compile_time_s for r in self.history)),
            "wall_time_s": float(sum(r.wall_time_s for r in self.history)),
        }

    def objective_history(self) -> list[float]:
        """True objective of every accepted iterate, the initial point first."""
        return [r.true_objective for r in self.history if r.accepted and r.true_objective is not None]

    def to_dict(self) -> dict[str, Any]:
        out = {
            "stage": self.stage,
            "outcome": self.outcome.value,
            "reason": self.reason,
            "iterations": self.iterations,
            "objective_history": self.objective_history(),
            "history": [r.to_dict() for r in self.history],
            "retries": [{"iteration": r.iteration, **x} for r in self.history for x in r.retries],
        }
        out.update(self.timing())
        return out


# ---- what each stage reports beside its loops (StageReport.info) --------------------------------------


@dataclasses.dataclass
class StageInfo:
    """Base of the stage-specific records; :meth:`to_dict` gives their summary.json keys."""

    #: attribute name -> summary.json key, where they differ
    KEYS: ClassVar[dict[str, str]] = {"m_l": "m_L"}

    def to_dict(self) -> dict[str, Any]:
        return {self.KEYS.get(f.name, f.name): _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclasses.dataclass
class HoverCandidateRow:
    """One distinct hover solution (by on/off pattern)."""

    label: str
    on: list[int]
    sum_rate_bps_hz: float


@dataclasses.dataclass
class HoverInfo(StageInfo):
    """Step 1: the chosen hover points and every distinct hover solution found."""

    q_h_m: list[list[float]]  # [K][3] metres
    p_h_w: list[float]  # [K] watts
    sum_rate_bps_hz: float
    sum_rate_at_p_max_bps_hz: float
    on_off_start: list[int] | None  # the on/off pattern of the start that won, None: the P_max start
    reason: str
    candidates: list[HoverCandidateRow]


@dataclasses.dataclass
class BlockingPair:
    """A UAV pair (0-based) whose separation rows kept FPP-SCA's slack above delta."""

    pair: list[int]
    slack_m2: float
    slots: list[int]  # first (at most 10) free slots with slack, 1-based within the leg


@dataclasses.dataclass
class SlotAttempt:
    """One m tried by the slot search."""

    m: int
    feasible: bool
    source: LegSource | None
    fpp_iterations: int
    blocking_pairs: list[BlockingPair]


@dataclasses.dataclass
class SlotSearchInfo(StageInfo):
    """Step 2: m_L, the m found and every m tried (in increasing m)."""

    m_l: int
    m: int
    m_k: list[int]
    attempts: list[SlotAttempt]
    forced_by_pairs: list[list[int]]
    search: str = "galloping from m_L then bisection; feasibility by layered path or FPP-SCA"


@dataclasses.dataclass
class InitInfo(StageInfo):
    """The initial (layered) trajectory and the SCA's feasible start."""

    source: LegSource
    layers_m: list[float] | None
    layered_feasible: bool
    layered_average_sum_rate_bps_hz: float
    sca_start_average_sum_rate_bps_hz: float


@dataclasses.dataclass
class ReasonInfo(StageInfo):
    """A stage of SCA loops that reports only why they ended."""

    reason: str


@dataclasses.dataclass
class Detour:
    """A silent UAV's detour taken by the joint scheme (:mod:`tpc.algorithms.silent`); 1-based."""

    uav: int
    depart_slot: int
    objective_before_bps_hz: float
    detour_bps_hz: float
    after_sca_bps_hz: float


@dataclasses.dataclass
class JointFlightInfo(StageInfo):
    """The joint scheme's flight SCA: whether the hover slot was free, and the detours taken."""

    reason: str
    hover_slot_free: bool
    detours: list[Detour]


@dataclasses.dataclass
class RefineInfo(StageInfo):
    """The joint scheme's refinement over the (half) horizon; ``kept`` when it raised S-bar."""

    reason: str
    kept: bool


@dataclasses.dataclass
class ObjectiveInfo(StageInfo):
    """The objective stage (model §10): the objective's name, the phases run (``penalty``,
    ``min-rates``, ``max-min``, then the objective's kind; ``whole:...`` for the whole-horizon run
    beside the half), its exact value at the sum-rate start and at the end, the horizons solved
    (``half``, ``whole``) and the one kept; with several starts (settings ``objective_tdma_start``,
    ``objective_met_start``, ``objective_penalty_start``) the start kept (``sum``: the scheme's
    sum-rate answer; ``tdma``: TDMA on the seed's method's trajectory; ``met`` / ``tdma-met``: the
    same start with the minimum-rate phase stopped once the rates are met; ``penalty``: the sum-rate
    answer with a first phase penalising the shortfall; ``jump``: the max-min jump from the best of
    those, setting ``objective_jump``) and each start's final value."""

    objective: str
    phases: list[str]
    start_value: float
    value: float
    horizons: list[str] = dataclasses.field(default_factory=list)
    kept: str = ""
    start: str = "sum"
    start_values: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class AssemblyInfo(StageInfo):
    """Assembly by Lemmas 1-2."""

    lemma1_mirrored: bool
    hover_slots: int


@dataclasses.dataclass
class CandidateRow:
    """One hover candidate of the joint scheme (1-based ``candidate``)."""

    candidate: int
    label: str
    on: list[int]
    hover_sum_rate_bps_hz: float
    ok: bool
    error: str
    m: int
    sbar_bps_hz: float | None
    refined: bool
    #: the candidate stopped on a solver failure (not on an infeasible slot count): the pool's
    #: choice may then be worse than a working solver would give, so the run is degraded
    solver_failed: bool = False
    #: S-bar of its assembly after the first flight loop (the pruning point), None if it failed first
    flight_sbar_bps_hz: float | None = None
    #: S-bar of its fly-hover-fly assembly after the detour rounds, before the refinement
    assembled_sbar_bps_hz: float | None = None
    #: why it was not finished (setting ``candidate_prune``; ok is then false), "" when it was
    pruned: str = ""
    #: seconds of its stages that ran: "fewest_slots", "first_flight", "detours", "refine"
    times_s: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class CandidatesInfo(StageInfo):
    """The joint scheme's candidate pool: workers, the chosen one (1-based) and the table."""

    workers: int
    chosen: int
    table: list[CandidateRow]

    def failures(self) -> list[dict[str, str]]:
        """The candidates that stopped on a solver failure, as :func:`tpc.core.run_outcome.assess`
        failure entries (an unchosen candidate's failure degrades the run too)."""
        return [{"stage": "candidates", "loop": f"candidate-{r.candidate}", "outcome": "solver_failed",
                 "reason": r.error} for r in self.table if r.solver_failed]


@dataclasses.dataclass
class FallbackInfo(StageInfo):
    """The stay-at-start fallback: why no flight was found."""

    reason: str


@dataclasses.dataclass
class StageReport:
    """What one stage did: outcome, iterations, true objective per iteration and its timing."""

    name: str
    outcome: str
    wall_time_s: float
    loops: list[LoopResult] = dataclasses.field(default_factory=list)
    info: StageInfo | None = None

    def to_dict(self) -> dict[str, Any]:
        """The stage's entry in summary.json: totals, the loops, then the ``info`` fields."""
        solve = sum(lp.timing()["solve_time_s"] for lp in self.loops)
        comp = sum(lp.timing()["compile_time_s"] for lp in self.loops)
        return {
            "outcome": self.outcome,
            "iterations": int(sum(lp.iterations for lp in self.loops)),
            "objective_history": [lp.objective_history() for lp in self.loops if lp.p is not None],
            "wall_time_s": self.wall_time_s,
            "solver_time_s": solve,
            "compile_time_s": comp,
            "loops": [lp.to_dict() for lp in self.loops],
            **({} if self.info is None else self.info.to_dict()),
        }


__all__ = ["POWER_PASS", "LoopOutcome", "InfeasibleCause", "LegSource", "IterationRecord", "LoopResult",
           "StageInfo", "HoverCandidateRow", "HoverInfo", "BlockingPair", "SlotAttempt", "SlotSearchInfo",
           "InitInfo", "ReasonInfo", "Detour", "JointFlightInfo", "RefineInfo", "ObjectiveInfo", "AssemblyInfo", "CandidateRow",
           "CandidatesInfo", "FallbackInfo", "StageReport"]


@dataclasses.dataclass
class HoverPoints:
    """One hover solution: positions q_h [3, K] (m), powers p_h [K] (W) and its one-slot sum rate."""

    q_h: np.ndarray  # [3, K]
    p_h: np.ndarray  # [K]
    sum_rate_bps_hz: float
    sum_rate_at_p_max_bps_hz: float
    #: the distinct hover solutions found (different on/off patterns), best hover sum rate first;
    #: ``candidates[0]`` is this one. Each is a HoverPoints with an empty candidates list.
    candidates: list["HoverPoints"] = dataclasses.field(default_factory=list)
    label: str = "sca"

    @property
    def on_pattern(self) -> tuple[int, ...]:
        """1 for each link on at the hover (power above 1e-3 of the largest hover power), else 0."""
        return tuple(int(x) for x in (self.p_h > 1e-3 * float(np.max(self.p_h, initial=0.0) or 1.0)))
