"""The fly-hover-fly pipeline (model §6) and the full-horizon SCA benchmark (seed §V).

    scenario -> hover points (step 1) -> fewest flying slots m (step 2) -> initial trajectory
             -> flight-phase SCA (step 3) -> assembly by Lemmas 1-2 -> exact check -> Solution

Every trajectory returned has passed :func:`tpc.checker.check`; one that fails raises
:class:`~tpc.errors.CheckFailedError` instead.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from tpc import model
from tpc.algorithms.assembly import assemble
from tpc.algorithms.initial import layer_altitudes_m, layered_path
from tpc.algorithms.power import top_on_off
from tpc.algorithms.sca import LoopResult, Outcome, block_worst_residual, fpp_sca, rate_sca
from tpc.algorithms.segments import flight_sca
from tpc.algorithms.slots import candidate_order, slots_needed
from tpc.checker import CheckReport, check, require_feasible
from tpc.convex import Block
from tpc.errors import InfeasibleScenarioError
from tpc.observe import Observer
from tpc.scenario import Scenario
from tpc.settings import Settings


@dataclasses.dataclass
class StageReport:
    """What one stage did: outcome, iterations, true objective per iteration and its timing."""

    name: str
    outcome: str
    wall_time_s: float
    loops: list[LoopResult] = dataclasses.field(default_factory=list)
    info: dict[str, Any] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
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
            **self.info,
        }


@dataclasses.dataclass
class Solution:
    """A checked solution of one scheme on one scenario."""

    scenario: Scenario
    settings: Settings
    scheme: str
    q: np.ndarray  # [3, K, N+2] metres
    p: np.ndarray  # [K, N+2] watts
    check: CheckReport
    stages: dict[str, StageReport]
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)
    initial_q: np.ndarray | None = None  # [3, K, N+2] layered full-power initial trajectory
    initial_p: np.ndarray | None = None
    start_q: np.ndarray | None = None  # [3, K, N+2] the feasible trajectory the SCA started from
    start_p: np.ndarray | None = None

    @property
    def average_sum_rate_bps_hz(self) -> float:
        return self.check.average_sum_rate_bps_hz

    @property
    def outcome(self):
        """The run's :class:`tpc.outcome.RunOutcome`: ok, degraded (a stage failed on the way) or
        fallback (no flight found; the stay-at-start trajectory)."""
        from tpc.outcome import assess

        return assess(self.stages, self.extra.get("fallback_reason"))


@dataclasses.dataclass
class HoverPoints:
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
        """1 for each link on at the hover (power above 1e-3 P_max), else 0."""
        return tuple(int(x) for x in (self.p_h > 1e-3 * float(np.max(self.p_h, initial=0.0) or 1.0)))


# ---- step 1: hover points ------------------------------------------------------------------------


def hover_block(scenario: Scenario) -> Block:
    """One free slot, reachable from the start (and back) within c = ceil(N/2) slots."""
    start = scenario.uav_start_m.T.copy()
    c = scenario.half_slots
    return Block(scenario=scenario, M=1, left=start, right=start, left_steps=c, right_steps=c)


def initial_hover_guess(scenario: Scenario) -> np.ndarray:
    """[3, K, 1]: above each BS at h_min, pulled into the set reachable in c slots (model §6)."""
    start = scenario.uav_start_m.T
    c = scenario.half_slots
    reach_xy = scenario.v_level_mps * scenario.slot_s * c * (1.0 - 1e-6)
    reach_z = min(scenario.v_ascend_mps, scenario.v_descend_mps) * scenario.slot_s * c * (1.0 - 1e-6)
    delta = scenario.bs_m.T[0:2] - start[0:2]
    dist = np.linalg.norm(delta, axis=0)
    scale = np.minimum(1.0, reach_xy / np.where(dist > 0, dist, 1.0))
    xy = start[0:2] + delta * scale
    z = np.clip(np.full(scenario.K, scenario.h_min_m), start[2] - reach_z, start[2] + reach_z)
    z = np.clip(z, scenario.h_min_m + 2e-7 * scenario.h_max_m, scenario.h_max_m * (1 - 2e-7))
    return np.concatenate([xy, z[None]], axis=0)[:, :, None]


def find_hover_points(scenario: Scenario, settings: Settings, observer: Observer, *,
                      power_pass: bool = False, extra_patterns: int = 0) -> tuple[HoverPoints, StageReport]:
    """Step 1 (seed eq. 10): maximise the one-slot sum rate by SCA (the problem is NOT convex,
    contrary to seed §V.B), subject to (1), (4), (3) between hover points and reachability.

    With ``power_pass`` each SCA step is preceded by the per-slot power allocation
    (:func:`tpc.algorithms.power.allocate_power`). The returned HoverPoints lists every distinct
    hover solution found (by on/off pattern) in ``candidates``, best hover sum rate first."""
    t0 = time.perf_counter()
    block = hover_block(scenario)
    q0 = initial_hover_guess(scenario)
    loops: list[LoopResult] = []
    if scenario.K > 1 and block_worst_residual(block, q0, None) > settings.check_tol:
        fix = fpp_sca(block, q0, settings, stage="hover/separate", observer=observer)
        loops.append(fix)
        if fix.outcome is not Outcome.FEASIBLE:
            raise InfeasibleScenarioError(
                "stage 'hover': cannot place the hover points d_min_m apart within reach of the starts "
                f"({fix.reason}); lower d_min_m or lengthen the horizon (slots)"
            )
        q0 = fix.q
    p0 = np.full((scenario.K, 1), scenario.p_max_w)
    res = rate_sca(block, q0, p0, settings, stage="hover", tol=settings.hover_tol,
                   max_iter=settings.hover_max_iter, observer=observer, power_pass=power_pass)
    loops.append(res)
    found = [("sca", res)]

    def rate_of(r: LoopResult) -> float:
        return float(model.sum_rate_bps_hz(scenario, r.q, r.p)[0])

    best, on_off = res, None
    if settings.hover_on_off_starts and scenario.K > 1:
        # the SCA keeps a link that starts on, on (and one that starts off, off): also start from
        # the best on/off power pattern at the initial guess and at the SCA's hover points (and,
        # with extra_patterns, from the next best ones: candidates for the end-to-end choice)
        for where, q_start in (("guess", q0), ("sca", res.q)):
            for rank, p_start in enumerate(top_on_off(scenario, q_start, 1 + extra_patterns)):
                if np.all(p_start > 0) or block_worst_residual(block, q_start, p_start) > settings.check_tol:
                    continue
                label = f"on-off-at-{where}" + (f"-{rank + 1}" if rank else "")
                alt = rate_sca(block, q_start, p_start, settings, stage=f"hover/{label}", tol=settings.hover_tol,
                               max_iter=settings.hover_max_iter, observer=observer, power_pass=power_pass)
                loops.append(alt)
                found.append((label, alt))
                if rank == 0 and rate_of(alt) > rate_of(best) * (1.0 + settings.hover_tol):
                    best, on_off = alt, (p_start[:, 0] > 0).astype(int).tolist()
    def points(r: LoopResult, label: str) -> HoverPoints:
        return HoverPoints(q_h=r.q[:, :, 0], p_h=r.p[:, 0], sum_rate_bps_hz=rate_of(r),
                           sum_rate_at_p_max_bps_hz=float(model.sum_rate_bps_hz(scenario, r.q, p0)[0]), label=label)

    ranked = sorted(enumerate(found), key=lambda t: (-rate_of(t[1][1]), t[0]))
    distinct: list[HoverPoints] = []
    for _, (label, r) in ranked:
        cand = points(r, label)
        if all(cand.on_pattern != d.on_pattern for d in distinct):
            distinct.append(cand)
    best_label = next(label for label, r in found if r is best)
    hp = dataclasses.replace(points(best, best_label), candidates=[])
    hp.candidates = [hp] + [d for d in distinct if d.on_pattern != hp.on_pattern]
    q_h, p_h = hp.q_h, hp.p_h
    info = {
        "q_h_m": q_h.T.tolist(),
        "p_h_w": p_h.tolist(),
        "sum_rate_bps_hz": hp.sum_rate_bps_hz,
        "sum_rate_at_p_max_bps_hz": hp.sum_rate_at_p_max_bps_hz,
        "on_off_start": on_off,
        "reason": best.reason,
        "candidates": [{"label": c.label, "on": list(c.on_pattern), "sum_rate_bps_hz": c.sum_rate_bps_hz}
                       for c in hp.candidates],
    }
    return hp, StageReport("hover", best.outcome.value, time.perf_counter() - t0, loops, info)


# ---- step 2: fewest flying slots, and the initial trajectory ----------------------------------------


def swapped_vertical(scenario: Scenario) -> Scenario:
    """The scenario in which the time-reversed return leg is an out leg: V_A and V_D swapped."""
    return scenario.replace(v_ascend_mps=scenario.v_descend_mps, v_descend_mps=scenario.v_ascend_mps,
                            allow_slot_above_bound=True)


def leg_block(scenario: Scenario, q_h: np.ndarray, m: int) -> Block:
    """Free slots 1..m-1 between the start (slot 0) and the hover point (slot m)."""
    return Block(scenario=scenario, M=m - 1, left=scenario.uav_start_m.T.copy(), right=q_h.copy())


@dataclasses.dataclass
class LegStart:
    """A collision-free start for one leg with m slots."""

    q: np.ndarray  # [3, K, m-1] free slots
    layered_q: np.ndarray  # [3, K, m-1] the layered path (may violate (3))
    source: str  # "layered" or "fpp-sca"
    loop: LoopResult | None


def _leg_start(scenario: Scenario, q_h: np.ndarray, m: int, settings: Settings, observer: Observer,
               stage: str) -> tuple[LegStart | None, LoopResult | None]:
    """Layered path for m slots; if it violates (3), FPP-SCA from it. None when infeasible."""
    layers = layer_altitudes_m(scenario, q_h)
    path = layered_path(scenario, q_h, m, layers)[:, :, 1:m]
    if m == 1:
        return LegStart(path, path, "layered", None), None
    block = leg_block(scenario, q_h, m)
    if scenario.K == 1 or block_worst_residual(block, path, None) <= settings.check_tol:
        return LegStart(path, path, "layered", None), None
    loop = fpp_sca(block, path, settings, stage=stage, observer=observer)
    if loop.outcome is Outcome.FEASIBLE:
        return LegStart(loop.q, path, "fpp-sca", loop), loop
    return None, loop


def _blocking_pairs(loop: LoopResult | None, settings: Settings) -> list[dict[str, Any]]:
    if loop is None or loop.slack is None:
        return []
    K = loop.q.shape[1]
    j, k = np.triu_indices(K, 1)
    per_pair = loop.slack.sum(axis=1)
    out = []
    for i in np.argsort(-per_pair):
        if per_pair[i] > settings.fpp_slack_tol_m2 / max(1, len(per_pair)):
            slots = (np.flatnonzero(loop.slack[i] > 1e-9) + 1).tolist()
            out.append({"pair": [int(j[i]), int(k[i])], "slack_m2": float(per_pair[i]),
                        "slots": slots[:10]})
    return out


def _sufficient_slots(scenario: Scenario, settings: Settings, try_m, c: int) -> int | None:
    """A horizon N that works: the flight with these hover points needs some m > c; N = 2m - 1
    re-optimises the hover points, so each candidate N is checked by steps 1-2 themselves."""
    m_ok = next((m for m in candidate_order(c + 1, 4 * c + 8) if try_m(m) is not None), None)
    if m_ok is None:
        return None
    n = 2 * m_ok - 1
    for _ in range(4):
        sc = scenario.replace(slots=n)
        try:
            hp, _ = find_hover_points(sc, settings, Observer())
            fewest_slots(sc, hp.q_h, settings, Observer(), suggest=False)
            return n
        except InfeasibleScenarioError:
            n = int(np.ceil(1.5 * n)) | 1
    return None


def fewest_slots(scenario: Scenario, q_h: np.ndarray, settings: Settings, observer: Observer, *,
                 suggest: bool = True):
    """Step 2 (seed eq. 12): m_L in closed form, then the smallest m >= m_L whose layered path, or
    FPP-SCA from it, is collision-free (galloping m_L, m_L+1, m_L+3, ... then bisection).

    Returns (m, m_L, out-leg start, return-leg start or None, StageReport)."""
    t0 = time.perf_counter()
    need = slots_needed(scenario, q_h)
    m_l = int(need.max())
    c = scenario.half_slots
    if m_l > c:
        n_needed = 2 * m_l - 1
        raise InfeasibleScenarioError(
            f"stage 'fewest slots': the hover points need m_L = {m_l} flying slots but at most "
            f"ceil(N/2) = {c} fit; use slots >= {n_needed}"
        )
    back_sc = None if scenario.symmetric else swapped_vertical(scenario)
    attempts: list[dict[str, Any]] = []
    loops: list[LoopResult] = []
    cache: dict[int, tuple[LegStart, LegStart | None] | None] = {}

    def try_m(m: int):
        if m in cache:
            return cache[m]
        out, loop = _leg_start(scenario, q_h, m, settings, observer, f"fpp/m={m}")
        if loop is not None:
            loops.append(loop)
        back = None
        ok = out is not None
        blocking = _blocking_pairs(loop, settings) if out is None else []
        if ok and back_sc is not None:
            back, loop_b = _leg_start(back_sc, q_h, m, settings, observer, f"fpp-back/m={m}")
            if loop_b is not None:
                loops.append(loop_b)
            ok = back is not None
            if not ok:
                blocking = _blocking_pairs(loop_b, settings)
        attempts.append({"m": m, "feasible": ok,
                         "source": None if out is None else out.source,
                         "fpp_iterations": 0 if loop is None else loop.iterations,
                         "blocking_pairs": blocking})
        cache[m] = (out, back) if ok else None
        return cache[m]

    lo_bad, found = m_l - 1, None
    for m in candidate_order(m_l, c):
        if try_m(m) is not None:
            found = m
            break
        lo_bad = m
    if found is None:
        pairs = attempts[-1]["blocking_pairs"] if attempts else []
        remedy = "lower d_min_m, spread the starts, or lengthen the horizon (slots)"
        if suggest:
            n_ok = _sufficient_slots(scenario, settings, try_m, c)
            if n_ok is not None:
                remedy = f"slots = {n_ok} is solvable (checked), or lower d_min_m / spread the starts"
        raise InfeasibleScenarioError(
            f"stage 'fewest slots': FPP-SCA found no collision-free flight for any m in [{m_l}, {c}] "
            f"(blocking UAV pairs: {', '.join(f'{j + 1}-{k + 1}' for j, k in (p['pair'] for p in pairs[:3])) or 'none'}); "
            f"{remedy}"
        )
    while found - lo_bad > 1:  # bisection between the last infeasible and the first feasible m
        mid = (lo_bad + found) // 2
        if try_m(mid) is not None:
            found = mid
        else:
            lo_bad = mid
    out, back = cache[found]
    forced = [a["blocking_pairs"] for a in attempts if not a["feasible"] and a["m"] < found]
    pairs = sorted({tuple(p["pair"]) for group in forced for p in group})
    info = {
        "m_L": m_l,
        "m": found,
        "m_k": need.tolist(),
        "attempts": sorted(attempts, key=lambda a: a["m"]),
        "forced_by_pairs": [list(p) for p in pairs],
        "search": "galloping from m_L then bisection; feasibility by layered path or FPP-SCA",
    }
    report = StageReport("fewest_slots", "found", time.perf_counter() - t0, loops, info)
    return found, m_l, out, back, report


# ---- step 3 and assembly ----------------------------------------------------------------------------


def _full_initial(scenario: Scenario, hp: HoverPoints, m: int, out_q: np.ndarray, back_q: np.ndarray | None):
    """Full-horizon trajectory at P_max from the leg starts (out, and back if solved apart)."""
    K = scenario.K
    pm = np.full((K, m - 1), scenario.p_max_w)
    return assemble(scenario, out_q, pm, hp.q_h, np.full(K, scenario.p_max_w), m,
                    back_q, None if back_q is None else pm)


#: The schemes :func:`solve` runs. ``joint`` is the default (the best method, :mod:`tpc.joint`);
#: ``pipeline`` is the seed's three-step method as this package runs it (with its on/off hover starts
#: and accelerations, each a setting); ``seed`` is the same three steps exactly as the seed report
#: describes them (those settings forced off: :data:`SEED_EXACT`); the ablations hold one part fixed.
SCHEMES = ("joint", "pipeline", "seed", "trajectory-only", "power-only")
DEFAULT_SCHEME = "joint"
#: The settings that make ``pipeline`` the seed's algorithm as published: hover SCA from P_max only,
#: every SCA step expanded at the current iterate, no power polish.
SEED_EXACT = {"hover_on_off_starts": False, "power_polish_steps": 0, "extrapolate": False, "flight_mode": "whole"}


def stay_at_start(scenario: Scenario, settings: Settings, scheme: str, reason: str) -> Solution:
    """The trivially feasible trajectory: every UAV stays at its start for all N slots, with the
    per-slot power allocation there (:func:`tpc.algorithms.power.allocate_power`). Starts are
    validated to lie in the altitude band and d_min apart, so it passes the checker for every
    scenario; a method that finds no flight returns it (outcome "fallback", ``reason`` kept)."""
    from tpc.algorithms.power import allocate_power

    t0 = time.perf_counter()
    K, N = scenario.K, scenario.slots
    q = np.repeat(scenario.uav_start_m.T[:, :, None], N + 2, axis=2)  # [3, K, N+2]
    p = np.zeros((K, N + 2))
    p[:, 1:N + 1] = allocate_power(scenario, q[:, :, 1:N + 1], np.full((K, N), scenario.p_max_w))
    report = check(scenario, q, p, tol=settings.check_tol)
    require_feasible(report, "stay-at-start fallback")
    stages = {"fallback": StageReport("fallback", "stay_at_start", time.perf_counter() - t0, [],
                                      {"reason": reason})}
    return Solution(scenario, settings, scheme, q, p, report, stages,
                    extra={"m": None, "m_L": None, "hover": None, "fallback_reason": reason,
                           "initial_average_sum_rate_bps_hz": report.average_sum_rate_bps_hz},
                    initial_q=q, initial_p=p, start_q=q, start_p=p)


def solve(scenario: Scenario, settings: Settings | None = None, observer: Observer | None = None,
          *, scheme: str = DEFAULT_SCHEME, fallback: bool = True) -> Solution:
    """Solve ``scenario`` with ``scheme``; the result is checked.

    When the method finds no flight (an :class:`InfeasibleScenarioError` from a stage: FPP-SCA
    gave up, or its convex step was infeasible under the solver margins; neither is a proof that
    the scenario has no solution) the stay-at-start trajectory is returned instead,
    ``sol.outcome.outcome == "fallback"`` with the stage's message as the reason; with
    ``fallback=False`` the error is raised.

    ``"joint"`` (default): :func:`tpc.joint.solve_joint`. ``"pipeline"``: the seed's fly-hover-fly
    pipeline (model §6): hover points by SCA, fewest slots, flight SCA with the hover points
    fixed, with this package's on/off hover starts and accelerations as ``settings`` say.
    ``"seed"``: the same pipeline with :data:`SEED_EXACT` (the seed's algorithm as published). The ablations of the replication: ``"trajectory-only"`` (power held at
    P_max in the flight phase and at the hover points) and ``"power-only"`` (trajectory held at the
    initial one, power optimised: the per-slot power allocation of every flight slot).
    """
    settings = settings or Settings()
    observer = observer or Observer()
    if scheme not in SCHEMES:
        raise ValueError(f"solve: unknown scheme '{scheme}' ({', '.join(SCHEMES)})")
    try:
        return _solve_scheme(scenario, settings, observer, scheme)
    except InfeasibleScenarioError as exc:
        if not fallback:
            raise
        return stay_at_start(scenario, settings, scheme, str(exc))


def _solve_scheme(scenario: Scenario, settings: Settings, observer: Observer, scheme: str) -> Solution:
    if scheme == "joint":
        from tpc.joint import solve_joint

        return solve_joint(scenario, settings, observer)
    label = scheme
    if scheme == "seed":
        settings, scheme = settings.replace(**SEED_EXACT), "pipeline"
    stages: dict[str, StageReport] = {}
    hp, stages["hover"] = find_hover_points(scenario, settings, observer)
    if scheme == "trajectory-only":
        hp = dataclasses.replace(hp, p_h=np.full(scenario.K, scenario.p_max_w),
                                 sum_rate_bps_hz=hp.sum_rate_at_p_max_bps_hz)
    m, m_l, out, back, stages["fewest_slots"] = fewest_slots(scenario, hp.q_h, settings, observer)

    t0 = time.perf_counter()
    layers = layer_altitudes_m(scenario, hp.q_h)
    lay_out = out.layered_q
    lay_back = None if back is None else back.layered_q
    init_q, init_p = _full_initial(scenario, hp, m, lay_out, lay_back)
    start_q, start_p = _full_initial(scenario, hp, m, out.q, None if back is None else back.q)
    init_check = check(scenario, init_q, init_p, tol=settings.check_tol)
    start_check = check(scenario, start_q, start_p, tol=settings.check_tol)
    stages["init"] = StageReport("init", out.source, time.perf_counter() - t0, [], {
        "source": out.source,
        "layers_m": None if layers is None else layers.tolist(),
        "layered_feasible": bool(init_check.ok),
        "layered_average_sum_rate_bps_hz": init_check.average_sum_rate_bps_hz,
        "sca_start_average_sum_rate_bps_hz": start_check.average_sum_rate_bps_hz,
    })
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
                         fix_power=scheme == "trajectory-only", fix_trajectory=scheme == "power-only", polish=True,
                         power_pass=scheme == "power-only")
        loops.append(res)
        solved[name] = (res.q, res.p)
    outcome = "skipped" if m == 1 else ",".join(lp.outcome.value for lp in loops)
    stages["flight_sca"] = StageReport("flight_sca", outcome, time.perf_counter() - t0, loops,
                                       {"reason": "; ".join(lp.reason for lp in loops)})

    t0 = time.perf_counter()
    q_out, p_out = solved["flight"]
    q_b, p_b = solved.get("flight-back", (None, None))
    q, p = assemble(scenario, q_out, p_out, hp.q_h, hp.p_h, m, q_b, p_b)
    report = check(scenario, q, p, tol=settings.check_tol)
    stages["assembly"] = StageReport("assembly", "checked" if report.ok else "failed", time.perf_counter() - t0,
                                     [], {"lemma1_mirrored": back is None, "hover_slots": scenario.slots + 2 - 2 * m})
    require_feasible(report, "assembly")
    return Solution(scenario, settings, label, q, p, report, stages,
                    extra={"m": m, "m_L": m_l, "hover": hp,
                           "initial_average_sum_rate_bps_hz": init_check.average_sum_rate_bps_hz,
                           "sca_start_average_sum_rate_bps_hz": start_check.average_sum_rate_bps_hz},
                    initial_q=init_q, initial_p=init_p, start_q=start_q, start_p=start_p)


def solve_full_horizon(scenario: Scenario, q0: np.ndarray, p0: np.ndarray, settings: Settings | None = None,
                       observer: Observer | None = None, *, power_pass: bool = False) -> Solution:
    """The seed's "benchmark strategy": SCA over all N slots at once from (q0 [3, K, N+2],
    p0 [K, N+2]), without the fly-hover-fly reduction. The result is checked. With
    ``power_pass`` every step is preceded by the per-slot power allocation (off by default: the
    replication measures the seed's benchmark as the seed describes it)."""
    settings = settings or Settings()
    observer = observer or Observer()
    N = scenario.slots
    start_check = check(scenario, q0, p0, tol=settings.check_tol)
    require_feasible(start_check, "full-horizon start")
    t0 = time.perf_counter()
    start = scenario.uav_start_m.T.copy()
    block = Block(scenario=scenario, M=N, left=start, right=start)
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
                        {"reason": res.reason})
    return Solution(scenario, settings, "full-horizon", q, p, report, {"full_horizon_sca": stage},
                    extra={"start_average_sum_rate_bps_hz": start_check.average_sum_rate_bps_hz})


__all__ = ["solve", "solve_full_horizon", "stay_at_start", "Solution", "StageReport", "HoverPoints"]
