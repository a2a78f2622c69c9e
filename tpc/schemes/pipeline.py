"""The fly-hover-fly pipeline (model §6) and the full-horizon SCA benchmark (seed §V): this module
composes the steps, each of which lives in :mod:`tpc.algorithms`.

    scenario -> hover points (step 1, :mod:`tpc.algorithms.hover`)
             -> fewest flying slots m (step 2, :mod:`tpc.algorithms.slots`) -> initial trajectory
             -> flight-phase SCA (step 3, :mod:`tpc.algorithms.sca`)
             -> assembly by Lemmas 1-2 (:mod:`tpc.algorithms.assembly`) -> exact check -> Solution

Every trajectory returned has passed :func:`tpc.model.checker.check`; one that fails raises
:class:`~tpc.core.errors.CheckFailedError` instead.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.algorithms.assembly import assemble, assemble_at_p_max
from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.initial import layer_altitudes_m
from tpc.algorithms.sca import rate_sca
from tpc.schemes.flight import flight_sca
from tpc.algorithms.slots import fewest_slots, leg_block, swapped_vertical
from tpc.model.checker import check, require_feasible
from tpc.model.block import Block
from tpc.core.errors import InfeasibleScenarioError
from tpc.schemes.joint import solve_joint
from tpc.model.objective import Objective
from tpc.schemes.objective_stage import beside_applies, solve_objective, solve_objective_beside
from tpc.model.observe import Observer
from tpc.run.schedulers import probe_schedulers
from tpc.core.records import AssemblyInfo, FallbackInfo, HoverPoints, InitInfo, ReasonInfo, StageReport
from tpc.model.scenario import Scenario
from tpc.model.settings import PRESETS, Settings, settings_for
from tpc.model.solution import Solution
from tpc.schemes import registry as schemes


#: Every scheme :func:`solve` runs: the names of the registry (:data:`tpc.schemes.registry.REGISTRY`, read
#: when this module is imported; :func:`tpc.schemes.registry.names` is the live list). ``joint`` is the default
#: (the best method, :mod:`tpc.schemes.joint`); ``pipeline`` is the seed's three-step method as this package
#: runs it (with its on/off hover starts and accelerations, each a setting); ``seed`` is the same
#: three steps exactly as the seed report describes them (those settings forced off:
#: :data:`SEED_EXACT`); the ablations hold one part fixed; the baselines start from the pipeline.
SCHEMES = schemes.names()
DEFAULT_SCHEME = schemes.DEFAULT_SCHEME
#: The settings that make ``pipeline`` the seed's algorithm without this package's additions (its
#: errata stay corrected): hover SCA from P_max only, every SCA step expanded at the current
#: iterate, no power polish.
SEED_EXACT = PRESETS["seed"]


def stay_at_start(scenario: Scenario, settings: Settings, scheme: str, reason: str) -> Solution:
    """The trivially feasible trajectory: every UAV stays at its start for all N slots, with the
    per-slot power allocation there (:func:`tpc.algorithms.power.allocate_power`). Starts are
    validated to lie in the altitude band and d_min apart, so it passes the checker for every
    scenario; a method that finds no flight returns it (outcome "fallback", ``reason`` kept).

    Parameters
    ----------
    scenario : Scenario
    settings : Settings
    scheme : str
        The scheme that found no flight (recorded in the Solution).
    reason : str
        Why (the stage's one-line message).

    Returns
    -------
    Solution
        ``m``, ``m_l`` and ``hover`` None, ``fallback_reason`` = ``reason``.
    """
    from tpc.algorithms.power import allocate_power

    t0 = time.perf_counter()
    K, N = scenario.K, scenario.slots
    q = np.repeat(scenario.uav_start_m.T[:, :, None], N + 2, axis=2)  # [3, K, N+2]
    p = np.zeros((K, N + 2))
    p[:, 1:N + 1] = allocate_power(scenario, q[:, :, 1:N + 1], np.full((K, N), scenario.p_max_w))
    report = check(scenario, q, p, tol=settings.check_tol)
    require_feasible(report, "stay-at-start fallback")
    stages = {"fallback": StageReport("fallback", "stay_at_start", time.perf_counter() - t0, [],
                                      FallbackInfo(reason))}
    return Solution(scenario, settings, scheme, q, p, report, stages, fallback_reason=reason,
                    initial_average_sum_rate_bps_hz=report.average_sum_rate_bps_hz,
                    initial_q=q, initial_p=p, start_q=q, start_p=p)


def solve(scenario: Scenario, settings: Settings | None = None, observer: Observer | None = None,
          *, scheme: str = DEFAULT_SCHEME, fallback: bool = True, objective: Objective | None = None) -> Solution:
    """Solve ``scenario`` with ``scheme``; the result is checked.

    When the method finds no flight (an :class:`InfeasibleScenarioError` from a stage: FPP-SCA
    gave up, or its convex step was infeasible under the solver margins; neither is a proof that
    the scenario has no solution) the stay-at-start trajectory is returned instead,
    ``sol.outcome.outcome == "fallback"`` with the stage's message as the reason; with
    ``fallback=False`` the error is raised.

    ``"joint"`` (default): :func:`tpc.schemes.joint.solve_joint`. ``"pipeline"``: the seed's fly-hover-fly
    pipeline (model §6): hover points by SCA, fewest slots, flight SCA with the hover points
    fixed, with this package's on/off hover starts and accelerations as ``settings`` say.
    ``"seed"``: the same pipeline with :data:`SEED_EXACT` (the seed's algorithm without this
    package's additions; the report's errata stay corrected, since its printed forms do not run).
    The ablations of the replication: ``"trajectory-only"`` (power held at P_max in the flight
    phase and at the hover points) and ``"power-only"`` (the same pipeline with the flight
    positions held at its SCA start: the flight SCA optimises the powers alone, by the same
    steps as ``"pipeline"``, with no per-slot power pass, which the pipeline does not run either).
    The baselines start from the pipeline's solution: ``"full-horizon"`` (:func:`solve_full_horizon`
    from its SCA start), ``"initial"`` (its initial trajectory at P_max, :func:`run_initial`), ``"orthogonal"``
    (TDMA on its trajectory) and ``"ipopt"`` (IPOPT from its SCA start; the extra ``baselines``).
    Each is a record of :data:`tpc.schemes.registry.REGISTRY`, which says what it needs; the baselines
    pose another objective themselves, the other schemes through the objective stage.

    Parameters
    ----------
    scenario : Scenario
        The layout, limits and radio parameters (:func:`tpc.model.scenario.load_scenario`).
    settings : Settings, optional
        Tolerances and caps; default the scenario file's ``[settings]`` (``scenario.settings``,
        :func:`tpc.model.settings.settings_for`), else ``Settings()``. Given, it replaces the file's
        table whole.
    observer : Observer, optional
        Receives every SCA iteration (e.g. :class:`tpc.model.observe.ProgressPrinter`, a
        :class:`tpc.viz.recording.RerunRecorder`); default none.
    scheme : str
        A name of :data:`tpc.schemes.registry.REGISTRY` (:func:`tpc.schemes.registry.names`); default ``"joint"``.
    fallback : bool
        Return the stay-at-start trajectory when no flight is found (default) instead of raising.
    objective : Objective, optional
        What to maximise (:mod:`tpc.model.objective`, model §10); default the scenario file's
        ``[objective]`` (``scenario.objective``), else the seed's sum, solved by the scheme alone.
        Any other objective (or minimum rates) starts from the scheme's sum-rate
        solution and runs the ``objective`` stage (:func:`tpc.schemes.objective_stage.solve_objective`).

    Returns
    -------
    Solution
        q [3, K, N+2] m and p [K, N+2] W, checked feasible, with the stage reports.

    Raises
    ------
    ValueError
        For an unknown ``scheme`` (:class:`tpc.schemes.registry.UnknownSchemeError`, an InputError).
    tpc.schemes.registry.MissingExtraError
        For a scheme whose optional extra is not installed (the line names it).
    InfeasibleScenarioError
        When no flight is found and ``fallback`` is False.
    CheckFailedError
        When a stage's result fails the exact checker (never returned silently).
    """
    record = schemes.get(scheme)  # one line naming the known schemes
    record.require_available()  # one line naming the extra to install
    settings = settings_for(scenario.settings) if settings is None else settings
    objective = scenario.objective if objective is None else objective
    observer = observer or Observer()
    if objective is not None:
        objective.check_size(scenario.K)
    plain = objective is None or objective.is_plain_sum
    probe_schedulers(settings)  # a scheduler setting that is not a dask scheduler: before any solving

    def scheme_solve(obs: Observer) -> Solution:
        try:
            return record.solver()(scenario, settings, obs, None if plain or not record.own_objective else objective)
        except InfeasibleScenarioError as exc:
            if not fallback:
                raise
            return stay_at_start(scenario, settings, scheme, str(exc))

    if not plain and not record.own_objective and scheme != "pipeline" and beside_applies(scenario, settings, objective):
        # the TDMA start's branch needs nothing of the scheme's solve: it runs beside it, same results
        return solve_objective_beside(scenario, settings, observer, objective, scheme_solve, tdma_start)
    sol = scheme_solve(observer)
    if plain or (record.own_objective and sol.fallback_reason is None):
        return sol
    return solve_objective(scenario, settings, observer, objective, sol,
                           extra_starts=objective_starts(scenario, settings, observer, objective, scheme, sol))


def objective_starts(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective,
                      scheme: str, sol: Solution) -> dict[str, Solution]:
    """The objective stage's starts besides the scheme's sum-rate answer ``sol`` (setting
    ``objective_tdma_start``): under max-min, ``tdma``: orthogonal TDMA's time split
    (:func:`tpc.schemes.baselines.solve_tdma`) on the seed's method's trajectory (``sol``'s own
    when the scheme is ``pipeline``; none when that solve falls back to staying at the start)."""
    if not settings.objective_tdma_start or objective.kind != "max-min":
        return {}
    tdma = tdma_start(scenario, settings, observer, objective, sol if scheme == "pipeline" else None)
    return {} if tdma is None else {"tdma": dataclasses.replace(sol, q=tdma.q, p=tdma.p, check=tdma.check)}


def tdma_start(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective,
               pipe: Solution | None = None):
    """Orthogonal TDMA's time split under ``objective`` (:func:`tpc.schemes.baselines.solve_tdma`: q,
    p and check) on the seed's method's trajectory, ``pipe`` or solved here; None when that solve
    finds no flight or falls back to staying at the start."""
    from tpc.schemes.baselines import solve_tdma

    if pipe is None:
        try:
            pipe = schemes.get("pipeline").solver()(scenario, settings, observer, None)
        except InfeasibleScenarioError:
            return None
    if pipe.fallback_reason is not None:
        return None
    return solve_tdma(scenario, pipe.q, objective)


# ---- the registry's solve functions (tpc.schemes.registry): run(scenario, settings, observer, objective) ------


def run_joint(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective | None = None) -> Solution:
    """Scheme ``joint`` (:func:`tpc.schemes.joint.solve_joint`); the sum rate (``objective`` unused)."""
    return solve_joint(scenario, settings, observer)


def run_pipeline(scenario: Scenario, settings: Settings, observer: Observer,
                 objective: Objective | None = None) -> Solution:
    """Scheme ``pipeline``: the fly-hover-fly pipeline (model §6); the sum rate."""
    return _solve_scheme(scenario, settings, observer, "pipeline")


def run_seed(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective | None = None) -> Solution:
    """Scheme ``seed``: the pipeline with :data:`SEED_EXACT`; the sum rate."""
    return _solve_scheme(scenario, settings, observer, "seed")


def run_trajectory_only(scenario: Scenario, settings: Settings, observer: Observer,
                        objective: Objective | None = None) -> Solution:
    """Scheme ``trajectory-only``: the pipeline with every power at P_max; the sum rate."""
    return _solve_scheme(scenario, settings, observer, "trajectory-only")


def run_power_only(scenario: Scenario, settings: Settings, observer: Observer,
                   objective: Objective | None = None) -> Solution:
    """Scheme ``power-only``: the pipeline with the flight positions held at their SCA start."""
    return _solve_scheme(scenario, settings, observer, "power-only")


def run_full_horizon(scenario: Scenario, settings: Settings, observer: Observer,
                     objective: Objective | None = None) -> Solution:
    """Scheme ``full-horizon``: :func:`solve_full_horizon` from the pipeline's SCA start (as a
    sweep runs it: with the objective's power pass under another ``objective``)."""
    start = _solve_scheme(scenario, settings, observer, "pipeline")
    return solve_full_horizon(scenario, start.start_q, start.start_p, settings, observer, objective=objective,
                              power_pass=objective is not None)


def run_initial(scenario: Scenario, settings: Settings, observer: Observer,
                objective: Objective | None = None) -> Solution:
    """Scheme ``initial``: the pipeline's initial trajectory at P_max, no rate optimisation: the
    layered one (model §6) when it passes the exact checker, else the feasible trajectory the
    pipeline's SCA starts from (the layered one repaired by FPP-SCA, still at P_max). The stage
    ``initial`` says which; a sweep's ``initial`` row is the layered one, its checker verdict as
    it is (:mod:`tpc.sweep.tasks`), so the two agree on every usable row."""
    start = _solve_scheme(scenario, settings, observer, "pipeline")
    t0 = time.perf_counter()
    q, p = start.initial_q, start.initial_p
    report = check(scenario, q, p, tol=settings.check_tol)
    how = "the layered initial trajectory at P_max (feasible)"
    if not report.ok:
        how = (f"the layered initial trajectory breaks a constraint ({report.failures()[0]}); the pipeline's "
               "feasible SCA start at P_max instead")
        q, p = start.start_q, start.start_p
        report = check(scenario, q, p, tol=settings.check_tol)
    require_feasible(report, "initial (the pipeline's initial trajectory)")
    stages = {k: v for k, v in start.stages.items() if k in ("hover", "fewest_slots", "init")}
    stages["initial"] = StageReport("initial", "layered" if q is start.initial_q else "sca_start",
                                    time.perf_counter() - t0, [], ReasonInfo(how))
    return _derived(start, "initial", q, p, report, stages, objective)


def run_orthogonal(scenario: Scenario, settings: Settings, observer: Observer,
                   objective: Objective | None = None) -> Solution:
    """Scheme ``orthogonal``: TDMA on the pipeline's trajectory, one UAV per decision slot at
    P_max: round robin (k = n mod K) for the sum, the time split of :func:`tpc.schemes.baselines.solve_tdma`
    under another ``objective``."""
    from tpc.schemes.baselines import solve_tdma, tdma_power

    start = _solve_scheme(scenario, settings, observer, "pipeline")
    t0 = time.perf_counter()
    if objective is None:
        p, how = tdma_power(scenario), "round-robin k = n mod K at P_max on the pipeline trajectory"
    else:
        p, how = solve_tdma(scenario, start.q, objective).p, f"time split maximising {objective.kind} (LP)"
    report = check(scenario, start.q, p, tol=settings.check_tol)
    require_feasible(report, "orthogonal (TDMA)")
    stages = {**start.stages, "tdma": StageReport("tdma", "done", time.perf_counter() - t0, [], ReasonInfo(how))}
    return _derived(start, "orthogonal", start.q, p, report, stages, objective)


def run_ipopt(scenario: Scenario, settings: Settings, observer: Observer, objective: Objective | None = None) -> Solution:
    """Scheme ``ipopt``: :func:`tpc.schemes.baselines.solve_ipopt` (CasADi, the extra ``baselines``) on the
    whole problem from the pipeline's SCA start; its answer is checked, one that breaks a
    constraint is a :class:`~tpc.core.errors.CheckFailedError`, never returned."""
    from tpc.schemes.baselines import solve_ipopt

    start = _solve_scheme(scenario, settings, observer, "pipeline")
    res = solve_ipopt(scenario, start.start_q, start.start_p, objective=objective)
    report = check(scenario, res.q, res.p, tol=settings.check_tol)
    require_feasible(report, f"ipopt (IPOPT status {res.status})")
    stage = StageReport("ipopt", res.status, res.wall_time_s, [],
                        ReasonInfo(f"IPOPT {res.status} after {res.iterations} iterations"))
    return _derived(start, "ipopt", res.q, res.p, report, {"ipopt": stage}, objective, hover=False)


def _derived(start: Solution, scheme: str, q: np.ndarray, p: np.ndarray, report, stages: dict[str, StageReport],
             objective: Objective | None, *, hover: bool = True) -> Solution:
    """A baseline's Solution on the pipeline's ``start``: its initial and SCA start kept; its m and
    m_L when ``hover`` (the trajectory is the pipeline's fly-hover-fly one), else None."""
    m, m_l = (start.m, start.m_l) if hover else (None, None)
    return Solution(start.scenario, start.settings, scheme, q, p, report, stages, m=m, m_l=m_l,
                    initial_average_sum_rate_bps_hz=start.initial_average_sum_rate_bps_hz,
                    sca_start_average_sum_rate_bps_hz=start.sca_start_average_sum_rate_bps_hz,
                    initial_q=start.initial_q, initial_p=start.initial_p, start_q=start.start_q,
                    start_p=start.start_p, **({} if objective is None else {"objective": objective}))


def _solve_scheme(scenario: Scenario, settings: Settings, observer: Observer, scheme: str) -> Solution:
    if scheme == "joint":
        return solve_joint(scenario, settings, observer)
    label = scheme
    if scheme == "seed":
        settings, scheme = settings.replace(**SEED_EXACT), "pipeline"
    stages: dict[str, StageReport] = {}
    hp, stages["hover"] = find_hover_points(scenario, settings, observer)
    if scheme == "trajectory-only":
        hp = dataclasses.replace(hp, p_h=np.full(scenario.K, scenario.p_max_w),
                                 sum_rate_bps_hz=hp.sum_rate_at_p_max_bps_hz)
    slots = fewest_slots(scenario, hp.q_h, settings, observer)
    m, out, back = slots.m, slots.out, slots.back
    stages["fewest_slots"] = slots.report

    t0 = time.perf_counter()
    layers = layer_altitudes_m(scenario, hp.q_h)
    init_q, init_p = assemble_at_p_max(scenario, hp.q_h, m, out.layered_q, None if back is None else back.layered_q)
    start_q, start_p = assemble_at_p_max(scenario, hp.q_h, m, out.q, None if back is None else back.q)
    init_check = check(scenario, init_q, init_p, tol=settings.check_tol)
    start_check = check(scenario, start_q, start_p, tol=settings.check_tol)
    stages["init"] = StageReport("init", out.source.value, time.perf_counter() - t0, [], InitInfo(
        source=out.source,
        layers_m=None if layers is None else layers.tolist(),
        layered_feasible=bool(init_check.ok),
        layered_average_sum_rate_bps_hz=init_check.average_sum_rate_bps_hz,
        sca_start_average_sum_rate_bps_hz=start_check.average_sum_rate_bps_hz,
    ))
    require_feasible(start_check, "init")

    t0 = time.perf_counter()
    loops = []
    legs = [("flight", scenario, out)] + ([] if back is None else [("flight-back", swapped_vertical(scenario), back)])
    solved = {}
    for name, sc, leg in legs:
        block = leg_block(sc, hp.q_h, m)
        p0 = np.full((scenario.K, m - 1), scenario.p_max_w)
        if m == 1:
            solved[name] = (leg.q, p0)
            continue
        res = flight_sca(block, leg.q, p0, settings, stage=name, tol=settings.sca_tol,
                         max_iter=settings.sca_max_iter, observer=observer,
                         fix_power=scheme == "trajectory-only", fix_trajectory=scheme == "power-only", polish=True)
        loops.append(res)
        solved[name] = (res.q, res.p)
    outcome = "skipped" if m == 1 else ",".join(lp.outcome.value for lp in loops)
    stages["flight_sca"] = StageReport("flight_sca", outcome, time.perf_counter() - t0, loops,
                                       ReasonInfo("; ".join(lp.reason for lp in loops)))

    t0 = time.perf_counter()
    q_out, p_out = solved["flight"]
    q_b, p_b = solved.get("flight-back", (None, None))
    q, p = assemble(scenario, q_out, p_out, hp.q_h, hp.p_h, m, q_b, p_b)
    report = check(scenario, q, p, tol=settings.check_tol)
    stages["assembly"] = StageReport("assembly", "checked" if report.ok else "failed", time.perf_counter() - t0,
                                     [], AssemblyInfo(lemma1_mirrored=back is None,
                                                      hover_slots=scenario.slots + 2 - 2 * m))
    require_feasible(report, "assembly")
    return Solution(scenario, settings, label, q, p, report, stages, m=m, m_l=slots.m_l, hover=hp,
                    initial_average_sum_rate_bps_hz=init_check.average_sum_rate_bps_hz,
                    sca_start_average_sum_rate_bps_hz=start_check.average_sum_rate_bps_hz,
                    initial_q=init_q, initial_p=init_p, start_q=start_q, start_p=start_p)


def solve_full_horizon(scenario: Scenario, q0: np.ndarray, p0: np.ndarray, settings: Settings | None = None,
                       observer: Observer | None = None, *, power_pass: bool = False,
                       objective: Objective | None = None) -> Solution:
    """The seed's "benchmark strategy": SCA over all N slots at once, without the fly-hover-fly
    reduction. The result is checked.

    Parameters
    ----------
    scenario : Scenario
    q0 : numpy.ndarray
        [3, K, N+2] a feasible start, metres (e.g. a pipeline Solution's ``start_q``).
    p0 : numpy.ndarray
        [K, N+2] its powers, watts.
    settings : Settings, optional
        Default the scenario file's ``[settings]`` (as :func:`solve`), else ``Settings()``.
    observer : Observer, optional
    power_pass : bool
        Precede every step by the per-slot power allocation (off by default: the replication
        measures the seed's benchmark as the seed describes it); under another ``objective`` the
        time-sharing pass (model §10).
    objective : Objective, optional
        The baseline under another objective (model §10): the SCA of the objective's cone form over
        all N slots; the start should meet its minimum rates. Default the seed's sum.

    Returns
    -------
    Solution
        Scheme ``full-horizon``; ``m``, ``m_l`` and ``hover`` None; the start's S-bar as
        ``initial_average_sum_rate_bps_hz`` and ``sca_start_average_sum_rate_bps_hz``.

    Raises
    ------
    CheckFailedError
        When the start or the result fails the exact checker.
    """
    settings = settings_for(scenario.settings) if settings is None else settings
    observer = observer or Observer()
    probe_schedulers(settings)
    N = scenario.slots
    start_check = check(scenario, q0, p0, tol=settings.check_tol)
    require_feasible(start_check, "full-horizon start")
    t0 = time.perf_counter()
    start = scenario.uav_start_m.T.copy()
    plain = objective is None or objective.is_plain_sum
    block = Block(scenario=scenario, M=N, left=start, right=start, objective=None if plain else objective)
    res = rate_sca(block, q0[:, :, 1:N + 1], p0[:, 1:N + 1], settings, stage="full-horizon",
                   tol=settings.sca_tol, max_iter=settings.sca_max_iter, observer=observer, polish=True,
                   power_pass=power_pass)
    q = q0.copy()
    p = np.zeros_like(p0)
    q[:, :, 1:N + 1] = res.q
    p[:, 1:N + 1] = res.p
    report = check(scenario, q, p, tol=settings.check_tol)
    require_feasible(report, "full-horizon SCA")
    stage = StageReport("full_horizon_sca", res.outcome.value, time.perf_counter() - t0, [res],
                        ReasonInfo(res.reason))
    sbar0 = start_check.average_sum_rate_bps_hz
    return Solution(scenario, settings, "full-horizon", q, p, report, {"full_horizon_sca": stage},
                    initial_average_sum_rate_bps_hz=sbar0, sca_start_average_sum_rate_bps_hz=sbar0,
                    **({} if plain else {"objective": objective}))

__all__ = ["solve", "solve_full_horizon", "objective_starts", "stay_at_start", "SCHEMES", "DEFAULT_SCHEME", "SEED_EXACT",
           "Solution", "StageReport", "HoverPoints", "run_full_horizon", "run_initial", "run_ipopt", "run_joint",
           "run_orthogonal", "run_pipeline", "run_power_only", "run_seed", "run_trajectory_only"]
