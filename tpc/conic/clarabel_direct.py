"""The direct Clarabel backend: lays a subproblem description of :mod:`tpc.conic.subproblem` out as a
cone program ``min c'x  s.t.  A x + slk = b,  slk in K`` and solves it, with no modelling layer.

Every block of A is built with vectorised NumPy index arithmetic from the description's
coefficients, so the Python cost per step is a few milliseconds, against ~70-100 ms of CVXPY
compilation at seed-k4 size. The CVXPY backend (:mod:`tpc.conic.cvxpy_backend`) poses the same description
as a readable ``cvxpy.Problem``; ``tests/test_subproblems.py`` checks that both agree.

Cone order: zero | nonnegative | SOC3 (level speed, then interference) | SOC5 (epigraph of
||x - x_bar||^2) | exponential (rate terms). Columns: the description's :class:`~tpc.conic.subproblem.Layout`.
The standard form itself and its transforms (restrict, eliminate, linearise) are
:mod:`tpc.conic.standard_form`.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import time

import clarabel
import numpy as np
import scipy.sparse as sp

from tpc.core.interrupt import native_call
from tpc.conic.standard_form import ConeProgram, Rows, assemble, eliminate, linearise, restrict
from tpc.conic.attempt import CLARABEL_LINEAR_SOLVER, Attempt, AttemptOptions
from tpc.conic.scaling import Scaled
from tpc.conic.subproblem import Description, FppStep, RateStep, Separation

#: Clarabel's raw statuses in CVXPY's names, so :data:`tpc.conic.step_solver.STATUS_POLICY` applies to both.
STATUS_NAMES = {
    "Solved": "optimal",
    "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
    "NumericalError": "solver_error",
    "InsufficientProgress": "solver_error",
    "Unsolved": "solver_error",
}


def _motion_rows(scaled: Scaled, col_x, nonneg: Rows, soc3: Rows, uavs: np.ndarray | None = None) -> None:
    """Altitude (1), vertical speed (2b) into ``nonneg``; level speed (2a) cones into ``soc3``
    (3 rows per cone, in cone order). col_x[c] is the [K, M] array of column indices of
    coordinate c. ``uavs``: only these UAVs' rows (a group step: the others' rows hold no
    variable and :func:`restrict` would drop them), in their order. (Clarabel's slack is written
    ``slk`` in the comments.)"""
    M = scaled.M
    if uavs is not None:
        col_x = tuple(col_x[c][uavs] for c in range(3))
    left = scaled.left if uavs is None else scaled.left[:, uavs]
    right = scaled.right if uavs is None or scaled.right is None else scaled.right[:, uavs]
    K = col_x[0].shape[0]
    kk = np.arange(K)
    # altitude: -z + slk = -z_lo ; z + slk = z_hi
    zc = col_x[2].ravel()
    n = zc.size
    nonneg.add(n, -scaled.z_lo, [(np.arange(n), zc, -1.0)])
    nonneg.add(n, scaled.z_hi, [(np.arange(n), zc, 1.0)])
    # anchored sequences: seq slot 0 = left anchor, 1..M free, M+1 = right anchor (if any)
    T = M + (1 if right is not None else 0)
    t = np.arange(1, T + 1)  # transitions
    # const part and variable part of diff[c][k, t] = X[c][k, t] - X[c][k, t-1]
    consts, ents = [], []
    for c in range(3):
        const = np.zeros((K, T))
        const[:, 0] -= left[c]  # seq slot 0 is the left anchor
        if right is not None:
            const[:, -1] += right[c]  # seq slot M+1
        # variable entries: +1 on free slot t (seq t, t <= M), -1 on free slot t-1 (seq t-1 >= 1)
        plus_t = t[t <= M]
        minus_t = t[t - 1 >= 1]
        ent = []
        for k in kk:
            ent.append((k, plus_t - 1, col_x[c][k, plus_t - 1], 1.0))
            ent.append((k, minus_t - 1, col_x[c][k, minus_t - 2], -1.0))
        consts.append(const)
        ents.append(ent)
    # vertical: dz <= up  ->  dz + slk = up ; -dz <= down -> -dz + slk = down
    for sign, bound in ((1.0, scaled.step_up), (-1.0, scaled.step_down)):
        rows = (np.arange(K)[:, None] * T + np.arange(T)[None, :])  # local row of (k, t)
        b = (np.tile(bound, (K, 1)) - sign * consts[2]).ravel()
        entries = [(rows[k, tt], col, sign * v) for k, tt, col, v in ents[2]]
        nonneg.add(K * T, b, entries)
    # level: cone (b_t, dx, dy): slk0 = b_t; slk1 = dx = const + coeffs x -> A = -coeffs, b = const
    cone = np.arange(K)[:, None] * T + np.arange(T)[None, :]  # cone index of (k, t)
    b = np.zeros((K * T, 3))
    b[:, 0] = np.tile(scaled.step_level, K)
    b[:, 1] = consts[0].ravel()
    b[:, 2] = consts[1].ravel()
    entries = []
    for c, off in ((0, 1), (1, 2)):
        for k, tt, col, v in ents[c]:
            entries.append((3 * cone[k, tt] + off, col, -v))
    soc3.add(3 * K * T, b.ravel(), entries)


def _separation_rows(sep: Separation, col_x, nonneg: Rows, slack_cols=None) -> None:
    """Linearised separation (eq. 17) over the description's pairs:
    coeffs . x - ||db||^2 >= dmin2 (- slack)."""
    P = sep.j.size
    if P == 0:
        return
    j, k, db = sep.j, sep.k, sep.db  # [P], [P], [3, P, M]
    b = -(sep.sq + sep.dmin2)
    # the rows built, in (pair, slot) order: every row, or a working set's
    pp, mm = np.nonzero(np.ones(sep.sq.shape, dtype=bool) if sep.rows is None else sep.rows)
    rows = np.arange(pp.size)
    entries = []
    for c in range(3):
        entries.append((rows, col_x[c][k[pp], mm], -2.0 * db[c][pp, mm]))
        entries.append((rows, col_x[c][j[pp], mm], 2.0 * db[c][pp, mm]))
    if slack_cols is not None:  # one slack column per row built: [P, M], or [n] in row order
        entries.append((rows, slack_cols[pp, mm] if slack_cols.ndim == 2 else slack_cols, -1.0))
    if pp.size:
        nonneg.add(pp.size, b[pp, mm], entries)


def rate_program(desc: RateStep) -> ConeProgram:
    """Lay the rate step (problem 18) out for Clarabel.

    Parameters
    ----------
    desc : RateStep
        From :func:`tpc.conic.subproblem.describe_rate_step`.

    Returns
    -------
    ConeProgram
        Columns as ``desc.layout``; the optimal value is minus the description's maximised one.
    """
    t0 = time.perf_counter()
    scaled, layout = desc.scaled, desc.layout
    K, M = scaled.K, scaled.M
    KM = K * M
    idx = np.arange(KM).reshape(K, M)
    col_x, col_a, col_w, col_v, col_t = layout.x, layout.a, layout.w, layout.v, layout.t
    x_bar = desc.x_bar
    # a group step builds only its moving UAVs' own rows (motion, amplitude bounds, W cones): the
    # held UAVs' would hold no variable, and restrict() would drop them
    uav = None if desc.moving_uavs is None else np.flatnonzero(desc.moving_uavs)
    own = np.ones(K, dtype=bool) if desc.moving_uavs is None else desc.moving_uavs

    zero, nonneg, soc3, soc5, expc = Rows(), Rows(), Rows(), Rows(), Rows()
    if desc.fix_trajectory:
        for c in range(3):
            zero.add(KM, x_bar[c].ravel(), [(np.arange(KM), col_x[c].ravel(), 1.0)])
    else:
        _motion_rows(scaled, col_x, nonneg, soc3, uavs=uav)
        if desc.separation is not None:
            _separation_rows(desc.separation, col_x, nonneg)
    if desc.fix_a is not None:
        zero.add(KM, desc.fix_a.ravel(), [(np.arange(KM), col_a.ravel(), 1.0)])
    else:
        free_a = col_a[~desc.silent & own[:, None]]  # 0 <= a <= 1; a silent link's a = 0 (interference_scaling)
        nonneg.add(free_a.size, 0.0, [(np.arange(free_a.size), free_a, -1.0)])
        nonneg.add(free_a.size, 1.0, [(np.arange(free_a.size), free_a, 1.0)])
        silent = desc.silent if desc.moving_uavs is None else np.zeros_like(desc.silent)  # a group holds them (_held)
        n_silent = int(silent.sum())
        if n_silent:
            zero.add(n_silent, 0.0, [(np.arange(n_silent), col_a[silent], 1.0)])

    # W epigraph: (W+1, 2dx, 2dy, 2dz, W-1) in SOC5, cone index k*M+n (a group: its UAVs' only)
    sel = idx if uav is None else idx[uav]
    n_w = sel.size
    cone = np.arange(n_w)
    w_rhs = np.zeros((n_w, 5))
    w_rhs[:, 0] = 1.0
    w_rhs[:, 4] = -1.0
    w_entries = [(5 * cone + 0, col_w.ravel()[sel.ravel()], -1.0), (5 * cone + 4, col_w.ravel()[sel.ravel()], -1.0)]
    for c in range(3):
        w_rhs[:, 1 + c] = -2.0 * x_bar[c].ravel()[sel.ravel()]
        w_entries.append((5 * cone + 1 + c, col_x[c].ravel()[sel.ravel()], -2.0))
    soc5.add(5 * n_w, w_rhs.ravel(), w_entries)

    # V: rotated cones (V_hat + l, 2 root a_j, V_hat - l), l = lconst + 2 gl.x, cone order
    # (k, j != k, n); a silent transmitter's cones are replaced by the rows l >= 0 and V_hat = 0.
    inter = desc.interference
    if inter is not None:
        jj, gl = inter.jj, inter.gl
        # a group step: a held transmitter's terms are constants, which restrict() would drop
        tx = np.ones(jj.shape + (1,), dtype=bool) if desc.moving_uavs is None else desc.moving_uavs[jj][:, :, None]
        keep = inter.keep & tx
        nk = int(keep.sum())
        cone_v = np.arange(nk)  # kept cones, in (k, j, n) order
        v_rhs = np.stack([inter.lconst[keep], np.zeros(nk), -inter.lconst[keep]], axis=-1)  # [nk, 3]
        v_entries = [(3 * cone_v + 0, col_v[keep], -1.0), (3 * cone_v + 2, col_v[keep], -1.0),
                (3 * cone_v + 1, col_a[jj, :][keep], -2.0 * inter.root[keep])]
        for c in range(3):
            v_entries.append((3 * cone_v + 0, col_x[c][jj, :][keep], -2.0 * gl[c][keep]))
            v_entries.append((3 * cone_v + 2, col_x[c][jj, :][keep], 2.0 * gl[c][keep]))
        soc3.add(3 * nk, v_rhs.ravel(), v_entries)
        drop = ~inter.keep & tx
        n_drop = int(drop.sum()) if inter.ell_floor else 0  # a group step: no rows (V_hat held at 0)
        if n_drop:  # l >= 0 (-2 g.x + slk = lconst) and V = 0
            rows = np.arange(n_drop)
            nonneg.add(n_drop, inter.lconst[drop],
                       [(rows, col_x[c][jj, :][drop], -2.0 * gl[c][drop]) for c in range(3)])
            zero.add(n_drop, 0.0, [(rows, col_v[drop], 1.0)])

    # exp cones (t - ln u_bar, 1, u / u_bar): t <= ln u (RateCones)
    rates = desc.rates
    cone_e = idx  # [k, n] -> k*M+n
    exp_rhs = np.zeros((K, M, 3))
    exp_rhs[:, :, 0] = -rates.log_u_bar
    exp_rhs[:, :, 1] = 1.0
    exp_rhs[:, :, 2] = rates.u0
    exp_entries = [(3 * cone_e + 0, col_t, -1.0)]
    # for each (j, k, n): entries on row 3*cone_e[k, n] + 2; in a group step only the moving
    # transmitters j (``senders``): a held one's terms at its held values (W = 0) are constants,
    # folded into b here rather than built and then removed by restrict()
    senders = np.arange(K)
    z_bar = None if desc.moving_uavs is None else _expansion_vector(desc)  # a group step's held values
    if desc.moving_uavs is not None:
        senders = np.flatnonzero(desc.moving_uavs)
        out = np.flatnonzero(~desc.moving_uavs)
        exp_rhs[:, :, 2] += np.sum(rates.ca[out] * z_bar[col_a[out]][:, None, :]
                                   - sum(rates.cx[c][out] * z_bar[col_x[c][out]][:, None, :] for c in range(3)),
                                   axis=0)
    G = senders.size
    rows_u = np.broadcast_to((3 * cone_e + 2)[None, :, :], (G, K, M))  # [j, k, M]
    exp_entries.append((rows_u, np.broadcast_to(col_a[senders][:, None, :], (G, K, M)), -rates.ca[senders]))
    exp_entries.append((rows_u, np.broadcast_to(col_w[senders][:, None, :], (G, K, M)), rates.cw[senders]))
    for c in range(3):
        exp_entries.append((rows_u, np.broadcast_to(col_x[c][senders][:, None, :], (G, K, M)),
                            rates.cx[c][senders]))
    expc.add(3 * KM, exp_rhs.ravel(), exp_entries)

    w, norm = desc.weights, desc.norm
    cost = np.zeros(layout.n_var)
    if desc.objective is None:
        cost[col_t.ravel()] = -norm * np.tile(w, K)
        if inter is not None:
            cost[col_v.ravel()] = (norm * np.broadcast_to((w[None, :] * inter.coef)[:, None, :], (K, K - 1, M))).ravel()
    else:
        _objective_rows(desc, nonneg, expc, cost)
    tangents = Rows()
    if desc.linearised_others:  # the rate cones of the BSs whose UAV is held: their tangent half-spaces
        other = ~desc.moving_uavs  # [K] BS k's own UAV held
        lin = np.zeros(expc.n // 3, dtype=bool)  # the rate cones come first (an objective's own cones after them)
        lin[:KM] = np.repeat(other, M)
        expc = linearise(expc, lin, z_bar, tangents)
    A, b, cones, dims = assemble([("zero", zero), ("nonneg", nonneg), ("nonneg", tangents), ("soc3", soc3),
                                   ("soc5", soc5), ("exp", expc)], layout.n_var)
    prog = ConeProgram(sp.csc_matrix((layout.n_var, layout.n_var)), cost, A, b, cones, dims, 0.0)
    if desc.moving_uavs is not None:
        prog = restrict(prog, _held(desc), z_bar)
    if desc.linearised_others and desc.objective is None:  # each half-space row's own t sits at its bound: substituted
        prog = eliminate(prog, np.sort(col_t[other].ravel()))
    return dataclasses.replace(prog, build_time_s=time.perf_counter() - t0)


def _objective_rows(desc: RateStep, nonneg: Rows, expc: Rows, cost: np.ndarray) -> None:
    """The rows and cost of an :class:`~tpc.conic.subproblem.ObjectiveForm` (model §10) over the surrogate
    average rates A_k = avg_t . t_k - avg_v . sum_j V_hat_kj + avg_const_k: max-min rows
    A_k - w_k tau >= 0 (``slk = b - A x``), proportional exponential cones (s_k, 1, A_k),
    minimum-rate rows A_k >= r_k (a penalty's: A_k + s_k >= r_k and s_k >= 0), and the cost
    (minimised: minus the maximised objective)."""
    form, layout = desc.objective, desc.layout
    K, M = form.avg_t.shape
    ws = float(np.sum(form.uav_w))
    k_rows = np.arange(K)

    def avg_entries(rows: np.ndarray, ks: np.ndarray) -> list:  # -(A_k - avg_const_k) of UAV ks[i] on rows[i]
        ents = [(rows[:, None], layout.t[ks], -form.avg_t[ks])]
        if layout.v is not None:
            ents.append((rows[:, None, None], layout.v[ks],
                         np.broadcast_to(form.avg_v[ks][:, None, :], layout.v[ks].shape)))
        return ents

    if form.kind in ("sum", "weighted"):
        c = form.uav_w[:, None] / ws
        cost[layout.t] = -c * form.avg_t
        if layout.v is not None:
            cost[layout.v] = np.broadcast_to((c * form.avg_v)[:, None, :], layout.v.shape)
    elif form.kind == "max-min":  # A_k - w_k tau >= 0
        tau = layout.extra[0]
        nonneg.add(K, form.avg_const, avg_entries(k_rows, k_rows) + [(k_rows, tau, form.uav_w)])
        cost[tau] = -1.0
    else:  # proportional: (s_k, 1, A_k) in the exponential cone, i.e. s_k <= ln A_k
        s_cols = layout.extra
        b = np.zeros((K, 3))
        b[:, 1] = 1.0
        b[:, 2] = form.avg_const
        expc.add(3 * K, b.ravel(), [(3 * k_rows, s_cols, -1.0)] + avg_entries(3 * k_rows + 2, k_rows))
        cost[s_cols] = -form.uav_w / ws
    if form.penalty is not None:  # A_k + s_k >= r_k, s_k >= 0; cost + penalty s_k / ws
        s_cols = layout.extra
        ks = np.flatnonzero(form.min_nats > 0)
        rows = np.arange(ks.size)
        nonneg.add(ks.size, form.avg_const[ks] - form.min_nats[ks], avg_entries(rows, ks) + [(rows, s_cols[ks], -1.0)])
        nonneg.add(K, np.zeros(K), [(k_rows, s_cols, -1.0)])
        cost[s_cols] = form.penalty / ws
    elif form.min_nats is not None:
        ks = np.flatnonzero(form.min_nats > 0)
        nonneg.add(ks.size, form.avg_const[ks] - form.min_nats[ks], avg_entries(np.arange(ks.size), ks))


def _expansion_vector(desc: RateStep) -> np.ndarray:
    """The layout's column vector at the expansion point [n_var]: x_bar, the amplitudes (0 for a
    silent link), W = ||x - x_bar||^2 = 0, every V_hat at the value its cone forces (root^2
    a_bar_j^2 / ell_jk(x_bar_j)) and t = ln u_bar, where every rate and interference cone is
    tight."""
    layout, inter = desc.layout, desc.interference
    z = np.zeros(layout.n_var)
    a_bar = desc.a_bar if desc.fix_a is None else desc.fix_a
    for c in range(3):
        z[layout.x[c]] = desc.x_bar[c]
    z[layout.a] = np.where(desc.silent, 0.0, a_bar)
    if inter is not None:
        ell = inter.lconst + 2.0 * sum(inter.gl[c] * desc.x_bar[c][inter.jj, :] for c in range(3))
        z[layout.v] = np.where(inter.keep, inter.root**2 * a_bar[inter.jj, :] ** 2 / np.where(inter.keep, ell, 1.0),
                               0.0)
    z[layout.t] = desc.rates.log_u_bar
    return z


def _held(desc: RateStep) -> np.ndarray:
    """[n_var] bool, the columns a group step holds at their :func:`_expansion_vector` values: the
    positions, amplitudes and W of the UAVs outside the group (W = ||x - x_bar||^2 = 0) and the
    V_hat of their interference terms (at the value the cone then forces, root^2 a_bar_j^2 /
    ell_jk(x_bar_j), 0 for a silent transmitter). A silent link's amplitude and its V_hat (both
    0 at every optimum, :func:`tpc.conic.scaling.interference_scaling`) are held at 0 too, so the
    rows that fixed them go."""
    layout, inter = desc.layout, desc.interference
    out = ~desc.moving_uavs  # [K]
    held = np.zeros(layout.n_var, dtype=bool)
    for c in range(3):
        held[layout.x[c][out]] = True
    held[layout.a[out]] = True
    held[layout.a[desc.silent]] = True
    held[layout.w[out]] = True
    if inter is not None:
        held[layout.v[out[inter.jj]]] = True  # transmitter j of (k, j) outside the group
        held[layout.v[~inter.keep]] = True  # a silent transmitter's V_hat = 0
    return held


def fpp_program(desc: FppStep) -> ConeProgram:
    """Lay the FPP-SCA step (seed eq. 22) out for Clarabel.

    Parameters
    ----------
    desc : FppStep
        From :func:`tpc.conic.subproblem.describe_fpp_step`.

    Returns
    -------
    ConeProgram
        Columns as ``desc.layout``; cost sum(slack) / dmin2.
    """
    t0 = time.perf_counter()
    layout = desc.layout
    n_slack = layout.slack.size
    nonneg, soc3 = Rows(), Rows()
    _motion_rows(desc.scaled, layout.x, nonneg, soc3)
    _separation_rows(desc.separation, layout.x, nonneg, slack_cols=layout.slack)
    nonneg.add(n_slack, 0.0, [(np.arange(n_slack), layout.slack.ravel(), -1.0)])
    A, b, cones, dims = assemble([("nonneg", nonneg), ("soc3", soc3)], layout.n_var)
    cost = np.zeros(layout.n_var)
    cost[layout.slack.ravel()] = 1.0 / desc.scaled.dmin2
    return ConeProgram(sp.csc_matrix((layout.n_var, layout.n_var)), cost, A, b, cones, dims, time.perf_counter() - t0)


def _clarabel_settings(opts: AttemptOptions, presolve: bool = True) -> object:
    """Clarabel's settings for one attempt's tolerance, iteration cap and options."""
    solver_opts = clarabel.DefaultSettings()
    solver_opts.verbose = False
    solver_opts.max_iter = opts.max_iter
    solver_opts.tol_gap_abs = opts.tol
    solver_opts.tol_gap_rel = opts.tol
    solver_opts.tol_feas = opts.tol
    solver_opts.equilibrate_enable = opts.equilibrate
    solver_opts.iterative_refinement_enable = opts.refine
    solver_opts.max_step_fraction = opts.step_fraction
    solver_opts.direct_solve_method = CLARABEL_LINEAR_SOLVER
    solver_opts.presolve_enable = presolve
    return solver_opts


#: The solvers kept for reuse inside a :func:`reuse_scope` (None outside one): pattern -> solver.
_REUSE: contextvars.ContextVar[dict | None] = contextvars.ContextVar("tpc_clarabel_reuse", default=None)


@contextlib.contextmanager
def reuse_scope(enabled: bool = True):
    """Within the scope (``settings.solver_reuse``: one rate SCA loop), a Clarabel attempt whose
    program has the sparsity pattern (A's shape, column pointers and row indices, the cones) and
    equilibration flag of an earlier one in the scope reuses that solver: ``DefaultSolver.update``
    with the new c, A values, b and settings, the symbolic factorisation and the equilibration
    scaling of the first kept (Clarabel does not re-equilibrate on update). Such solvers are built
    with presolve off (an update is refused after presolve). Outside a scope, or not ``enabled``:
    a new solver per attempt, as always."""
    if not enabled:
        yield
        return
    token = _REUSE.set({})
    try:
        yield
    finally:
        _REUSE.reset(token)


def _pattern(prog: ConeProgram, opts: AttemptOptions) -> tuple:
    A = prog.A
    return (A.shape, opts.equilibrate, A.indptr.tobytes(), A.indices.tobytes(), repr(prog.dims))


def _clarabel_solve(prog: ConeProgram, opts: AttemptOptions) -> object:
    """Clarabel on ``prog`` with one attempt's tolerance and iteration cap (inside a
    :func:`reuse_scope`: on a kept solver of the same pattern, when there is one)."""
    kept = _REUSE.get()
    with native_call() as stop:  # Ctrl-C / SIGTERM stop the solve after one IPM iteration
        if kept is None:
            solver = clarabel.DefaultSolver(prog.P, prog.c, prog.A, prog.b, prog.cones, _clarabel_settings(opts))
        else:
            key = _pattern(prog, opts)
            solver = kept.get(key)
            if solver is not None and solver.is_data_update_allowed():
                solver.update(q=prog.c, A=prog.A, b=prog.b, settings=_clarabel_settings(opts, presolve=False))
            else:
                solver = clarabel.DefaultSolver(prog.P, prog.c, prog.A, prog.b, prog.cones,
                                                _clarabel_settings(opts, presolve=False))
                kept[key] = solver
        if stop is not None:
            solver.set_termination_callback(stop)
        elif kept is not None:
            solver.unset_termination_callback()
        return solver.solve()


def program(desc: Description) -> tuple[ConeProgram, float]:
    """The description's standard form, built on first use and cached on it (every solver
    interface reads this one program: Clarabel here, SCS in :mod:`tpc.conic.scs_direct`); the build
    time in seconds when it was built now, else 0."""
    prog = desc.cache.get("clarabel")
    if prog is not None:
        return prog, 0.0
    prog = (rate_program if desc.kind == "rate" else fpp_program)(desc)
    desc.cache["clarabel"] = prog
    return prog, prog.build_time_s


def solve_attempt(desc: Description, opts: AttemptOptions) -> Attempt:
    """One Clarabel attempt on a description (the program is laid out once and cached on it).

    Parameters
    ----------
    desc : RateStep or FppStep
    opts : AttemptOptions
        Tolerance and iteration cap (:func:`tpc.conic.step_solver.attempt_options`); ``opts.solver`` must exp_rhs
        "clarabel".

    Returns
    -------
    Attempt
        In solver units; ``objective`` in the description's sense (rate: maximised value; FPP:
        sum(slack) / dmin2).
    """
    prog, build_s = program(desc)
    sol = _clarabel_solve(prog, opts)
    status = STATUS_NAMES.get(str(sol.status), "solver_error")
    solve_s, iters = float(sol.solve_time), int(sol.iterations)
    x = np.asarray(sol.x)
    layout = desc.layout
    n_cols = layout.n_var if prog.columns is None else prog.columns.size
    if status not in ("optimal", "optimal_inaccurate") or x.size != n_cols or not np.all(np.isfinite(x)):
        return Attempt(status, solve_time_s=solve_s, iterations=iters, compile_time_s=build_s)
    x = prog.full_x(x)
    obj_val = float(sol.obj_val) + prog.offset
    xs = np.stack([x[layout.x[c]] for c in range(3)])
    if desc.kind == "rate":
        return Attempt(status, xs, a=x[layout.a], objective=-obj_val, solve_time_s=solve_s,
                       iterations=iters, compile_time_s=build_s)
    return Attempt(status, xs, slack=np.maximum(x[layout.slack], 0.0), objective=obj_val,
                   solve_time_s=solve_s, iterations=iters, compile_time_s=build_s)
