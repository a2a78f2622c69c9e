"""Convex building blocks (model §4): the concave rate surrogate, the linearised separation, and
the convex subproblems of each SCA step, built as vectorised CVXPY problems on scaled data.

Scaling (model §8): lengths are divided by ``L = settings.length_scale_m`` and powers by P_max, so
positions are O(1-10), squared distances O(1-100) and gamma_hat = gamma_0 P_max / L^2 is O(1e3)
instead of 1e7 against distances of 1e4-1e6 m^2. Amplitudes are a = sqrt(p / P_max) in [0, 1].

A :class:`Block` is a run of M consecutive free slots between fixed anchors: the flight phase
(anchors: start and hover point), the whole horizon (start and start), or one hover slot (start
and start, with ``steps = c`` slots of travel allowed on each side).

Cone count per slot: K exponential cones (one log per link), K second-order cones of size 5 (one
epigraph of ||q_j - q_bar_j||^2 per UAV, shared by every BS), K(K-1) rotated cones of size 3 (the
interference quad-over-lin terms), 1 cone per UAV and transition for the level speed.
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import cvxpy as cp
import numpy as np

from tpc.scenario import Scenario
from tpc.settings import Settings


@dataclasses.dataclass(frozen=True)
class Block:
    """M free slots between anchors (metres).

    left: [3, K] position before the first free slot; right: [3, K] after the last, or None.
    left_steps/right_steps: slots of travel the first/last transition may take.
    weights: [M] objective weight of each free slot.
    pairs: [P, 2] int, the pairs (i, j), i < j, whose separation rows are built; None = all.
    """

    scenario: Scenario
    M: int
    left: np.ndarray  # [3, K]
    right: np.ndarray | None  # [3, K]
    left_steps: int = 1
    right_steps: int = 1
    weights: np.ndarray | None = None  # [M]
    pairs: np.ndarray | None = None  # [P, 2] int, i < j; None = every pair

    def pair_index(self) -> tuple[np.ndarray, np.ndarray]:
        """(j, k) index arrays of the pairs whose separation rows are built (j < k)."""
        if self.pairs is None:
            return np.triu_indices(self.scenario.K, 1)
        pr = np.asarray(self.pairs, dtype=int).reshape(-1, 2)
        return pr[:, 0], pr[:, 1]

    def w(self) -> np.ndarray:
        return np.ones(self.M) if self.weights is None else np.asarray(self.weights, dtype=float)

    def with_anchors(self, q_free: np.ndarray) -> np.ndarray:
        """[3, K, M + 1 (+1)]: the free slots with their anchors attached."""
        parts = [self.left[:, :, None], q_free]
        if self.right is not None:
            parts.append(self.right[:, :, None])
        return np.concatenate(parts, axis=2)

    def steps(self) -> np.ndarray:
        """[transitions]: slots each transition may take."""
        n = self.M + (1 if self.right is not None else 0)
        s = np.ones(n)
        s[0] = self.left_steps
        if self.right is not None:
            s[-1] = self.right_steps if self.M > 0 else max(self.left_steps, self.right_steps)
        return s

    def free_slice(self) -> slice:
        return slice(1, 1 + self.M)


@dataclasses.dataclass
class SolveInfo:
    """What one convex subproblem cost and returned."""

    status: str
    objective: float | None
    solve_time_s: float
    compile_time_s: float
    wall_time_s: float
    solver_iterations: int | None
    retries: list[dict[str, str]] = dataclasses.field(default_factory=list)
    solver: str | None = None  # the attempt whose point was used


# ---- NumPy reference of the surrogate (model §4), SI units ---------------------------------------


def surrogate_rates_nats(
    q: np.ndarray, a: np.ndarray, q_bar: np.ndarray, a_bar: np.ndarray, gamma0: float, bs_m: np.ndarray
) -> np.ndarray:
    """R_tilde[k, t] in nats (model §4), for q, q_bar: [3, K, T] metres and a, a_bar: [K, T] in
    sqrt(W). Returns NaN where the surrogate is outside its domain (first log argument <= 0 or
    some l_jk <= 0)."""
    from tpc.model import sq_distances_m2

    d_bar = sq_distances_m2(q_bar, bs_m)  # [j, k, T]
    d = sq_distances_m2(q, bs_m)
    K = q.shape[1]
    off = ~np.eye(K, dtype=bool)[:, :, None]  # j != k
    i_bar = gamma0 * np.sum(np.where(off, a_bar[:, None, :] ** 2 / d_bar, 0.0), axis=0)  # [k, T]
    first = 1.0 + gamma0 * np.sum(
        2.0 * a_bar[:, None, :] * a[:, None, :] / d_bar - a_bar[:, None, :] ** 2 * d / d_bar**2, axis=0
    )
    g = q_bar[:, :, None, :] - bs_m.T[:, None, :, None]  # [3, j, k, T]
    ell = d_bar + 2.0 * np.einsum("cjkt,cjkt->jkt", g, (q - q_bar)[:, :, None, :])
    valid_ell = np.all(np.where(off, ell > 0.0, True), axis=0)
    interf = np.sum(np.where(off, a[:, None, :] ** 2 / np.where(ell > 0, ell, 1.0), 0.0), axis=0)
    out = (
        np.log(np.where(first > 0, first, np.nan))
        - np.log1p(i_bar)
        + i_bar / (1.0 + i_bar)
        - gamma0 / (1.0 + i_bar) * interf
    )
    return np.where(valid_ell, out, np.nan)


def linearised_separation_m2(q: np.ndarray, q_bar: np.ndarray) -> np.ndarray:
    """[pairs, T]: 2 (q_bar_k - q_bar_j)^T (q_k - q_j) - ||q_bar_k - q_bar_j||^2 for j < k (eq. 17);
    >= d_min^2 implies ||q_k - q_j|| >= d_min, with equality of both sides at q = q_bar."""
    K = q.shape[1]
    j, k = np.triu_indices(K, 1)
    db = q_bar[:, k, :] - q_bar[:, j, :]
    return 2.0 * np.einsum("cpt,cpt->pt", db, q[:, k, :] - q[:, j, :]) - np.einsum("cpt,cpt->pt", db, db)


# ---- CVXPY subproblems -------------------------------------------------------------------------


class _Scaled:
    """The block's data in solver units (lengths / L)."""

    def __init__(self, block: Block, settings: Settings):
        sc = block.scenario
        L = settings.length_scale_m
        self.L = L
        self.K = sc.K
        self.M = block.M
        self.m = settings.margin
        self.bs = sc.bs_m / L  # [K, 3]
        self.gamma = sc.gamma0_per_w * sc.p_max_w / L**2
        self.left = block.left / L
        self.right = None if block.right is None else block.right / L
        steps = block.steps()
        self.step_level = sc.v_level_mps * sc.slot_s * steps / L * (1.0 - self.m)  # [transitions]
        self.step_up = sc.v_ascend_mps * sc.slot_s * steps / L * (1.0 - self.m)
        self.step_down = sc.v_descend_mps * sc.slot_s * steps / L * (1.0 - self.m)
        self.z_lo = (sc.h_min_m + self.m * sc.h_max_m) / L
        self.z_hi = sc.h_max_m * (1.0 - self.m) / L
        self.dmin2 = (sc.d_min_m * (1.0 + self.m) / L) ** 2
        self.pairs = block.pair_index()  # (j, k), j < k: the separation rows built


def _motion_constraints(s: _Scaled, X: list[cp.Variable]) -> list[cp.Constraint]:
    """Altitude (1), level speed (2a) and vertical speed (2b) on free slots and anchors."""
    cons: list[cp.Constraint] = [X[2] >= s.z_lo, X[2] <= s.z_hi]
    seq = []
    for c in range(3):
        parts = [s.left[c][:, None], X[c]]
        if s.right is not None:
            parts.append(s.right[c][:, None])
        seq.append(cp.hstack(parts))
    diffs = [seq[c][:, 1:] - seq[c][:, :-1] for c in range(3)]  # [K, transitions]
    n_tr = diffs[0].shape[1]
    bound = np.tile(s.step_level, (s.K, 1))  # [K, transitions]
    cons.append(
        cp.SOC(cp.vec(bound, order="F"),
               cp.vstack([cp.vec(diffs[0], order="F"), cp.vec(diffs[1], order="F")]), axis=0)
    )
    cons.append(diffs[2] <= np.tile(s.step_up, (s.K, 1)))
    cons.append(diffs[2] >= -np.tile(s.step_down, (s.K, 1)))
    assert n_tr == len(s.step_level)
    return cons


#: Largest objective coefficient gamma_hat / (1 + I_bar_k) an interference term may carry before
#: the rate step is rewritten (:func:`interference_scaling`). Clarabel's equilibration rescales
#: rows and columns by at most 1e4 (``equilibrate_max_scaling``), so coefficients beyond that
#: relative to the rate terms (O(1)) cannot be balanced. gamma_hat = gamma_0 P_max / L^2 is 1e3
#: for the seed's radio values, so no ordinary scenario reaches it.
INTERFERENCE_COEF_MAX = 1e4


@dataclasses.dataclass(frozen=True)
class InterferenceScaling:
    """How the interference terms of one rate step are posed (:func:`interference_scaling`).

    scale: [K, M] factor s_k[n]: the solver variable is V_hat = s V, so the objective carries
    gamma_hat / ((1 + I_bar) s) per term and the cone V_hat ell >= s a_j^2. silent: [K, M] links
    with a_bar exactly 0 at the expansion point (only marked when rewritten): their a_j is fixed
    to 0 and their interference cones are replaced by ell_jk >= 0."""

    rewritten: bool
    scale: np.ndarray  # [K, M]
    silent: np.ndarray  # [K, M] bool


def interference_scaling(s: _Scaled, x_bar: np.ndarray, a_bar: np.ndarray,
                         fix_power: bool = False) -> InterferenceScaling:
    """Pose the interference terms of a rate step so the cone program stays well scaled; the
    mathematics (optimal value, and an optimal point of the original program) is unchanged.

    The linearised interference term of link k costs gamma_hat / (1 + I_bar_k) per unit of
    V_jk >= a_j^2 / ell_jk. With a huge gamma_hat (P_max = 1e10 W, noise -250 dBm/Hz, ...) and
    the interferers of k (nearly) silent, that coefficient is ~gamma_hat = 1e13 while V is
    ~1e-13 or 0, and Clarabel reports 'unbounded' or a numerical error. When some coefficient
    exceeds :data:`INTERFERENCE_COEF_MAX`, every interference term is rewritten:

    - V_hat = coef_k V (a change of variables): each term's objective coefficient becomes the
      slot weight, and the cone reads V_hat ell >= coef_k a_j^2;
    - a link with a_bar_j = 0 exactly: its amplitude enters no rate term (c1 = 2 gamma a_bar /
      d_bar = 0) and only costs interference, so every optimum has a_j = 0 and V_jk = 0; a_j is
      fixed to 0 and its cones become the one constraint they still imposed, ell_jk >= 0.

    Below the threshold nothing changes (the program is bit-identical), so every result on
    ordinary inputs is as before."""
    K, M = a_bar.shape
    ones, none = np.ones((K, M)), np.zeros((K, M), dtype=bool)
    if K < 2:
        return InterferenceScaling(False, ones, none)
    g = x_bar[:, :, None, :] - s.bs.T[:, None, :, None]  # [3, j, k, M]
    d_bar = np.einsum("cjkm,cjkm->jkm", g, g)  # [j, k, M]
    off = ~np.eye(K, dtype=bool)[:, :, None]
    i_bar = s.gamma * np.sum(np.where(off, a_bar[:, None, :] ** 2 / d_bar, 0.0), axis=0)  # [k, M]
    coef = s.gamma / (1.0 + i_bar)  # [k, M]
    if not coef.max() > INTERFERENCE_COEF_MAX:
        return InterferenceScaling(False, ones, none)
    return InterferenceScaling(True, coef, none if fix_power else (a_bar == 0.0))


def _separation_expr(s: _Scaled, X: list[cp.Variable], x_bar: np.ndarray) -> cp.Expression:
    """[pairs, M] linearised separation (eq. 17) in scaled units (the block's pairs only)."""
    j, k = s.pairs
    db = x_bar[:, k, :] - x_bar[:, j, :]  # [3, P, M]
    expr = -np.einsum("cpm,cpm->pm", db, db)
    for c in range(3):
        expr = expr + cp.multiply(2.0 * db[c], X[c][k, :] - X[c][j, :])
    return expr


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

#: The attempts, in order: Clarabel as configured; Clarabel with 4x the iterations and 100x looser
#: tolerances; SCS (a first-order method, robust but less accurate: its point usually needs the
#: exact checker's blessing, which the SCA loops ask for anyway).
SOLVE_ATTEMPTS = ("clarabel", "clarabel-relaxed", "scs")


@dataclasses.dataclass
class Attempt:
    """One solver attempt on a subproblem, in scaled units (lengths / L)."""

    status: str
    x: np.ndarray | None = None  # [3, K, M]
    second: np.ndarray | None = None  # a [K, M] (rate step) or slack [P, M] (FPP step)
    objective: float | None = None  # rate: sum_n w_n sum_k R_tilde in nats; FPP: sum(slack) / dmin2
    solve_time_s: float = 0.0
    iterations: int | None = None
    compile_time_s: float = 0.0
    detail: str = ""


class _Job:
    """A subproblem that can be tried by several attempts (direct Clarabel, or CVXPY + a solver)."""

    def __init__(self, kind: str, block: Block, x_bar: np.ndarray, a_bar: np.ndarray | None, settings: Settings,
                 fix_power_a: np.ndarray | None = None, fix_trajectory: bool = False):
        self.kind, self.block, self.x_bar, self.a_bar = kind, block, x_bar, a_bar
        self.settings, self.fix_power_a, self.fix_trajectory = settings, fix_power_a, fix_trajectory
        self.s = _Scaled(block, settings)
        self._cvx = None

    def run(self, attempt: str) -> Attempt:
        if self.settings.backend == "clarabel" and attempt != "scs":
            return self._direct(attempt)
        return self._cvxpy(attempt)

    def _direct(self, attempt: str) -> Attempt:
        from tpc import clarabel_direct as cd

        if self.kind == "rate":
            st, x, a, obj, t, it, build = cd.rate_step(self.s, self.block, self.x_bar, self.a_bar, self.block.w(),
                                                       self.settings, self.fix_power_a, self.fix_trajectory, attempt)
        else:
            st, x, a, obj, t, it, build = cd.fpp_step(self.s, self.x_bar, self.settings, attempt)
        return Attempt(st, x, a, obj, t, it, build)

    def _cvxpy(self, attempt: str) -> Attempt:
        if self._cvx is None:
            t0 = time.perf_counter()
            self._cvx = (_build_rate if self.kind == "rate" else _build_fpp)(self)
            self._build_s = time.perf_counter() - t0
        problem, X, second, finish = self._cvx
        try:
            with warnings.catch_warnings():  # "may be inaccurate": the status is recorded instead
                warnings.simplefilter("ignore", UserWarning)
                if attempt == "scs":
                    problem.solve(solver=cp.SCS, eps_abs=1e-7, eps_rel=1e-7, max_iters=20000)
                else:
                    tol = self.settings.solver_tol if attempt == "clarabel" else min(1e-4, self.settings.solver_tol * 100)
                    it = self.settings.solver_max_iter * (1 if attempt == "clarabel" else 4)
                    problem.solve(solver=cp.CLARABEL, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=it)
            status, detail = str(problem.status), ""
        except cp.error.SolverError as exc:  # the solver raised, or returned no usable status
            status, detail = "solver_error", (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        stats = problem.solver_stats
        t = float(getattr(stats, "solve_time", None) or 0.0) if stats is not None else 0.0
        iters = getattr(stats, "num_iters", None) if stats is not None else None
        comp = float(getattr(problem, "compilation_time", None) or 0.0) + self._build_s
        self._build_s = 0.0
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or problem.value is None or second.value is None:
            return Attempt(status, solve_time_s=t, iterations=iters, compile_time_s=comp, detail=detail)
        x = np.stack([X[c].value for c in range(3)])
        return Attempt(status, x, np.asarray(second.value), finish(float(problem.value)), t, iters, comp, detail)


def _run_attempt(job: _Job, attempt: str) -> Attempt:
    """The one place an attempt reaches a solver (fault-injection tests patch this)."""
    return job.run(attempt)


def _solve(job: _Job, *, stop_on_infeasible: bool = False) -> tuple[Attempt | None, SolveInfo]:
    """Run the attempts under :data:`STATUS_POLICY`; ``info.retries`` lists every failed one."""
    t0 = time.perf_counter()
    retries: list[dict[str, str]] = []
    solve_t, comp_t, used, last = 0.0, 0.0, None, None
    for attempt in SOLVE_ATTEMPTS:
        res = _run_attempt(job, attempt)
        last = res
        solve_t += res.solve_time_s
        comp_t += res.compile_time_s
        decision = STATUS_POLICY.get(res.status, "retry")
        if stop_on_infeasible and res.status == "infeasible":
            decision = "stop"
        if decision == "accept" and res.x is not None:
            used = attempt
            break
        retries.append({"attempt": attempt, "status": res.status, "detail": res.detail, "decision": decision})
        if decision == "stop":
            break
    info = SolveInfo(status=last.status, objective=None, solve_time_s=solve_t, compile_time_s=comp_t,
                     wall_time_s=time.perf_counter() - t0, solver_iterations=last.iterations,
                     retries=retries, solver=used)
    return (last if used else None), info


def _build_rate(job: _Job):
    """The CVXPY form of problem (18) on a block (the readable reference of the direct assembly)."""
    s, block, x_bar, a_bar = job.s, job.block, job.x_bar, job.a_bar
    K, M = s.K, s.M
    w = block.w()
    X = [cp.Variable((K, M), name=f"x{c}") for c in range(3)]
    A = cp.Variable((K, M), name="a")
    cons: list[cp.Constraint] = []
    if job.fix_trajectory:
        cons += [X[c] == x_bar[c] for c in range(3)]
    else:
        cons += _motion_constraints(s, X)
        if K > 1 and s.pairs[0].size:
            cons.append(_separation_expr(s, X, x_bar) >= s.dmin2)
    inter = interference_scaling(s, x_bar, a_bar, fix_power=job.fix_power_a is not None)
    if job.fix_power_a is not None:
        cons.append(A == job.fix_power_a)
    else:
        cons += [A >= 0.0, A <= 1.0]
        if inter.silent.any():  # (the direct assembly also drops their interference cones)
            cons.append(cp.multiply(inter.silent.astype(float), A) == 0.0)
    delta = [X[c] - x_bar[c] for c in range(3)]  # [K, M] each
    # W[j, n] >= ||delta_j[n]||^2  as  ||(2 delta, W - 1)|| <= W + 1
    Wv = cp.Variable((K, M), name="w")
    cons.append(
        cp.SOC(cp.vec(Wv + 1.0, order="F"),
               cp.vstack([cp.vec(2.0 * delta[c], order="F") for c in range(3)] + [cp.vec(Wv - 1.0, order="F")]),
               axis=0)
    )
    g = x_bar[:, :, None, :] - s.bs.T[:, None, :, None]  # [3, j, k, M]
    d_bar = np.einsum("cjkm,cjkm->jkm", g, g)  # [j, k, M]
    off = ~np.eye(K, dtype=bool)
    i_bar = s.gamma * np.sum(np.where(off[:, :, None], a_bar[:, None, :] ** 2 / d_bar, 0.0), axis=0)  # [k, M]
    c1 = 2.0 * s.gamma * a_bar[:, None, :] / d_bar  # [j, k, M]
    c2 = s.gamma * a_bar[:, None, :] ** 2 / d_bar**2  # [j, k, M]
    obj_terms = []
    const = float(np.sum(w[None, :] * (-np.log1p(i_bar) + i_bar / (1.0 + i_bar))))
    V = cp.Variable((K * max(K - 1, 1), M), name="v") if K > 1 else None
    for k in range(K):
        lin = 2.0 * sum(cp.multiply(c2[:, k, :] * g[c, :, k, :], delta[c]) for c in range(3))  # [j, M]
        u = 1.0 + cp.sum(cp.multiply(c1[:, k, :], A) - cp.multiply(c2[:, k, :], Wv) - lin, axis=0) \
            - np.sum(c2[:, k, :] * d_bar[:, k, :], axis=0)
        obj_terms.append(cp.sum(cp.multiply(w, cp.log(u))))
        if K > 1:
            js = np.flatnonzero(off[:, k])
            ell = d_bar[js, k, :] + 2.0 * sum(cp.multiply(g[c, js, k, :], delta[c][js, :]) for c in range(3))
            Vk = V[k * (K - 1):(k + 1) * (K - 1), :]
            amp = A[js, :]  # V_hat = s_k V when interference_scaling rewrote the step
            if inter.rewritten:
                amp = cp.multiply(np.tile(np.sqrt(inter.scale[k]), (K - 1, 1)), amp)
            cons.append(
                cp.SOC(cp.vec(Vk + ell, order="F"),
                       cp.vstack([cp.vec(2.0 * amp, order="F"), cp.vec(Vk - ell, order="F")]), axis=0)
            )
            coef = s.gamma / (1.0 + i_bar[k]) / inter.scale[k]  # [M]
            obj_terms.append(-cp.sum(cp.multiply(np.tile(w * coef, (K - 1, 1)), Vk)))
    norm = 1.0 / (K * float(np.sum(w)))
    problem = cp.Problem(cp.Maximize(norm * cp.sum(cp.hstack(obj_terms))), cons)
    return problem, X, A, lambda value: value / norm + const


def _build_fpp(job: _Job):
    s, x_bar = job.s, job.x_bar
    K, M = s.K, s.M
    X = [cp.Variable((K, M), name=f"x{c}") for c in range(3)]
    cons = _motion_constraints(s, X)
    S = cp.Variable((s.pairs[0].size, M), name="slack", nonneg=True)
    cons.append(_separation_expr(s, X, x_bar) >= s.dmin2 - S)
    # Normalise by d_min^2 so the objective is O(1) per violated pair and slot.
    problem = cp.Problem(cp.Minimize(cp.sum(S) / s.dmin2), cons)
    return problem, X, S, lambda value: value


def solve_rate_step(
    block: Block, q_bar: np.ndarray, p_bar: np.ndarray, settings: Settings, *, fix_power: np.ndarray | None = None,
    fix_trajectory: bool = False,
) -> tuple[np.ndarray | None, np.ndarray | None, SolveInfo]:
    """One SCA step of problem (18) on a block, expanded at (q_bar [3,K,M] m, p_bar [K,M] W).

    Maximises sum_n w_n sum_k R_tilde_k[n] subject to (1), (2a), (2b), (4) and the linearised (3).
    ``fix_power`` ([K, M] W) holds the power fixed (trajectory-only ablation); ``fix_trajectory``
    holds the positions at q_bar (power-only ablation). Returns (q [3,K,M] m, p [K,M] W, info);
    q and p are None when no attempt returned a solution. ``info.objective`` is the surrogate's
    optimal value, sum_n w_n sum_k R_tilde in bit/s/Hz.
    """
    sc = block.scenario
    L = settings.length_scale_m
    a_bar = np.sqrt(np.clip(p_bar / sc.p_max_w, 0.0, 1.0))  # [K, M]
    fix_a = None if fix_power is None else np.sqrt(np.clip(fix_power / sc.p_max_w, 0.0, 1.0))
    job = _Job("rate", block, q_bar / L, a_bar, settings, fix_a, fix_trajectory)
    res, info = _solve(job)
    if res is None:
        return None, None, info
    info.objective = res.objective / np.log(2.0)
    a = np.clip(res.second, 0.0, 1.0)
    return res.x * L, sc.p_max_w * a**2, info


def solve_fpp_step(
    block: Block, q_bar: np.ndarray, settings: Settings
) -> tuple[np.ndarray | None, np.ndarray | None, SolveInfo]:
    """One FPP-SCA step (seed eq. 22, Mehanna et al. 2015): minimise the total slack s >= 0 of the
    linearised separation (eq. 21) subject to (1), (2a), (2b). Returns (q [3,K,M] m,
    slack [pairs, M] in m^2, info); ``info.objective`` is the slack sum in m^2."""
    L = settings.length_scale_m
    job = _Job("fpp", block, q_bar / L, None, settings)
    res, info = _solve(job, stop_on_infeasible=True)
    if res is None:
        return None, None, info
    info.objective = res.objective * job.s.dmin2 * L**2
    return res.x * L, np.maximum(res.second, 0.0) * L**2, info
