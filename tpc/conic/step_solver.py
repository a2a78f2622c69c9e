"""Solving one convex step: the attempts, what each solver status means, the retry loop, and the
typed result. This is the one place that policy lives; both backends only run the attempt they
are given.

Import order (no module imports an upper one): :mod:`tpc.model.block` <- :mod:`tpc.conic.subproblem` (the
descriptions) <- :mod:`tpc.conic.clarabel_direct`, :mod:`tpc.conic.cvxpy_backend` (the backends) <- this module <-
:mod:`tpc.algorithms.sca`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.conic import clarabel_direct, scs_direct
from tpc.core.records import Retry
from tpc.model.block import Block, SolveInfo
from tpc.model.settings import Settings
from tpc.conic.attempt import Attempt, AttemptOptions
from tpc.conic.subproblem import Description, describe_fpp_step, describe_rate_step

#: What a stage does with each solver status (CVXPY's names for Clarabel's raw statuses:
#: Solved -> optimal, AlmostSolved -> optimal_inaccurate, MaxIterations/MaxTime -> user_limit,
#: NumericalError/InsufficientProgress/Unsolved -> solver_error, (Almost)PrimalInfeasible ->
#: infeasible(_inaccurate), (Almost)DualInfeasible -> unbounded(_inaccurate)).
#: "accept": use the point (it must still pass the exact checker and, for SCA, not lose
#: objective); "retry": next attempt of SOLVE_ATTEMPTS; "stop": no retry can help (FPP-SCA reads
#: "infeasible" as "the margin-tightened speed and altitude limits admit no path": not a proof for
#: the scenario, whose stay-at-start trajectory is always feasible). Every SCA subproblem expanded
#: at a feasible point is feasible and bounded, so infeasible/unbounded there are numerical
#: trouble and are retried too.
STATUS_POLICY: dict[str, str] = {
    "optimal": "accept",
    "optimal_inaccurate": "accept",
    "user_limit": "retry",
    "solver_error": "retry",
    "infeasible": "retry",
    "infeasible_inaccurate": "retry",
    "unbounded": "retry",
    "unbounded_inaccurate": "retry",
}

#: The attempts, in order: Clarabel as configured; Clarabel without its Ruiz equilibration (a
#: group step of the parallel mode can hold a BS's rate cone whose only variable terms are a far
#: UAV's tiny ones, and the equilibrated program then stalls with InsufficientProgress while the
#: unscaled one solves; measured on the K = 8 bench layout); Clarabel with 4x the iterations and
#: 100x looser tolerances; Clarabel with shorter interior steps (CAUTIOUS_STEP_FRACTION); SCS (a
#: first-order method, robust but less accurate: its point usually needs the exact checker's
#: blessing, which the SCA loops ask for anyway).
SOLVE_ATTEMPTS = ("clarabel", "clarabel-unequilibrated", "clarabel-relaxed", "clarabel-cautious", "scs")

#: Interior steps of at most this fraction of the way to the cone boundary in the
#: ``clarabel-cautious`` attempt (Clarabel's default 0.99). Seed-k4's second proportional-fairness
#: step (model §10, expansion amplitudes down to 5e-11) ended in InsufficientProgress after 26
#: iterations in each of the first three attempts and was solved in 45 at 0.9, where SCS ran out its
#: 20000 iterations in 28 s (a scratch measurement, 2026-12-20).
CAUTIOUS_STEP_FRACTION = 0.9

#: An attempt outside the default sequence, which the parallel mode's group steps run first
#: (``parallel_fast_solve``, :func:`tpc.algorithms.jacobi.group_attempts`): Clarabel without the
#: iterative refinement of its KKT solves, with tolerances no tighter than FAST_TOL and interior
#: steps of at most FAST_STEP_FRACTION of the way to the cone boundary. On the 64 one-UAV group
#: programs at iterations 1, 10, 20 and 30 of a K = 16 parallel flight phase it took 0.57x the
#: default attempt's time, all solved; at 1e-6 without refinement 11 of the 64 ended in
#: InsufficientProgress. On the 32 group programs of the K = 32 bench layout's first flight step
#: in a development version of the linearised step (its interference cones linearised too), 2
#: ended in InsufficientProgress at Clarabel's default step fraction 0.99 (and in every other
#: interior-point attempt), none at 0.95, for 7% more iterations (2026-12-15, scratch
#: measurements). Its point is checked and accepted like any other.
FAST_ATTEMPT = "clarabel-fast"
FAST_TOL = 1e-5
FAST_STEP_FRACTION = 0.95
KNOWN_ATTEMPTS = SOLVE_ATTEMPTS + (FAST_ATTEMPT,)


def attempt_options(attempt: str, settings: Settings) -> AttemptOptions:
    """The one definition of what each entry of :data:`SOLVE_ATTEMPTS` asks of its solver."""
    if attempt == "clarabel":
        return AttemptOptions("clarabel", settings.solver_tol, settings.solver_max_iter)
    if attempt == "clarabel-unequilibrated":
        return AttemptOptions("clarabel", settings.solver_tol, settings.solver_max_iter, equilibrate=False)
    if attempt == "clarabel-relaxed":
        return AttemptOptions("clarabel", min(1e-4, settings.solver_tol * 100), 4 * settings.solver_max_iter)
    if attempt == "clarabel-cautious":
        return AttemptOptions("clarabel", settings.solver_tol, settings.solver_max_iter,
                              step_fraction=CAUTIOUS_STEP_FRACTION)
    if attempt == "scs":
        return AttemptOptions("scs", 1e-7, 20000)
    if attempt == FAST_ATTEMPT:
        return AttemptOptions("clarabel", max(FAST_TOL, settings.solver_tol), settings.solver_max_iter, refine=False,
                              step_fraction=FAST_STEP_FRACTION)
    raise ValueError(f"solve attempt: unknown attempt {attempt!r}; expected one of {KNOWN_ATTEMPTS}")


@dataclasses.dataclass(frozen=True, eq=False)
class StepResult:
    """The answer of one convex step, in SI units.

    q: [3, K, M] positions in m; p: [K, M] powers in W (rate step); slack: [P, M] separation slack
    in m^2 (FPP step, over the block's pairs); all None when no attempt returned a usable point.
    objective: sum_n w_n sum_k R_tilde in bit/s/Hz (rate step) or the slack sum in m^2 (FPP step),
    None without a point. info: status, times, retries.
    """

    q: np.ndarray | None
    p: np.ndarray | None
    slack: np.ndarray | None
    objective: float | None
    info: SolveInfo

    @property
    def ok(self) -> bool:
        """A usable point was returned."""
        return self.q is not None


def reuse_solvers(settings: Settings):
    """The scope of one SCA loop's solver reuse (``settings.solver_reuse``, direct Clarabel
    backend only): :func:`tpc.conic.clarabel_direct.reuse_scope`."""
    return clarabel_direct.reuse_scope(settings.solver_reuse and settings.backend == "clarabel")


def _run_attempt(desc: Description, attempt: str) -> Attempt:
    """The one place an attempt reaches a solver (fault-injection tests patch this). Under the
    default ``backend = "clarabel"`` every attempt, Clarabel's and SCS's, solves the one standard
    form the direct assembly built (:func:`tpc.conic.clarabel_direct.program`); under ``backend =
    "cvxpy"`` every attempt goes through the readable CVXPY form (the reference)."""
    opts = attempt_options(attempt, desc.settings)
    if desc.settings.backend == "clarabel":
        if opts.solver == "clarabel":
            return clarabel_direct.solve_attempt(desc, opts)
        return scs_direct.solve_attempt(desc, opts)
    from tpc.conic import cvxpy_backend  # CVXPY (~0.6 s to import) only when the CVXPY backend is chosen

    return cvxpy_backend.solve_attempt(desc, opts)


def _attempts(desc: Description, *, stop_on_infeasible: bool,
              attempts: tuple[str, ...] = SOLVE_ATTEMPTS) -> tuple[Attempt | None, SolveInfo]:
    """Run ``attempts`` (names of :data:`KNOWN_ATTEMPTS`, in order) under :data:`STATUS_POLICY`;
    ``info.retries`` lists every failed one. The description's own build time counts as compile
    time (and wall time) of the step."""
    t0 = time.perf_counter() - desc.build_time_s
    retries: list[Retry] = []
    solve_t, comp_t, used, last = 0.0, desc.build_time_s, None, None
    for attempt in attempts:
        res = _run_attempt(desc, attempt)
        last = res
        solve_t += res.solve_time_s
        comp_t += res.compile_time_s
        decision = STATUS_POLICY.get(res.status, "retry")
        if stop_on_infeasible and res.status == "infeasible":
            decision = "stop"
        if decision == "accept" and res.x is not None:
            used = attempt
            break
        detail = res.detail
        if decision == "accept":  # an accepted status without a point: not used, the next attempt runs
            decision, detail = "retry", (detail + "; " if detail else "") + "no point returned"
        retries.append(Retry(attempt, res.status, detail, decision))
        if decision == "stop":
            break
    info = SolveInfo(status=last.status, objective=None, solve_time_s=solve_t, compile_time_s=comp_t,
                     wall_time_s=time.perf_counter() - t0, solver_iterations=last.iterations,
                     retries=retries, solver=used)
    return (last if used else None), info


def solve_step(desc: Description, *, backend: str | None = None,
               attempts: tuple[str, ...] = SOLVE_ATTEMPTS) -> StepResult:
    """Solve a description under the one attempt policy and return the answer in SI units.

    Parameters
    ----------
    desc : RateStep or FppStep
        From :func:`describe_rate_step` or :func:`describe_fpp_step`.
    backend : {"clarabel", "cvxpy"} or None
        Overrides ``desc.settings.backend`` (the same description, solved by the other backend).
    attempts : tuple of str
        The attempts to run, in order (default: all of :data:`SOLVE_ATTEMPTS`).

    Returns
    -------
    StepResult
    """
    if backend is not None and backend != desc.settings.backend:
        desc = dataclasses.replace(desc, settings=desc.settings.replace(backend=backend), cache={})
    sc = desc.block.scenario
    L = desc.scaled.L
    if desc.kind == "rate":
        res, info = _attempts(desc, stop_on_infeasible=False, attempts=attempts)
        if res is None:
            return StepResult(None, None, None, None, info)
        objective = desc.objective_value(res.objective)
        a = np.clip(res.a, 0.0, 1.0)
        return StepResult(_level(desc, res.x * L), sc.p_max_w * a**2, None, objective,
                          dataclasses.replace(info, objective=objective))
    res, info = _attempts(desc, stop_on_infeasible=True, attempts=attempts)
    if res is None:
        return StepResult(None, None, None, None, info)
    objective = res.objective * desc.scaled.dmin2 * L**2
    return StepResult(_level(desc, res.x * L), None, desc.full_slack(np.maximum(res.slack, 0.0) * L**2), objective,
                      dataclasses.replace(info, objective=objective))


def _level(desc: Description, q: np.ndarray) -> np.ndarray:
    """q [3, K, M] m with, in level flight (:attr:`tpc.model.scenario.Scenario.level_flight`), every
    UAV's altitude set to its left anchor's exactly: the step's rows hold dz = 0, which the
    interior-point answer meets only to its tolerance. In a stationary scenario
    (:attr:`~tpc.model.scenario.Scenario.stationary`: every UAV stays at its start, the anchors) the
    whole position is set so: a move that small is below the answer's accuracy. Unchanged
    otherwise."""
    sc = desc.block.scenario
    if sc.stationary:
        q[:] = desc.block.left[:, :, None]
    elif sc.level_flight:
        q[2] = desc.block.left[2][:, None]
    return q


def solve_rate_step(
    block: Block, q_bar: np.ndarray, p_bar: np.ndarray, settings: Settings, *, held_power: np.ndarray | None = None,
    fix_trajectory: bool = False, moving_uavs: np.ndarray | None = None, attempts: tuple[str, ...] = SOLVE_ATTEMPTS,
    linearised_others: bool = False,
) -> StepResult:
    """One SCA step of problem (18) on a block, expanded at (q_bar, p_bar).

    Maximises sum_n w_n sum_k R_tilde_k[n] subject to (1), (2a), (2b), (4) and the linearised (3)
    over ``block.pairs``.

    Parameters
    ----------
    block : Block
    q_bar : np.ndarray
        [3, K, M] expansion positions in m.
    p_bar : np.ndarray
        [K, M] expansion powers in W.
    settings : Settings
    held_power : np.ndarray or None
        [K, M] W held fixed (trajectory-only ablation; the loops' flag ``fix_power``).
    fix_trajectory : bool
        Hold the positions at q_bar (power-only ablation).
    moving_uavs : np.ndarray or None
        [K] bool: a group step, the other UAVs held at (q_bar, p_bar) and the separation rows
        with them split (:func:`tpc.conic.subproblem.describe_rate_step`); None = every UAV.
    attempts : tuple of str
        The solve attempts, in order (default: all of :data:`SOLVE_ATTEMPTS`).
    linearised_others : bool
        With ``moving_uavs``: the rates of the BSs outside the group enter by the tangent of ln
        (:func:`tpc.conic.subproblem.describe_rate_step`); direct Clarabel attempts only.

    Returns
    -------
    StepResult
        q [3, K, M] m, p [K, M] W, objective (the surrogate's optimal value, sum_n w_n sum_k
        R_tilde in bit/s/Hz), info; q and p are None when no attempt returned a solution.
    """
    return solve_step(describe_rate_step(block, q_bar, p_bar, settings, held_power=held_power,
                                         fix_trajectory=fix_trajectory, moving_uavs=moving_uavs,
                                         linearised_others=linearised_others), attempts=attempts)


#: Solves with a working set of separation rows before one with every row (solve_working_set).
WORKING_SET_ROUNDS = 3


def solve_working_set(describe, rows: np.ndarray | None,
                      attempts: tuple[str, ...] = SOLVE_ATTEMPTS) -> tuple[StepResult, int, int | None]:
    """Solve ``describe(rows)`` (a rate or FPP step built with only the separation rows ``rows``
    [P, M] bool of the block's pairs; None: every row). The program without the other rows is a
    relaxation of the step; when its solution satisfies every row left out
    (:meth:`tpc.conic.subproblem.Separation.slack` >= 0: with its slack at 0, for the FPP step) it is
    feasible for the whole step at the same value, hence optimal for it: the answer is the whole
    step's. Otherwise the rows it violates join the set and the step is solved again; after
    WORKING_SET_ROUNDS such rounds, with every row. Returns the answer (times, solver iterations
    and failed attempts summed over the rounds), the number of solves and the separation rows of
    the last (None without separation)."""
    solve_s = compile_s = 0.0
    iterations, retries, rounds = 0, [], 0
    while True:
        rounds += 1
        if rounds > WORKING_SET_ROUNDS:
            rows = None
        desc = describe(rows)
        step = solve_step(desc, attempts=attempts)
        info = step.info
        solve_s, compile_s = solve_s + info.solve_time_s, compile_s + info.compile_time_s
        iterations += info.solver_iterations or 0
        retries += info.retries
        sep = desc.separation
        if step.q is None or rows is None or sep is None:
            if rounds == 1:  # one solve: its answer as it is
                return step, 1, None if sep is None else sep.n_built()
            break
        missed = (sep.slack(step.q / desc.scaled.L) < 0.0) & ~sep.rows  # [P', M]
        if not missed.any():
            break
        rows = rows.copy()
        rows[sep.pair] |= missed
    n_rows = None if sep is None else sep.n_built()
    info = dataclasses.replace(step.info, solve_time_s=solve_s, compile_time_s=compile_s, solver_iterations=iterations,
                               retries=retries)
    return dataclasses.replace(step, info=info), rounds, n_rows


def solve_fpp_step(block: Block, q_bar: np.ndarray, settings: Settings,
                   rows: np.ndarray | None = None) -> StepResult:
    """One FPP-SCA step (seed eq. 22, Mehanna et al. 2015): minimise the total slack >= 0 of the
    linearised separation (eq. 21) over ``block.pairs`` subject to (1), (2a), (2b).

    Parameters
    ----------
    block : Block
    q_bar : np.ndarray
        [3, K, M] expansion positions in m.
    settings : Settings
    rows : np.ndarray or None
        [P, M] bool: a working set of the separation rows (:func:`solve_working_set`; the answer
        is the step with every row); None: every row.

    Returns
    -------
    StepResult
        q [3, K, M] m, slack [P, M] m^2, objective (the slack sum in m^2), info; "infeasible"
        stops the attempts (no retry can help).
    """
    return solve_working_set(lambda r: describe_fpp_step(block, q_bar, settings, separation_rows=r), rows)[0]
