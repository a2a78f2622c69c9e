"""The CVXPY backend, and a NumPy reference of the surrogate (model §4).

:func:`rate_problem` and :func:`fpp_problem` write a subproblem description of
:mod:`tpc.conic.subproblem` as a readable, vectorised ``cvxpy.Problem``: the same cone program the direct
backend (:mod:`tpc.conic.clarabel_direct`) lays out by index arithmetic, with the same coefficients,
rescalings (u / u_bar in the log terms, V_hat = s V in the interference terms), margins and
separation pairs. :func:`solve_attempt` hands it to Clarabel or, for the last attempt, to SCS.

Scaling (model §8): lengths are divided by ``L = settings.length_scale_m`` and powers by P_max, so
positions are O(1-10), squared distances O(1-100) and gamma_hat = gamma_0 P_max / L^2 is O(1e3)
instead of 1e7 against distances of 1e4-1e6 m^2. Amplitudes are a = sqrt(p / P_max) in [0, 1].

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

from tpc.conic.attempt import CLARABEL_LINEAR_SOLVER, Attempt, AttemptOptions
from tpc.conic.scaling import Scaled
from tpc.conic.subproblem import Description, FppStep, RateStep, Separation


# ---- NumPy reference of the surrogate (model §4), SI units ---------------------------------------


def surrogate_rates_nats(
    q: np.ndarray, a: np.ndarray, q_bar: np.ndarray, a_bar: np.ndarray, gamma0: float, bs_m: np.ndarray
) -> np.ndarray:
    """The concave rate surrogate R_tilde (model §4), evaluated in NumPy: the independent reference
    the cone programs are tested against.

    Parameters
    ----------
    q, q_bar : np.ndarray
        [3, K, T] positions and expansion positions in m.
    a, a_bar : np.ndarray
        [K, T] amplitudes and expansion amplitudes in sqrt(W).
    gamma0 : float
        Reference SNR gamma_0 in 1/W (``Scenario.gamma0_per_w``).
    bs_m : np.ndarray
        [K, 3] BS positions in m.

    Returns
    -------
    np.ndarray
        [K, T] R_tilde in nats; NaN where the surrogate is outside its domain (first log argument
        <= 0 or some l_jk <= 0).
    """
    from tpc.model.channel import sq_distances_m2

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
    """The linearised separation (eq. 17) in NumPy, over every pair j < k (``np.triu_indices``).

    Parameters
    ----------
    q, q_bar : np.ndarray
        [3, K, T] positions and expansion positions in m.

    Returns
    -------
    np.ndarray
        [K (K - 1) / 2, T] in m^2: 2 (q_bar_k - q_bar_j)^T (q_k - q_j) - ||q_bar_k - q_bar_j||^2;
        >= d_min^2 implies ||q_k - q_j|| >= d_min, with equality of both sides at q = q_bar.
    """
    K = q.shape[1]
    j, k = np.triu_indices(K, 1)
    db = q_bar[:, k, :] - q_bar[:, j, :]
    return 2.0 * np.einsum("cpt,cpt->pt", db, q[:, k, :] - q[:, j, :]) - np.einsum("cpt,cpt->pt", db, db)


# ---- CVXPY backend ------------------------------------------------------------------------------


def _motion_constraints(scaled: Scaled, X: list[cp.Variable]) -> list[cp.Constraint]:
    """Altitude (1), level speed (2a) and vertical speed (2b) on free slots and anchors."""
    cons: list[cp.Constraint] = [X[2] >= scaled.z_lo, X[2] <= scaled.z_hi]
    seq = []
    for c in range(3):
        parts = [scaled.left[c][:, None], X[c]]
        if scaled.right is not None:
            parts.append(scaled.right[c][:, None])
        seq.append(cp.hstack(parts))
    diffs = [seq[c][:, 1:] - seq[c][:, :-1] for c in range(3)]  # [K, transitions]
    bound = np.tile(scaled.step_level, (scaled.K, 1))  # [K, transitions]
    cons.append(
        cp.SOC(cp.vec(bound, order="F"),
               cp.vstack([cp.vec(diffs[0], order="F"), cp.vec(diffs[1], order="F")]), axis=0)
    )
    cons.append(diffs[2] <= np.tile(scaled.step_up, (scaled.K, 1)))
    cons.append(diffs[2] >= -np.tile(scaled.step_down, (scaled.K, 1)))
    return cons


def _separation_expr(sep: Separation, X: list[cp.Variable]) -> cp.Expression:
    """[P, M] linearised separation (eq. 17) over the description's pairs, scaled units."""
    expr = -sep.sq
    for c in range(3):
        expr = expr + cp.multiply(2.0 * sep.db[c], X[c][sep.k, :] - X[c][sep.j, :])
    return expr


def _built_separation(sep: Separation, X: list[cp.Variable]) -> cp.Expression | None:
    """The rows the description builds: [P, M] (every row), or a working set's in (pair, slot)
    order (flat); None when there is none."""
    if sep.rows is None:
        return _separation_expr(sep, X) if sep.j.size else None
    if not sep.rows.any():
        return None
    return cp.vec(_separation_expr(sep, X), order="C")[np.flatnonzero(sep.rows.ravel())]


@dataclasses.dataclass(frozen=True, eq=False)
class CvxpyProgram:
    """A description as a ``cvxpy.Problem``: its position variables X (3 of [K, M]), the second
    result variable (amplitudes [K, M] or slack [P, M]) and the build time."""

    problem: cp.Problem
    X: list[cp.Variable]
    second: cp.Variable
    build_time_s: float


def rate_problem(desc: RateStep) -> CvxpyProgram:
    """The rate step (problem 18) as a ``cvxpy.Problem`` (maximised value: ``norm * (...)``, see
    :class:`tpc.conic.subproblem.RateStep`).

    Parameters
    ----------
    desc : RateStep
        From :func:`tpc.conic.subproblem.describe_rate_step`.

    Returns
    -------
    CvxpyProgram
    """
    t0 = time.perf_counter()
    scaled, x_bar = desc.scaled, desc.x_bar
    K, M = scaled.K, scaled.M
    w = desc.weights
    X = [cp.Variable((K, M), name=f"x{c}") for c in range(3)]
    A = cp.Variable((K, M), name="a")
    cons: list[cp.Constraint] = []
    if desc.fix_trajectory:
        cons += [X[c] == x_bar[c] for c in range(3)]
    else:
        cons += _motion_constraints(scaled, X)
        if desc.separation is not None:
            built = _built_separation(desc.separation, X)
            if built is not None:
                cons.append(built >= desc.separation.dmin2)
    if desc.fix_a is not None:
        cons.append(A == desc.fix_a)
    else:
        not_silent = np.flatnonzero(~desc.silent.ravel())  # (k, n) row-major
        a_flat = cp.vec(A, order="C")
        cons += [a_flat[not_silent] >= 0.0, a_flat[not_silent] <= 1.0]
        if desc.silent.any():
            cons.append(a_flat[np.flatnonzero(desc.silent.ravel())] == 0.0)
    if desc.moving_uavs is not None:  # a group step: the other UAVs held at the expansion point
        out = np.flatnonzero(~desc.moving_uavs)
        cons += [X[c][out, :] == x_bar[c][out, :] for c in range(3)]
        if desc.fix_a is None:
            cons.append(A[out, :] == np.where(desc.silent, 0.0, desc.a_bar)[out, :])
    delta = [X[c] - x_bar[c] for c in range(3)]  # [K, M] each
    # W[j, n] >= ||delta_j[n]||^2  as  ||(2 delta, W - 1)|| <= W + 1
    Wv = cp.Variable((K, M), name="w")
    cons.append(
        cp.SOC(cp.vec(Wv + 1.0, order="F"),
               cp.vstack([cp.vec(2.0 * delta[c], order="F") for c in range(3)] + [cp.vec(Wv - 1.0, order="F")]),
               axis=0)
    )
    rc, inter = desc.rates, desc.interference
    obj_terms = []
    logs = []  # [M] expression per k: ln u_kn
    # t <= ln u = ln u_bar + ln(u / u_bar): CVXPY's cone for the log is (t', 1, u / u_bar) with
    # t' = t - ln u_bar, the direct backend's (t - ln u_bar, 1, u / u_bar).
    for k in range(K):
        u_rel = rc.u0[k] + cp.sum(cp.multiply(rc.ca[:, k, :], A) - cp.multiply(rc.cw[:, k, :], Wv)
                                  - sum(cp.multiply(rc.cx[c][:, k, :], X[c]) for c in range(3)), axis=0)
        logs.append(cp.log(u_rel) + rc.log_u_bar[k])
        obj_terms.append(cp.sum(cp.multiply(w, logs[-1])))
    if inter is not None:
        # V_hat[k, j, n] in rows k (K - 1) + i (i-th transmitter j != k), columns n
        V = cp.Variable((K * (K - 1), M), name="v")
        ell = cp.vstack([inter.lconst[k] + 2.0 * sum(cp.multiply(inter.gl[c][k], X[c][inter.jj[k], :])
                                                     for c in range(3)) for k in range(K)])
        amp = cp.vstack([cp.multiply(inter.root[k], A[inter.jj[k], :]) for k in range(K)])
        keep = np.flatnonzero(inter.keep.reshape(K * (K - 1), M).ravel())  # (row, n) row-major
        drop = np.flatnonzero(~inter.keep.reshape(K * (K - 1), M).ravel())
        v_f, ell_f, amp_f = (cp.vec(e, order="C") for e in (V, ell, amp))
        # V_hat ell >= root^2 a_j^2  as  ||(2 root a_j, V_hat - ell)|| <= V_hat + ell
        if keep.size:
            cons.append(cp.SOC(v_f[keep] + ell_f[keep], cp.vstack([2.0 * amp_f[keep], v_f[keep] - ell_f[keep]]),
                               axis=0))
        if drop.size:  # a silent transmitter: V_hat = 0 (and ell >= 0 but in a group step)
            cons += [v_f[drop] == 0.0] + ([ell_f[drop] >= 0.0] if inter.ell_floor else [])
        cost = np.repeat(w[None, :] * inter.coef, K - 1, axis=0)  # [K (K - 1), M]
        obj_terms.append(-cp.sum(cp.multiply(cost, V)))
    if desc.objective is None:
        objective = desc.norm * cp.sum(cp.hstack(obj_terms))
    else:
        objective = _objective(desc.objective, logs, None if inter is None else V, cons)
    problem = cp.Problem(cp.Maximize(objective), cons)
    return CvxpyProgram(problem, X, A, time.perf_counter() - t0)


def _objective(form, logs: list, V, cons: list) -> cp.Expression:
    """An :class:`~tpc.conic.subproblem.ObjectiveForm` written with CVXPY atoms (model §10), the readable
    form of :func:`tpc.conic.clarabel_direct._objective_rows`: the surrogate average rate of UAV k is
    A_k = avg_t_k . ln u_k - avg_v_k . sum_j V_hat_kj + avg_const_k; the objective is the form's
    concave function of them, and each minimum rate a constraint A_k >= r_k (with a penalty, soft:
    A_k + s_k >= r_k, s_k >= 0, penalised). Appends to ``cons``."""
    K = len(logs)
    avg = []
    for k in range(K):
        a_k = form.avg_t[k] @ logs[k] + form.avg_const[k]
        if V is not None:
            a_k = a_k - form.avg_v[k] @ cp.sum(V[k * (K - 1):(k + 1) * (K - 1), :], axis=0)
        avg.append(a_k)
    A = cp.hstack(avg)
    ws = float(np.sum(form.uav_w))
    soft = 0.0
    if form.penalty is not None:  # soft minimum rates: A_k + s_k >= r_k, s_k >= 0, penalised
        ks = np.flatnonzero(form.min_nats > 0)
        s = cp.Variable(K, nonneg=True)
        cons.append(A[ks] + s[ks] >= form.min_nats[ks])
        soft = form.penalty * cp.sum(s) / ws
    elif form.min_nats is not None:
        ks = np.flatnonzero(form.min_nats > 0)
        cons.append(A[ks] >= form.min_nats[ks])
    if form.kind in ("sum", "weighted"):
        return form.uav_w @ (A - form.avg_const) / ws - soft
    if form.kind == "max-min":
        return cp.min(cp.multiply(1.0 / form.uav_w, A))
    return form.uav_w @ cp.log(A) / ws


def fpp_problem(desc: FppStep) -> CvxpyProgram:
    """The FPP-SCA step (seed eq. 22) as a ``cvxpy.Problem``: minimise sum(slack) / dmin2.

    Parameters
    ----------
    desc : FppStep
        From :func:`tpc.conic.subproblem.describe_fpp_step`.

    Returns
    -------
    CvxpyProgram
    """
    t0 = time.perf_counter()
    scaled, sep = desc.scaled, desc.separation
    X = [cp.Variable((scaled.K, scaled.M), name=f"x{c}") for c in range(3)]
    cons = _motion_constraints(scaled, X)
    slack = cp.Variable(desc.layout.slack.shape, name="slack", nonneg=True)
    built = _built_separation(sep, X)
    if built is not None:  # one slack per row built
        cons.append(built >= sep.dmin2 - slack)
    # Normalise by d_min^2 so the objective is O(1) per violated pair and slot.
    problem = cp.Problem(cp.Minimize(cp.sum(slack) / sep.dmin2), cons)
    return CvxpyProgram(problem, X, slack, time.perf_counter() - t0)


def solve_attempt(desc: Description, opts: AttemptOptions) -> Attempt:
    """One attempt on a description through CVXPY (the problem is built once and cached on it).

    Parameters
    ----------
    desc : RateStep or FppStep
    opts : AttemptOptions
        The solver ("clarabel" or "scs"), tolerance and iteration cap of the attempt
        (:func:`tpc.conic.step_solver.attempt_options`).

    Returns
    -------
    Attempt
        In solver units; ``objective`` in the description's sense.
    """
    if getattr(desc, "linearised_others", False):
        raise ValueError("linearised_others: the CVXPY backend has no linearised group step; "
                         "use backend = \"clarabel\" or parallel_group_step = \"surrogate\"")
    build_s = 0.0
    prog = desc.cache.get("cvxpy")
    if prog is None:
        prog = (rate_problem if desc.kind == "rate" else fpp_problem)(desc)
        desc.cache["cvxpy"] = prog
        build_s = prog.build_time_s
    problem = prog.problem
    try:
        with warnings.catch_warnings():  # "may be inaccurate": the status is recorded instead
            warnings.simplefilter("ignore", UserWarning)
            if opts.solver == "scs":
                problem.solve(solver=cp.SCS, eps_abs=opts.tol, eps_rel=opts.tol, max_iters=opts.max_iter)
            else:
                problem.solve(solver=cp.CLARABEL, tol_gap_abs=opts.tol, tol_gap_rel=opts.tol, tol_feas=opts.tol,
                              max_iter=opts.max_iter, equilibrate_enable=opts.equilibrate,
                              iterative_refinement_enable=opts.refine,
                              max_step_fraction=opts.step_fraction,
                              direct_solve_method=CLARABEL_LINEAR_SOLVER)
        status, detail = str(problem.status), ""
    except cp.error.SolverError as exc:  # the solver raised, or returned no usable status
        status, detail = "solver_error", (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    stats = problem.solver_stats
    solve_s = float(getattr(stats, "solve_time", None) or 0.0) if stats is not None else 0.0
    iters = getattr(stats, "num_iters", None) if stats is not None else None
    comp = float(getattr(problem, "compilation_time", None) or 0.0) + build_s
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or problem.value is None or prog.second.value is None:
        return Attempt(status, solve_time_s=solve_s, iterations=iters, compile_time_s=comp, detail=detail)
    x = np.stack([prog.X[c].value for c in range(3)])
    second = np.asarray(prog.second.value)
    if desc.kind == "rate":
        return Attempt(status, x, a=second, objective=float(problem.value), solve_time_s=solve_s, iterations=iters,
                       compile_time_s=comp, detail=detail)
    return Attempt(status, x, slack=second, objective=float(problem.value), solve_time_s=solve_s, iterations=iters,
                   compile_time_s=comp, detail=detail)
