"""The two SCA loops every stage uses: rate maximisation (seed Algorithm 1) and FPP-SCA
feasibility (seed Algorithm 2). Both keep their last iterate that passed the exact checks, so they
never hand back an infeasible point; a solver failure ends the loop with a reason, it does not
raise, and the caller decides whether the stage can go on.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from tpc.model import rates as model
from tpc.algorithms.pairs import largest_moves, working_rows
from tpc.algorithms.loop import Point, Step, Stop, holds, iterate, not_worse
from tpc.algorithms.power import allocate_power, polish_power
from tpc.algorithms.share import share_power
from tpc.model.block import Block, SolveInfo
from tpc.model.objective import average_rates_from_slots
from tpc.model.observe import Observer, StageEnd, StageStart
from tpc.core.records import POWER_PASS, InfeasibleCause, IterationRecord, LoopOutcome, LoopResult, Retry
from tpc.model.settings import Settings
from tpc.conic.step_solver import reuse_solvers, solve_fpp_step, solve_rate_step


@dataclasses.dataclass(frozen=True)
class StopWhen:
    """An early end of a rate loop: after an accepted step whose point (q [3,K,M], p [K,M])
    makes ``test`` True the loop ends, converged, with ``reason``, and without the final power
    pass (which optimises the loop's objective and could undo what ``test`` saw)."""

    test: Callable[[np.ndarray, np.ndarray], bool]
    reason: str


def block_objective(block: Block, q: np.ndarray, p: np.ndarray) -> float:
    """True objective over the block's free slots: sum_n w_n S[n] (bit/s/Hz) for the seed's
    objective; else ``block.objective`` at the UAVs' weighted average rates over the slots, and
    -inf where a minimum rate is missed (model §10), so that such a point is never accepted (a
    ``penalty`` objective's soft minimum rates: the penalised value)."""
    obj = block.objective
    if obj is None or obj.is_plain_sum:
        return float(np.dot(block.w(), model.sum_rate_bps_hz(block.scenario, q, p)))
    avg = block_average_rates(block, q, p)
    if obj.penalty is None and obj.shortfall(avg).any():
        return -np.inf
    return obj.value(avg)


def block_power_pass(block: Block, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The power pass at fixed positions for the block's objective: the per-slot allocation
    (:func:`tpc.algorithms.power.allocate_power`) for the seed's sum, the time-sharing pass
    (:func:`tpc.algorithms.share.share_power`) for any other objective. Neither lowers it."""
    obj = block.objective
    if obj is None or obj.is_plain_sum:
        return allocate_power(block.scenario, q, p)
    return share_power(block, q, p, block_objective)


def block_average_rates(block: Block, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """[K] each UAV's average rate over the block's free slots, sum_n w_n R_k[n] / sum_n w_n
    (bit/s/Hz; exact)."""
    return average_rates_from_slots(model.rates_bps_hz(block.scenario, q, p), block.w())


def block_worst_residual(block: Block, q: np.ndarray, p: np.ndarray | None) -> float:
    """Worst relative residual of (1)-(4) over the free slots and their transitions."""
    full = block.with_anchors(q)
    pf = None
    if p is not None:
        pad = [np.zeros((p.shape[0], 1)), p] + ([np.zeros((p.shape[0], 1))] if block.right is not None else [])
        pf = np.concatenate(pad, axis=1)
    return model.residuals(block.scenario, full, pf, free_slots=block.free_slice(), steps=block.steps()).worst()


def min_sep(q: np.ndarray) -> float:
    """The smallest UAV distance over every slot of q [3, K, T], metres (inf for K = 1 or T = 0)."""
    return float(np.min(model.min_separation_m(q))) if q.shape[2] else float("inf")


def _record(it, info: SolveInfo | None, accepted, true_obj=None, sur=None, slack=None, min_sep=np.inf, wall=None):
    return IterationRecord(
        iteration=it,
        true_objective=true_obj,
        surrogate_objective=sur,
        slack_m2=slack,
        min_separation_m=float(min_sep),
        solver_status="initial" if info is None else info.status,
        accepted=accepted,
        solve_time_s=0.0 if info is None else info.solve_time_s,
        compile_time_s=0.0 if info is None else info.compile_time_s,
        wall_time_s=0.0 if wall is None else wall,
        solver_iterations=None if info is None else info.solver_iterations,
        retries=[] if info is None else list(info.retries),
    )


def final_power_pass(block: Block, q: np.ndarray, p: np.ndarray, f: float, it: int, hist: list[IterationRecord],
                     stage: str, observer: Observer) -> tuple[np.ndarray, float]:
    """The last iterate's powers re-allocated per slot (positions fixed), kept when they raise the
    true objective ``f``: then a POWER_PASS record is appended to ``hist`` and reported. Returns
    the powers and objective kept (the end of every loop run with ``power_pass``)."""
    t0 = time.perf_counter()
    pn = block_power_pass(block, q, p)
    fn = block_objective(block, q, pn)
    if not fn > f:
        return p, f
    hist.append(dataclasses.replace(_record(it, None, True, true_obj=fn, min_sep=min_sep(q),
                                            wall=time.perf_counter() - t0), solver_status=POWER_PASS))
    observer.iteration(stage, hist[-1], block.with_anchors(q), pn)
    return pn, fn


def finish_loop(block: Block, q: np.ndarray, p: np.ndarray | None, f: float, it: int, hist: list[IterationRecord],
                stage: str, observer: Observer, outcome: LoopOutcome, reason: str, power_pass: bool) -> LoopResult:
    """The end every rate loop shares: the final power pass (with ``power_pass``), the
    LoopResult and the observer's stage_finished."""
    if power_pass:
        p, f = final_power_pass(block, q, p, f, it, hist, stage, observer)
    result = LoopResult(stage=stage, outcome=outcome, q=q, p=p, history=hist, reason=reason)
    observer.stage_finished(stage, outcome.value, StageEnd(result.iterations, round(f, 6)))
    return result


#: Inexact early steps (``settings.solver_tol_early``): a rate step's Clarabel tolerance is this
#: times the last step's relative change of the true objective, between ``solver_tol`` and
#: ``solver_tol_early``. A step is then solved about a thousand times finer than the progress it
#: is expected to make; the loop's stopping change (``sca_tol`` 1e-4) is reached with steps at
#: 1e-7 or finer.
TOL_PER_CHANGE = 1e-3


def step_tolerance(settings: Settings, last_change: float) -> float:
    """The Clarabel tolerance of a rate SCA step after a step that changed the true objective by
    ``last_change`` (relative; inf before the first step): ``settings.solver_tol`` when
    ``solver_tol_early`` is 0, else TOL_PER_CHANGE x last_change clipped to [solver_tol,
    solver_tol_early]."""
    loose = settings.solver_tol_early
    if loose <= settings.solver_tol:
        return settings.solver_tol
    return float(min(loose, max(settings.solver_tol, TOL_PER_CHANGE * last_change)))


#: Largest extrapolation factor beta (doubled after each successful extrapolation, reset to 1).
EXTRAPOLATION_MAX = 8.0


def extrapolate(block: Block, q, p, prev, beta, fix_power, fix_trajectory):
    """An expansion point ahead of the current iterate: positions moved on by beta times the last
    step, powers scaled geometrically, p * (p / p_prev)^beta (a link being switched off decays
    geometrically under the sqrt(p) surrogate; this skips ahead along that decay). Returned only
    if it satisfies every constraint exactly; the caller uses it only if its TRUE objective beats
    the current iterate's, so the objective stays monotone."""
    q_prev, p_prev = prev
    if fix_power:
        pc = p
    else:
        ratio = np.divide(p, p_prev, out=np.ones_like(p), where=p_prev > 0)
        pc = np.clip(p * ratio**beta, 0.0, block.scenario.p_max_w)
    if not fix_trajectory:
        qc = q + beta * (q - q_prev)
        if block_worst_residual(block, qc, pc) <= 0.0:
            return qc, pc
    # positions on the speed limits rarely extrapolate feasibly: move the powers alone
    return (q, pc) if not fix_power else None


def _step_holds(block: Block, step, f: float, settings: Settings, fix_power: bool, fix_trajectory: bool,
                q: np.ndarray, p0: np.ndarray) -> bool:
    """Whether the loop below would accept ``step``: a point that passes the exact checks and does
    not lose true objective beyond MONOTONE_SLACK (the same tests, on the same point)."""
    if step.q is None:
        return False
    qn = q.copy() if fix_trajectory else step.q
    pn = p0.copy() if fix_power else step.p
    if not holds(block_worst_residual(block, qn, pn), settings):
        return False
    return not_worse(block_objective(block, qn, pn), f)


def _merged(first: SolveInfo, second: SolveInfo, tol: float) -> SolveInfo:
    """``second``'s info with ``first``'s (the inexact solve at ``tol`` that was not kept) counted
    in: times and interior-point iterations summed, and a retry entry for it."""
    iters = None if second.solver_iterations is None else second.solver_iterations + (first.solver_iterations or 0)
    retry = Retry(f"inexact (tol {tol:.0e})", first.status, "the point failed the exact checks or lost objective",
                  "retry")
    return dataclasses.replace(second, solve_time_s=first.solve_time_s + second.solve_time_s,
                               compile_time_s=first.compile_time_s + second.compile_time_s,
                               wall_time_s=first.wall_time_s + second.wall_time_s, solver_iterations=iters,
                               retries=list(first.retries) + [retry] + list(second.retries))


def rate_sca(
    block: Block,
    q0: np.ndarray,
    p0: np.ndarray,
    settings: Settings,
    *,
    stage: str,
    tol: float,
    max_iter: int,
    observer: Observer,
    fix_power: bool = False,
    fix_trajectory: bool = False,
    polish: bool = False,
    power_pass: bool = False,
    patience: int = 1,
    stop_when: StopWhen | None = None,
) -> LoopResult:
    """Seed Algorithm 1 on a block from a feasible (q0 [3,K,M], p0 [K,M]).

    With ``polish`` (and ``settings.power_polish_steps`` > 0), once a step has changed the true
    objective by at most ``settings.power_polish_below`` (relative), the powers of each expansion
    point are first moved uphill on the exact objective (:func:`tpc.algorithms.power.polish_power`).

    Each step maximises the concave surrogate (a global minoriser, tight at the expansion point),
    so the true objective cannot decrease except by solver inaccuracy; a step that loses more
    than ``MONOTONE_SLACK`` relative, or fails the exact check, is rejected and the loop stops
    with the previous iterate. Stops when the relative change of the true objective is <= tol.

    Parameters
    ----------
    block : Block
        The free slots, their anchors and weights.
    q0 : numpy.ndarray
        [3, K, M] a feasible start, metres.
    p0 : numpy.ndarray
        [K, M] its powers, watts.
    settings : Settings
    stage : str
        The loop's name (observer events, summary.json).
    tol : float
        Relative change of the true objective at which the loop stops.
    max_iter : int
        Iteration cap.
    observer : Observer
        Receives every iteration.
    fix_power, fix_trajectory : bool
        Hold p at ``p0`` (or q at ``q0``): the ablations.
    polish : bool
        Allow the tail power polish (see above).
    power_pass : bool
        Precede every step, and follow the last, by the per-slot power allocation.
    patience : int
        Converged once ``patience`` steps in a row changed the true objective by at most ``tol``
        (:func:`tpc.algorithms.loop.iterate`).
    stop_when : StopWhen, optional
        Ends the loop at the first accepted point that meets it (the objective stage's minimum-rate
        phase, model §10).

    Returns
    -------
    LoopResult
        The last accepted (feasible) iterate, the outcome and why, and every iteration.
    """
    q, p = q0.copy(), p0.copy()
    f = block_objective(block, q, p)
    hist = [_record(0, None, True, true_obj=f, min_sep=min_sep(q))]
    plain = block.objective is None or block.objective.is_plain_sum  # an objective's value is not per slot
    observer.stage_started(stage, StageStart(block.M, slot_weight=float(np.sum(block.w()))) if plain
                           else StageStart(block.M, objective=block.objective.name))
    observer.iteration(stage, hist[0], block.with_anchors(q), p)
    with reuse_solvers(settings):
        return _rate_loop(block, q0, p0, settings, stage, tol, max_iter, observer, fix_power, fix_trajectory,
                          polish, power_pass, q, p, f, hist, plain, patience, stop_when)


def _rate_loop(block, q0, p0, settings, stage, tol, max_iter, observer, fix_power, fix_trajectory, polish,
               power_pass, q, p, f, hist, plain, patience, stop_when) -> LoopResult:
    """The steps of :func:`rate_sca` (inside its solver-reuse scope), in the loop skeleton."""
    prev: tuple[np.ndarray, np.ndarray] | None = None
    beta = 1.0
    last_change = np.inf
    met = False  # ended by stop_when

    def step(it: int, cur: Point) -> Step:
        nonlocal prev, beta, last_change, met
        q, p, f = cur.q, cur.p, cur.f
        t0 = time.perf_counter()
        q_exp, p_exp = q, p
        if settings.extrapolate and prev is not None:
            cand = extrapolate(block, q, p, prev, beta, fix_power, fix_trajectory)
            if cand is not None and block_objective(block, *cand) > f:
                q_exp, p_exp = cand
                beta = min(2.0 * beta, EXTRAPOLATION_MAX)
            else:
                beta = 1.0
        if power_pass and not fix_power:
            p_exp = block_power_pass(block, q_exp, p_exp)
        elif (polish and plain and settings.power_polish_steps and not fix_power
              and last_change <= settings.power_polish_below):
            p_exp = polish_power(block.scenario, q_exp, p_exp, settings.power_polish_steps)
        step_tol = step_tolerance(settings, last_change)
        step_settings = settings if step_tol == settings.solver_tol else settings.replace(solver_tol=step_tol)
        solved = solve_rate_step(
            block, q_exp, p_exp, step_settings, held_power=p0 if fix_power else None, fix_trajectory=fix_trajectory
        )
        if step_tol != settings.solver_tol and not _step_holds(block, solved, f, settings, fix_power, fix_trajectory,
                                                               q, p0):
            # an inexact step the loop would not accept: solved again at the tight tolerance
            first = solved.info
            solved = solve_rate_step(
                block, q_exp, p_exp, settings, held_power=p0 if fix_power else None, fix_trajectory=fix_trajectory
            )
            solved = dataclasses.replace(solved, info=_merged(first, solved.info, step_tol))
        qn, pn, info = solved.q, solved.p, solved.info
        wall = time.perf_counter() - t0
        if qn is None:
            return Step(_record(it, info, False, sur=info.objective, min_sep=min_sep(q), wall=wall), cur,
                        stop=Stop(LoopOutcome.SOLVER_FAILED, f"iteration {it}: Clarabel status '{info.status}'"))
        if fix_trajectory:
            qn = q.copy()
        if fix_power:
            pn = p0.copy()
        fn = block_objective(block, qn, pn)
        worst = block_worst_residual(block, qn, pn)
        kept = holds(worst, settings) and not_worse(fn, f)
        record = _record(it, info, kept, true_obj=fn, sur=info.objective, min_sep=min_sep(qn), wall=wall)
        if not holds(worst, settings):
            return Step(record, cur, stop=Stop(
                LoopOutcome.REJECTED, f"iteration {it}: solver point violates a constraint by {worst:.2e} (relative)"))
        if not kept:
            return Step(record, cur, stop=Stop(
                LoopOutcome.STALLED,
                f"iteration {it}: true objective fell {f - fn:.3e} (solver inaccuracy); kept iteration {it - 1}"))
        change = abs(fn - f) / max(abs(f), 1e-12)
        last_change = change
        prev = (q, p)
        if stop_when is not None and stop_when.test(qn, pn):
            met = True
            return Step(record, Point(qn, pn, fn), change=change,
                        stop=Stop(LoopOutcome.CONVERGED, f"iteration {it}: {stop_when.reason}"))
        return Step(record, Point(qn, pn, fn), change=change)

    end, it, stop = iterate(block, Point(q, p, f), step, hist, stage=stage, observer=observer, tol=tol,
                            iterations=range(1, max_iter + 1), patience=patience)
    return finish_loop(block, end.q, end.p, end.f, it, hist, stage, observer, stop.outcome, stop.reason,
                       power_pass and not fix_power and not met)


def symmetry_breaking_offsets(block: Block) -> np.ndarray:
    """[3, K, M] a "keep left" bulge: UAV k is shifted by 0.6 d_min sin(pi n / (M+1)) to the left of
    its own travel direction (and, with no horizontal travel, vertically by its rank). It moves an
    FPP-SCA expansion point off a degenerate configuration, e.g. a head-on pair on one line whose
    linearisation can never let them pass; only the expansion point moves, no constraint is
    relaxed."""
    sc = block.scenario
    K, M = sc.K, block.M
    end = block.right if block.right is not None else block.left
    travel = end[0:2] - block.left[0:2]  # [2, K]
    norm = np.linalg.norm(travel, axis=0)
    left = np.stack([-travel[1], travel[0]]) / np.where(norm > 0, norm, 1.0)  # [2, K]
    shape = np.sin(np.pi * np.arange(1, M + 1) / (M + 1))  # [M]
    out = np.zeros((3, K, M))
    out[0:2] = 0.6 * sc.d_min_m * left[:, :, None] * shape[None, None, :]
    still = norm <= 1e-9
    # with no horizontal travel, vertically by rank (in level flight, where altitudes are held: along x)
    out[0 if sc.level_flight else 2, still] = ((np.arange(K) - (K - 1) / 2.0)[still])[:, None] * sc.d_min_m * shape[None, :]
    return out


def fpp_sca(block: Block, q0: np.ndarray, settings: Settings, *, stage: str, observer: Observer) -> LoopResult:
    """Seed Algorithm 2 (FPP-SCA, Mehanna et al., IEEE SPL 2015) on a block from q0 [3,K,M].

    ``q0`` is an expansion point; it may violate any constraint. Feasible as soon as an iterate
    passes the exact checks (including true separation >= d_min); infeasible when the slack sum
    stalls above delta (relative decrease < fpp_stall_tol) or the cap is reached. A stalled run
    is retried once from a symmetry-broken expansion point (:func:`symmetry_breaking_offsets`).

    Parameters
    ----------
    block : Block
    q0 : numpy.ndarray
        [3, K, M] the first expansion point, metres.
    settings : Settings
        ``fpp_max_iter``, ``fpp_slack_tol_m2``, ``fpp_stall_tol`` and ``check_tol``.
    stage : str
    observer : Observer

    Returns
    -------
    LoopResult
        LoopOutcome FEASIBLE (q collision-free), INFEASIBLE (with ``infeasible_cause``) or
        SOLVER_FAILED; ``slack`` [pairs, M] m^2 of the last step.
    """
    observer.stage_started(stage, StageStart(block.M))
    first = _fpp_run(block, q0, settings, stage, observer, start_iteration=0)
    result = first
    if first.outcome is LoopOutcome.INFEASIBLE and block.M > 0 \
            and first.infeasible_cause is InfeasibleCause.SLACK_STALLED:
        q1 = q0 + symmetry_breaking_offsets(block)
        second = _fpp_run(block, q1, settings, stage, observer, start_iteration=len(first.history))
        second.history = first.history + second.history
        if second.outcome is not LoopOutcome.FEASIBLE:
            second.reason = f"{first.reason}; retry from a symmetry-broken start: {second.reason}"
        else:
            second.reason = f"{second.reason} (after a retry from a symmetry-broken start)"
        result = second
    observer.stage_finished(stage, result.outcome.value, StageEnd(result.iterations))
    return result


def _fpp_run(block: Block, q0: np.ndarray, settings: Settings, stage: str, observer: Observer,
             start_iteration: int) -> LoopResult:
    q = q0.copy()
    worst0 = block_worst_residual(block, q, None)
    hist = [_record(start_iteration, None, True, min_sep=min_sep(q))]
    observer.iteration(stage, hist[0], block.with_anchors(q), None)
    if worst0 <= settings.check_tol:
        return LoopResult(stage, LoopOutcome.FEASIBLE, q, None, hist, "initial point is already feasible")
    prev = np.inf
    slack = None
    working_set = block.scenario.K >= settings.fpp_working_set_min_k
    reach = None  # [K, M] m, each UAV's largest moves in the last step (a working set of its rows)

    def step(it: int, cur: Point) -> Step:
        nonlocal prev, slack, reach
        q = cur.q
        t0 = time.perf_counter()
        rows = working_rows(block, q, settings, reach) if working_set else None
        solved = solve_fpp_step(block, q, settings, rows)
        qn, sn, info = solved.q, solved.slack, solved.info
        wall = time.perf_counter() - t0
        if qn is None:
            record = _record(it, info, False, min_sep=min_sep(q), wall=wall)
            if info.status == "infeasible":  # no slack can help; not a proof for the scenario:
                # the bounds are tightened by settings.margin, and the anchors are fixed
                return Step(record, cur, stop=Stop(
                    LoopOutcome.INFEASIBLE, "the convex step is infeasible: the altitude and speed limits, tightened "
                    "by the solver margin, admit no path between the anchors", InfeasibleCause.STEP_INFEASIBLE))
            return Step(record, cur, stop=Stop(LoopOutcome.SOLVER_FAILED, f"iteration {it}: Clarabel status '{info.status}'"))
        total = float(sn.sum())
        reach = largest_moves(qn - q) if working_set else None
        slack = sn
        point = Point(qn, None)
        record = _record(it, info, True, slack=total, min_sep=min_sep(qn), wall=wall)
        if total <= settings.fpp_slack_tol_m2 and holds(block_worst_residual(block, qn, None), settings):
            return Step(record, point, stop=Stop(LoopOutcome.FEASIBLE, f"slack {total:.2e} m^2 <= delta at iteration {it}"))
        if total > settings.fpp_slack_tol_m2 and prev < np.inf and (prev - total) <= settings.fpp_stall_tol * prev:
            return Step(record, point, stop=Stop(LoopOutcome.INFEASIBLE, f"slack stalled at {total:.3e} m^2 at iteration {it}",
                                                 InfeasibleCause.SLACK_STALLED))
        prev = total
        return Step(record, point)

    cap = Stop(LoopOutcome.INFEASIBLE, f"slack still positive after {settings.fpp_max_iter} iterations",
               InfeasibleCause.ITERATION_CAP)
    end, _, stop = iterate(block, Point(q, None), step, hist, stage=stage, observer=observer, tol=0.0,
                           iterations=range(start_iteration + 1, start_iteration + settings.fpp_max_iter + 1), at_cap=cap)
    q, outcome, reason, cause = end.q, stop.outcome, stop.reason, stop.cause
    if outcome is LoopOutcome.INFEASIBLE and cause is not InfeasibleCause.STEP_INFEASIBLE \
            and holds(block_worst_residual(block, q, None), settings):
        # the last iterate is collision-free all the same: the slack sum above delta was the
        # solver's (a loose solver_tol leaves slack of its own size; issue 25, item 13)
        outcome, reason, cause = (LoopOutcome.FEASIBLE, f"{reason}, but the iterate passes the exact checks", None)
    return LoopResult(stage, outcome, q, None, hist, reason, slack=slack, infeasible_cause=cause)
