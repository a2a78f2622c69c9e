"""Solver settings: one keyword-only, frozen, validated dataclass with documented defaults.

Ranges are enforced at construction (like Clarabel's settings), and a value out of range raises
:class:`~tpc.errors.SettingsError` naming the setting.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from tpc.errors import SettingsError


@dataclasses.dataclass(frozen=True, kw_only=True)
class Settings:
    """Tolerances, iteration caps and numerical scaling for every stage.

    Attributes (default, allowed range):
        sca_tol: 1e-4, (0, 1). Stop an SCA stage when the relative change of the TRUE objective
            between iterates is at most this (seed Algorithm 1, line 9).
        sca_max_iter: 200, [1, 10000]. Iteration cap for the flight-phase and full-horizon SCA.
        hover_tol: 1e-6, (0, 1). Stopping tolerance of the hover-point SCA (step 1).
        hover_max_iter: 100, [1, 10000]. Iteration cap of the hover-point SCA.
        fpp_max_iter: 30, [1, 10000]. Iteration cap of one FPP-SCA feasibility check (step 2).
        fpp_slack_tol_m2: 1e-6, (0, inf). delta of seed Algorithm 2: total slack (m^2) below which
            a candidate m counts as feasible (the iterate must also pass the exact checker).
        fpp_stall_tol: 1e-3, (0, 1). FPP-SCA gives up on a candidate m when the slack sum's
            relative decrease between iterations falls below this while still above delta.
        margin: 1e-7, [0, 1e-3). Relative margin by which each convex subproblem tightens
            altitude, speed and separation bounds, so a solution within solver tolerance still
            passes the exact checker (tolerance 1e-6).
        check_tol: 1e-6, (0, 1e-2). Relative tolerance of the exact checker.
        length_scale_m: 100.0, (0, inf). Lengths are divided by this before cones are built
            (model §8); results are always reported in metres.
        solver_tol: 1e-8, (0, 1e-3). Clarabel's feasibility and gap tolerances.
        solver_max_iter: 200, [1, 10000]. Clarabel's iteration cap per subproblem.
        backend: "clarabel", one of "clarabel" (cone programs assembled directly for Clarabel,
            :mod:`tpc.clarabel_direct`) or "cvxpy" (the same problems through CVXPY, the readable
            reference). The SCS fallback always goes through CVXPY.
        extrapolate: True. Expand each SCA step at an extrapolated point (positions moved on by
            beta times the last step, powers scaled geometrically) when that point is feasible and
            has a higher true objective; beta doubles up to 8 while this succeeds. Keeps the
            objective monotone; cuts iterations roughly threefold on seed-k4.
        power_polish_steps: 50, [0, 10000]. Before an SCA step, up to this many projected-
            gradient steps on the exact sum rate in the powers alone, positions fixed
            (:mod:`tpc.algorithms.power`); each slot's sum rate can only rise. It removes the
            slow geometric power tail of the sqrt(p) surrogate; 0 turns it off. Used in the
            flight phase and the full-horizon SCA, not in the hover stage: there a link that
            fades fast leaves its UAV's hover point to the interior-point solver's tie-breaking
            (on seed-k4 the switched-off UAV 2's hover point then drifts about 200 m).
        power_polish_below: 1e-2, (0, inf]. Polish only once the last SCA step changed the true
            objective by at most this (relative): in the tail. Polishing from the first step
            (inf) converges fastest but commits early to switching links off, which the sqrt(p)
            surrogate cannot undo, and ends lower on average (BENCHMARKS.md, trade-off table).
        hover_on_off_starts: True. The hover SCA also starts from the best on/off power pattern
            (each link at 0 or P_max; :func:`tpc.algorithms.power.best_on_off`) at its initial
            guess and at its own answer, and keeps whichever hover solution has the higher sum
            rate. The sqrt(p) surrogate never switches a link from on to off or back, so a
            full-power start alone misses time-sharing-like optima (on two-link layouts the
            pipeline then lost to TDMA).
        hover_candidates: 3, [1, 64]. Scheme ``joint``: how many distinct hover solutions (by
            on/off pattern, best hover sum rate first) are carried through steps 2-3 and the
            refinement; the one with the best final S-bar is returned (:mod:`tpc.joint`).
        candidate_workers: 0, [0, 256]. Scheme ``joint``: worker processes for the hover
            candidates; 0 means one per CPU core (at most one per candidate), 1 solves them in
            this process. Results are identical for every value.
        detour_rounds: 2, [0, 64]. Scheme ``joint``: rounds of the silent-link detour move
            (:mod:`tpc.algorithms.silent`): a UAV silent at the hover flies straight to its own BS
            from some slot on, when that raises the exact objective, and the flight SCA restarts
            from there. 0 turns it off.
        joint_refine: True. Scheme ``joint``: finish each candidate with an SCA over the whole
            horizon (its symmetric half, Lemma 1, when V_A = V_D) with the power pass, from the
            assembled fly-hover-fly result, and keep it when its S-bar is higher; this lets the
            hover points and the switch slot m move.
        run_benchmark: True. Also run the full-horizon SCA "benchmark strategy" (seed §V) in
            :func:`tpc.pipeline.solve_with_benchmark`.
    """

    sca_tol: float = 1e-4
    sca_max_iter: int = 200
    hover_tol: float = 1e-6
    hover_max_iter: int = 100
    fpp_max_iter: int = 30
    fpp_slack_tol_m2: float = 1e-6
    fpp_stall_tol: float = 1e-3
    margin: float = 1e-7
    check_tol: float = 1e-6
    length_scale_m: float = 100.0
    solver_tol: float = 1e-8
    solver_max_iter: int = 200
    backend: str = "clarabel"
    extrapolate: bool = True
    power_polish_steps: int = 50
    power_polish_below: float = 1e-2
    hover_on_off_starts: bool = True
    hover_candidates: int = 3
    candidate_workers: int = 0
    detour_rounds: int = 2
    joint_refine: bool = True
    run_benchmark: bool = True

    def __post_init__(self) -> None:
        _open("sca_tol", self.sca_tol, 0.0, 1.0)
        _int("sca_max_iter", self.sca_max_iter, 1, 10000)
        _open("hover_tol", self.hover_tol, 0.0, 1.0)
        _int("hover_max_iter", self.hover_max_iter, 1, 10000)
        _int("fpp_max_iter", self.fpp_max_iter, 1, 10000)
        _open("fpp_slack_tol_m2", self.fpp_slack_tol_m2, 0.0, math.inf)
        _open("fpp_stall_tol", self.fpp_stall_tol, 0.0, 1.0)
        if not isinstance(self.margin, (int, float)) or not 0.0 <= self.margin < 1e-3:
            raise SettingsError(f"setting 'margin' = {self.margin!r}: must lie in [0, 1e-3)")
        _open("check_tol", self.check_tol, 0.0, 1e-2)
        _open("length_scale_m", self.length_scale_m, 0.0, math.inf)
        _open("solver_tol", self.solver_tol, 0.0, 1e-3)
        _int("solver_max_iter", self.solver_max_iter, 1, 10000)
        if self.backend not in ("clarabel", "cvxpy"):
            raise SettingsError(f"setting 'backend' = {self.backend!r}: must be 'clarabel' or 'cvxpy'")
        _int("power_polish_steps", self.power_polish_steps, 0, 10000)
        if not (isinstance(self.power_polish_below, (int, float)) and not isinstance(self.power_polish_below, bool)
                and self.power_polish_below > 0):
            raise SettingsError(f"setting 'power_polish_below' = {self.power_polish_below!r}: must be a number > 0 "
                                "(inf polishes before every step)")
        if not isinstance(self.extrapolate, bool):
            raise SettingsError(f"setting 'extrapolate' = {self.extrapolate!r}: must be a bool")
        if not isinstance(self.hover_on_off_starts, bool):
            raise SettingsError(f"setting 'hover_on_off_starts' = {self.hover_on_off_starts!r}: must be a bool")
        _int("hover_candidates", self.hover_candidates, 1, 64)
        _int("candidate_workers", self.candidate_workers, 0, 256)
        _int("detour_rounds", self.detour_rounds, 0, 64)
        if not isinstance(self.joint_refine, bool):
            raise SettingsError(f"setting 'joint_refine' = {self.joint_refine!r}: must be a bool")
        if not isinstance(self.run_benchmark, bool):
            raise SettingsError(f"setting 'run_benchmark' = {self.run_benchmark!r}: must be a bool")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> "Settings":
        return dataclasses.replace(self, **changes)


def _open(name: str, value: Any, lo: float, hi: float) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not lo < value < hi:
        raise SettingsError(f"setting '{name}' = {value!r}: must be a number in ({lo:g}, {hi:g})")


def _int(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise SettingsError(f"setting '{name}' = {value!r}: must be an integer in [{lo}, {hi}]")
