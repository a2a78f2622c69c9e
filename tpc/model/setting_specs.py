"""Every solver setting described once: :data:`SPECS` maps each field of
:class:`tpc.model.settings.Settings` to its :class:`Spec` (type, allowed range, unit, meaning).

The table checks values when a :class:`~tpc.model.settings.Settings` is constructed (a value out of
range raises :class:`~tpc.core.errors.SettingsError` naming the setting), parses ``--set
NAME=VALUE``, writes the ``Attributes`` section of the settings docstring and is what ``tpc
settings`` prints (:mod:`tpc.model.settings` does all of that). Its order is the dataclass's.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from tpc.core.errors import SettingsError


@dataclasses.dataclass(frozen=True)
class Spec:
    """How one setting is documented and checked.

    ``kind`` is int, float, bool or str. Numbers lie between ``lo`` and ``hi`` (open ends where
    ``lo_open``/``hi_open``; a float may be inf only when ``hi`` is inf and closed); a str is one
    of ``choices``, or any one-line string when ``choices`` is empty. ``unit`` is "" for counts and flags, "relative" for relative tolerances.
    """

    kind: type
    help: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    note: str = ""  # appended to the out-of-range message

    def range_text(self) -> str:
        """The allowed values in words: ``(0, 1)``, ``[1, 10000]``, ``true or false``, ..."""
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            if not self.choices:
                return "a string"
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        return (f"{'(' if self.lo_open else '['}{_num(self.lo)}, "
                f"{_num(self.hi)}{')' if self.hi_open else ']'}")

    def check(self, name: str, value: Any) -> None:
        """Raise :class:`SettingsError` (one line naming ``name``) unless ``value`` is allowed."""
        def fail(rule: str) -> SettingsError:
            return SettingsError(f"setting '{name}' = {value!r}: {rule}" + (f" {self.note}" if self.note else ""))

        if self.kind is bool:
            if not isinstance(value, bool):
                raise fail("must be true or false (a bool)")
            return
        if self.kind is str:
            if not self.choices:
                if not isinstance(value, str) or "\n" in value:
                    raise fail("must be a one-line string")
                return
            if value not in self.choices:
                raise fail("must be " + " or ".join(repr(c) for c in self.choices))
            return
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int) or not self._within(value):
                raise fail(f"must be an integer in {self.range_text()}")
            return
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not number or math.isnan(value) or (math.isinf(value) and not (value > 0 and self.hi == math.inf
                                                                          and not self.hi_open)):
            raise fail(f"must be a number in {self.range_text()}")
        if not self._within(value):
            raise fail(f"must be a number in {self.range_text()}")

    def _within(self, value: float) -> bool:
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below

    def parse(self, name: str, text: str) -> Any:
        """The value of a ``KEY=VALUE`` string for this setting (range not checked here)."""
        try:
            if self.kind is bool:
                low = text.strip().lower()
                if low not in ("true", "false"):
                    raise ValueError
                return low == "true"
            if self.kind is int:
                return int(text)
            if self.kind is float:
                return float(text)
        except ValueError:
            kind = {bool: "true or false", int: "an integer", float: "a number"}[self.kind]
            raise SettingsError(f"setting '{name}' = {text!r}: must be {kind}") from None
        return text


def _num(x: float | None) -> str:
    return "inf" if x == math.inf else f"{x:g}"


def _float(help: str, lo: float, hi: float, *, unit: str = "", lo_open: bool = True, hi_open: bool = True,
           note: str = "") -> Spec:
    return Spec(float, help, unit, lo, hi, lo_open, hi_open, note=note)


def _int(help: str, lo: int, hi: int, *, unit: str = "") -> Spec:
    return Spec(int, help, unit, lo, hi)


#: Every setting: type, range, unit and meaning (the order of the dataclass fields).
SPECS: dict[str, Spec] = {
    "sca_tol": _float(
        "Stop an SCA stage when the relative change of the TRUE objective between iterates is at "
        "most this (seed Algorithm 1, line 9).", 0.0, 1.0, unit="relative"),
    "sca_max_iter": _int("Iteration cap for the flight-phase and full-horizon SCA.", 1, 10000, unit="iterations"),
    "hover_tol": _float("Stopping tolerance of the hover-point SCA (step 1).", 0.0, 1.0, unit="relative"),
    "hover_max_iter": _int("Iteration cap of the hover-point SCA.", 1, 10000, unit="iterations"),
    "fpp_max_iter": _int("Iteration cap of one FPP-SCA feasibility check (step 2).", 1, 10000, unit="iterations"),
    "fpp_slack_tol_m2": _float(
        "delta of seed Algorithm 2: total slack below which a candidate m counts as feasible (the "
        "iterate must also pass the exact checker).", 0.0, math.inf, unit="m^2"),
    "fpp_stall_tol": _float(
        "FPP-SCA gives up on a candidate m when the slack sum's relative decrease between "
        "iterations falls below this while still above delta.", 0.0, 1.0, unit="relative"),
    "fpp_working_set_min_k": _int(
        "FPP-SCA from this many UAVs on: from its second step, build the separation rows (and "
        "slacks) of the pairs near enough to meet (their distance against the previous step's "
        "moves, tpc.algorithms.pairs.working_rows) and solve again with the rows its solution "
        "violates, until it violates none: the same step, smaller programs (model §6c). Below it, "
        "every row: the step's optimum is the same, but the point the solver returns on its flat "
        "parts is not, and the methods that start from it can end elsewhere; at K = 16 the stage "
        "took 5 s either way (BENCHMARKS.md, issue 16), at K = 32 21 s against 26 s.", 1, 100000,
        unit="UAVs"),
    "margin": _float(
        "Relative margin by which each convex subproblem tightens altitude, speed and separation "
        "bounds, so a solution within solver tolerance still passes the exact checker (tolerance "
        "1e-6).", 0.0, 1e-3, unit="relative", lo_open=False),
    "check_tol": _float("Relative tolerance of the exact checker.", 0.0, 1e-2, unit="relative"),
    "length_scale_m": _float(
        "Lengths are divided by this before cones are built (model §8); results are always "
        "reported in metres. The range is where the test layouts (seed-k4, K = 2, 3 and 8) all "
        "solve: on seed-k4 10 m and 10 km ended with rejected steps (outcome degraded) and 0.1 m "
        "found no flight, on a K = 2 layout 3 km ended degraded and 1e-3 m found no flight, and "
        "1e-300 or 1e100 crashed (issue 25, item 15).", 30.0, 1000.0, unit="m",
        lo_open=False, hi_open=False, note="(the solver's length unit; the default 100 m suits layouts of "
        "100 m to a few km)"),
    "solver_tol": _float(
        "Clarabel's feasibility and gap tolerances (the hover stage's one-slot steps use at most "
        "1e-8: tpc.algorithms.hover.HOVER_SOLVER_TOL).", 0.0, 1e-3, unit="relative"),
    "solver_tol_early": _float(
        "Inexact early steps: a rate SCA step (tpc.algorithms.sca.rate_sca) is solved to "
        "max(solver_tol, TOL_PER_CHANGE x the last step's relative change of the true objective), "
        "at most this (the first step: this); tight only near convergence. A step so solved that "
        "fails the exact checker or loses objective is solved again at solver_tol. Every rate loop, "
        "the hover stage's too (whose early steps may then be looser than its 1e-8 cap). 0 turns "
        "it off (every step at solver_tol).", 0.0, 1e-3, unit="relative", lo_open=False),
    "solver_reuse": Spec(
        bool, "Reuse one Clarabel solver across the steps of a rate SCA loop whose programs keep "
        "their sparsity pattern (DefaultSolver.update: new values, the symbolic factorisation "
        "kept; presolve off, so that updates are allowed)."),
    "solver_max_iter": _int("Clarabel's iteration cap per subproblem.", 1, 10000, unit="iterations"),
    "backend": Spec(
        str, '"clarabel": cone programs assembled directly for Clarabel (tpc.conic.clarabel_direct); '
        '"cvxpy": the same problems through CVXPY, the readable reference. The SCS fallback '
        "solves the same standard form (tpc.conic.scs_direct).", choices=("clarabel", "cvxpy")),
    "extrapolate": Spec(
        bool, "Expand each SCA step at an extrapolated point (positions moved on by beta times "
        "the last step, powers scaled geometrically) when that point is feasible and has a higher "
        "true objective; beta doubles up to 8 while this succeeds. Keeps the objective monotone; "
        "cuts iterations roughly threefold on seed-k4."),
    "power_polish_steps": _int(
        "Before an SCA step, up to this many projected-gradient steps on the exact sum rate in the "
        "powers alone, positions fixed (tpc.algorithms.power); each slot's sum rate can only rise. "
        "It removes the slow geometric power tail of the sqrt(p) surrogate; 0 turns it off. Used "
        "in the flight phase and the full-horizon SCA, not in the hover stage: there a link that "
        "fades fast leaves its UAV's hover point to the interior-point solver's tie-breaking (on "
        "seed-k4 the switched-off UAV 2's hover point then drifts about 200 m).", 0, 10000, unit="steps"),
    "power_polish_below": _float(
        "Polish only once the last SCA step changed the true objective by at most this: in the "
        "tail. Polishing from the first step (inf) converges fastest but commits early to "
        "switching links off, which the sqrt(p) surrogate cannot undo, and ends lower on average "
        "(BENCHMARKS.md, trade-off table).", 0.0, math.inf, unit="relative", hi_open=False,
        note="(inf polishes before every step)"),
    "hover_on_off_starts": Spec(
        bool, "The hover SCA also starts from the best on/off power pattern (each link at 0 or "
        "P_max; tpc.algorithms.power.best_on_off) at its initial guess and at its own answer, and "
        "keeps whichever hover solution has the higher sum rate. The sqrt(p) surrogate never "
        "switches a link from on to off or back, so a full-power start alone misses "
        "time-sharing-like optima (on two-link layouts the pipeline then lost to TDMA)."),
    "hover_candidates": _int(
        "Scheme joint: how many distinct hover solutions (by on/off pattern, best hover sum rate "
        "first) are carried through steps 2-3 and the refinement; the one with the best final "
        "S-bar is returned (tpc.schemes.joint). 0 = auto: 3 below parallel_min_k UAVs, 1 from it on "
        "(hover_candidates_for; what the others are worth at K = 16: BENCHMARKS.md's candidates "
        "table).", 0, 64, unit="candidates"),
    "candidate_workers": _int(
        "Scheme joint: worker processes for the hover candidates; 0 = auto: one per candidate, at "
        "most twice the usable cores (tpc.run.cores.usable_cores: CPU affinity and cgroup quota; "
        "with 3 candidates on 2 cores that finishes in 1.5 candidate times instead of 2), 1 solves "
        "them in this process. Results are identical for every value.", 0, 256, unit="processes"),
    "candidate_prune": _float(
        "Scheme joint: after every hover candidate's first flight loop (before its detour rounds "
        "and refinement) only the candidates whose S-bar there is at least (1 - this) times the "
        "best one's are finished (tpc.schemes.joint.prune_candidates; decided by value and index, so the "
        "worker count does not matter); inf (the default) finishes every candidate: the rule at "
        "0.025 lost S-bar on some of the 100 sweep layouts (REPLICATION.md, sweep prune-k4). "
        "BENCHMARKS.md's candidate-pruning block measures what it drops.", 0.0, math.inf, unit="relative",
        lo_open=False, hi_open=False, note="(inf finishes every candidate)"),
    "detour_rounds": _int(
        "Scheme joint: rounds of the silent-link detour move (tpc.algorithms.silent): a UAV silent "
        "at the hover flies straight to its own BS from some slot on, when that raises the exact "
        "objective, and the flight SCA restarts from there. 0 turns it off.", 0, 64, unit="rounds"),
    "joint_refine": Spec(
        bool, "Scheme joint: finish each candidate with an SCA over the whole horizon (its "
        "symmetric half, Lemma 1, when V_A = V_D) with the power pass, from the assembled "
        "fly-hover-fly result, and keep it when its S-bar is higher; this lets the hover points "
        "and the switch slot m move."),
    "objective_whole_max_slots": _int(
        "The objective stage (max-min, proportional fairness, any minimum rates: Lemma 1 not "
        "proved, model §10) solves the whole horizon beside the half one, from the sum-rate "
        "start, when N is at most this, and keeps the better answer; 0 = never. A cost rule: "
        "BENCHMARKS.md's issue-24 block measures both horizons' gain and time side by side on "
        "seed-k4 (N = 321) and the N = 81 layouts.", 0, 1_000_000, unit="slots"),
    "objective_tdma_start": Spec(
        bool, "The objective stage under max-min fairness (with or without minimum rates) also "
        "starts from orthogonal TDMA's time split (an LP, tpc.schemes.baselines.solve_tdma) on "
        "the seed's method's (scheme pipeline's) trajectory, beside the scheme's own sum-rate "
        "answer, and keeps the better answer: the sum-rate answer may leave a UAV the sum "
        "silences far from its BS, a local optimum max-min's SCA does not leave (REPLICATION.md, "
        "the price of fairness)."),
    "objective_met_start": Spec(
        bool, "The objective stage with minimum rates that its start does not meet: besides the run "
        "whose first phase maximises min_k R_bar_k / r_k to convergence, a second run from the same "
        "start stops that phase at its first point meeting every minimum rate (nearer the start's own "
        "allocation), and the better answer is kept (model §10; BENCHMARKS.md's issue-24 block)."),
    "objective_penalty_start": _float(
        "The objective stage for sum or weighted sum with minimum rates that its start does not "
        "meet: one more run from the same start whose first phase maximises the objective minus "
        "this times the total shortfall sum_k max(r_k - R_bar_k, 0) (soft minimum rates; bit/s/Hz "
        "of objective per bit/s/Hz short), so it moves from the sum-rate answer without "
        "equalising the UAVs, and goes on as the other runs from where it ends; the "
        "better answer is kept (model §10; BENCHMARKS.md's issue-24 block); 0 = no such run.",
        0.0, math.inf, lo_open=False, hi_open=True),
    "objective_jump": _float(
        "The objective stage under max-min fairness without minimum rates: after its runs, one "
        "more run from the best answer whose first phase maximises the sum rate minus a penalty "
        "on every UAV's shortfall below (1 + this) times the answer's max-min value, then max-min "
        "again; the better answer is kept (tpc.schemes.objective_jump, model §10; BENCHMARKS.md's "
        "max-min jump block measures 0.005, 0.02 and 0.05 on held-out layouts); 0 = no jump.",
        0.0, 1.0, lo_open=False, hi_open=False),
    "objective_patience": _int(
        "The objective stage's SCA (max-min, proportional fairness, minimum rates) converges once "
        "this many steps in a row changed the true objective by at most sca_tol; 1 = the first "
        "such step (the sum-rate stages' rule). A max-min SCA can pass through a stretch of tiny "
        "steps and then speed up again (model §10); BENCHMARKS.md's issue-24 block measures 1 "
        "beside the default 3 on the 20 layouts, value and time.", 1, 100, unit="steps"),
    "objective_workers": _int(
        "The objective stage: worker processes for its runs (each start on each horizon: up to 4 "
        "under max-min); 0 = auto: one per run, at most twice the usable cores "
        "(tpc.run.cores.usable_cores), 1 runs them in this process; with more than one, under "
        "max-min on one horizon the TDMA start's branch runs beside the scheme's solve from the "
        "start (model §10). Results are identical for every value.", 0, 256, unit="processes"),
    "objective_group_steps": Spec(
        bool, "The objective stage under weighted and proportional fairness without minimum rates: "
        "its loops follow flight_mode (the parallel mode's group steps from parallel_min_k UAVs on) "
        "instead of whole-block steps; max-min and minimum rates keep whole-block steps (model §10). "
        "Off by default: it trades value for time (BENCHMARKS.md's issue-24 block at K = 16)."),
    "flight_mode": Spec(
        str, 'The flight-phase and refinement SCA: "whole" solves each step over all the block\'s '
        'slots at once; "segments" runs block coordinate ascent over segments of segment_slots slots '
        "(tpc.algorithms.segments, model §6b; every iterate feasible, objective monotone, cost per "
        'sweep linear in slots); "parallel" splits each step across groups of UAVs (uav_groups), '
        "solved in parallel, with a monotone acceptance rule (tpc.algorithms.jacobi, model §6c); "
        '"auto" uses parallel when K >= parallel_min_k, else whole. The objective stage takes whole '
        "steps unless objective_group_steps (model §10). See BENCHMARKS.md, issue 16, for where each wins.",
        choices=("auto", "whole", "segments", "parallel")),
    "segment_slots": _int("Segment length of the segment method, in free slots.", 2, 100000, unit="slots"),
    "parallel_min_k": _int(
        'flight_mode "auto": the smallest K that uses the parallel mode (below it, "whole").', 1, 100000,
        unit="UAVs"),
    "segment_schedule": Spec(
        str, '"sweep": segments one after another, forward then backward; "red-black": the even '
        "segments, then the odd ones, each colour a set of independent problems solved in "
        "segment_workers processes (or on the dask cluster at segment_scheduler). Results do not "
        "depend on the worker count.", choices=("sweep", "red-black")),
    "segment_workers": _int(
        'Worker processes for the red-black schedule; 0 = auto: the usable cores '
        "(tpc.run.cores.usable_cores: CPU affinity and cgroup quota), 1: this process; inside a "
        "hover-candidate worker of scheme joint always this process.", 0, 256, unit="processes"),
    "segment_scheduler": Spec(
        str, 'Address of a running dask scheduler (e.g. "tcp://127.0.0.1:8786") on which the '
        'red-black schedule solves its segments; "" = local (segment_workers).', choices=()),
    "segment_skip_quiet": Spec(
        bool, "Segment method: skip a segment in a sweep when no slot in it or at its anchors "
        "gained more than the stopping tolerance (relative) in the last sweep; false solves every "
        "segment every sweep."),
    "prune_pairs": Spec(
        bool, "Segment method: build a pair's separation rows only where the two UAVs can come "
        "within d_min during the step (a reachability bound from the segment's anchors and the "
        "speed limits, tpc.algorithms.pairs, model §6b); the others provably cannot."),
    "uav_groups": _int(
        'flight_mode "parallel": how many groups of UAVs each step is split into (0: one UAV per '
        "group); groups are formed by bisecting the UAVs' start and BS positions "
        "(tpc.algorithms.jacobi.uav_groups).", 0, 100000, unit="groups"),
    "parallel_workers": _int(
        'flight_mode "parallel": worker processes for the groups\' steps, and in any flight mode for '
        "scheme joint's silent-link detour searches; 0 = auto: the usable cores "
        "(tpc.run.cores.usable_cores: CPU affinity and cgroup quota), 1: this process; inside a "
        "hover-candidate worker of scheme joint always this process. Results do not depend on the "
        "worker count.", 0, 256, unit="processes"),
    "parallel_switch": _float(
        'flight_mode "parallel": once a Jacobi iteration changes the true objective by at most this '
        "(relative), the loop goes on with whole-flight SCA steps from there (0: Jacobi steps to the "
        "end).", 0.0, 1.0, unit="relative", lo_open=False),
    "parallel_fast_solve": Spec(
        bool, 'flight_mode "parallel": solve each group step first with Clarabel\'s iterative '
        "refinement off and tolerances of at least 1e-5 (tpc.conic.step_solver.FAST_ATTEMPT), then as configured "
        "if that fails; every joint point is still checked exactly and kept only if it gains."),
    "parallel_group_step": Spec(
        str, 'flight_mode "parallel": the program of a group\'s step (model §6c). "surrogate": every '
        "BS's rate by its concave surrogate; \"linearised\": the rate of each BS whose UAV is outside "
        "the group by the tangent of its logarithm (the group keeps its own BSs' exponential cones "
        "only). SCS, the CVXPY backend and the every-group-failed fallback use \"surrogate\".",
        choices=("linearised", "surrogate")),
    "parallel_working_set": Spec(
        bool, 'flight_mode "parallel": build a group step\'s separation rows for the pairs near '
        "enough to meet (their distance against the previous iteration's moves, "
        "tpc.algorithms.pairs.working_rows) and solve again with the rows its solution violates, "
        "until it violates none: the same step, smaller programs (model §6c)."),
    "parallel_scheduler": Spec(
        str, 'Address of a running dask scheduler (e.g. "tcp://127.0.0.1:8786") on which the '
        'parallel mode solves its groups\' steps; "" = local (parallel_workers).', choices=()),
}
