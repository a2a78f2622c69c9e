"""The SCA and FPP-SCA subproblems of :mod:`tpc.convex` assembled directly as Clarabel cone
programs, with no modelling layer: ``min q'x  s.t.  A x + s = b,  s in K``.

Same mathematics, same scaling and the same margins as the CVXPY builders in :mod:`tpc.convex`
(which stay as the readable reference; a test checks that both give the same optimum). Every
block of A is built with vectorised NumPy index arithmetic, so the Python cost per iteration is a
few milliseconds, against ~70-100 ms of CVXPY compilation at seed-k4 size.

Variable layout, each block in (k, n) row-major order (index k*M + n):
    x, y, z (K M each) | a (K M) | w (K M) | v (K (K-1) M, order (k, j != k, n)) | t (K M)
FPP-SCA: x, y, z | slack (P M) for the P = K (K-1) / 2 pairs.
"""

from __future__ import annotations

import time

import clarabel
import numpy as np
import scipy.sparse as sp

from tpc.convex import interference_scaling
from tpc.interrupt import native_call

#: Clarabel's raw statuses in CVXPY's names, so :data:`tpc.convex.STATUS_POLICY` applies to both.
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


class _Rows:
    """Accumulates constraint rows of one cone family as COO triplets plus b."""

    def __init__(self):
        self.r: list[np.ndarray] = []
        self.c: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.n = 0

    def add(self, n_rows: int, b: np.ndarray, entries: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> int:
        """Append n_rows rows; entries are (local row, column, value) arrays. Returns first row."""
        first = self.n
        for lr, col, val in entries:
            lr, col, val = np.broadcast_arrays(np.asarray(lr), np.asarray(col), np.asarray(val, dtype=float))
            self.r.append(first + lr.ravel())
            self.c.append(col.ravel())
            self.v.append(val.ravel())
        self.b.append(np.broadcast_to(np.asarray(b, dtype=float), (n_rows,)).ravel())
        self.n += n_rows
        return first


def _motion_rows(s, M, K, col_x, nonneg: _Rows, soc3: _Rows):
    """Altitude (1), vertical speed (2b) into ``nonneg``; level speed (2a) cones into ``soc3``
    (3 rows per cone, in cone order). ``s`` is tpc.convex._Scaled; col_x[c] is the (K, M) array of
    column indices of coordinate c."""
    kk = np.arange(K)
    # altitude: -z + s = -z_lo ; z + s = z_hi
    zc = col_x[2].ravel()
    n = zc.size
    nonneg.add(n, -s.z_lo, [(np.arange(n), zc, -1.0)])
    nonneg.add(n, s.z_hi, [(np.arange(n), zc, 1.0)])
    # anchored sequences: seq slot 0 = left anchor, 1..M free, M+1 = right anchor (if any)
    T = M + (1 if s.right is not None else 0)
    t = np.arange(1, T + 1)  # transitions
    # const part and variable part of diff[c][k, t] = X[c][k, t] - X[c][k, t-1]
    consts, ents = [], []
    for c in range(3):
        const = np.zeros((K, T))
        const[:, 0] -= s.left[c]  # seq slot 0 is the left anchor
        if s.right is not None:
            const[:, -1] += s.right[c]  # seq slot M+1
        # variable entries: +1 on free slot t (seq t, t <= M), -1 on free slot t-1 (seq t-1 >= 1)
        plus_t = t[t <= M]
        minus_t = t[t - 1 >= 1]
        ent = []
        for k in kk:
            ent.append((k, plus_t - 1, col_x[c][k, plus_t - 1], 1.0))
            ent.append((k, minus_t - 1, col_x[c][k, minus_t - 2], -1.0))
        consts.append(const)
        ents.append(ent)
    # vertical: dz <= up  ->  dz + s = up ; -dz <= down -> -dz + s = down
    for sign, bound in ((1.0, s.step_up), (-1.0, s.step_down)):
        rows = (np.arange(K)[:, None] * T + np.arange(T)[None, :])  # local row of (k, t)
        b = (np.tile(bound, (K, 1)) - sign * consts[2]).ravel()
        entries = [(rows[k, tt], col, sign * v) for k, tt, col, v in ents[2]]
        nonneg.add(K * T, b, entries)
    # level: cone (b_t, dx, dy): s0 = b_t; s1 = dx = const + coeffs x -> A = -coeffs, b = const
    cone = np.arange(K)[:, None] * T + np.arange(T)[None, :]  # cone index of (k, t)
    b = np.zeros((K * T, 3))
    b[:, 0] = np.tile(s.step_level, K)
    b[:, 1] = consts[0].ravel()
    b[:, 2] = consts[1].ravel()
    entries = []
    for c, off in ((0, 1), (1, 2)):
        for k, tt, col, v in ents[c]:
            entries.append((3 * cone[k, tt] + off, col, -v))
    soc3.add(3 * K * T, b.ravel(), entries)


def _separation_rows(s, M, K, col_x, x_bar, nonneg: _Rows, slack_cols=None):
    """Linearised separation (eq. 17): coeffs . x - ||db||^2 >= dmin2 (- slack)."""
    j, k = s.pairs  # the block's pairs (tpc.convex.Block.pairs; all by default)
    P = j.size
    if P == 0:
        return
    db = x_bar[:, k, :] - x_bar[:, j, :]  # [3, P, M]
    rows = np.arange(P)[:, None] * M + np.arange(M)[None, :]  # [P, M]
    entries = []
    for c in range(3):
        entries.append((rows, col_x[c][k, :], -2.0 * db[c]))
        entries.append((rows, col_x[c][j, :], 2.0 * db[c]))
    if slack_cols is not None:
        entries.append((rows, slack_cols, -1.0))  # coeffs.x + slack - ... >= 0 -> A = -coeffs, -1
    b = -(np.einsum("cpm,cpm->pm", db, db) + s.dmin2)
    nonneg.add(P * M, b.ravel(), entries)


def _solve(P, q, A, b, cones, settings, attempt: str):
    st = clarabel.DefaultSettings()
    st.verbose = False
    if attempt == "clarabel-relaxed":
        tol = min(1e-4, settings.solver_tol * 100)
        st.max_iter = 4 * settings.solver_max_iter
    else:
        tol = settings.solver_tol
        st.max_iter = settings.solver_max_iter
    st.tol_gap_abs = tol
    st.tol_gap_rel = tol
    st.tol_feas = tol
    with native_call() as stop:  # Ctrl-C / SIGTERM stop the solve after one IPM iteration
        solver = clarabel.DefaultSolver(P, q, A, b, cones, st)
        if stop is not None:
            solver.set_termination_callback(stop)
        sol = solver.solve()
    return sol


def _assemble(parts: list[tuple[str, _Rows]], n_var: int):
    """Stack the row families in cone order; returns (A csc, b, cones)."""
    r, c, v, b, cones = [], [], [], [], []
    base = 0
    for kind, rows in parts:
        if rows.n == 0:
            continue
        r += [x + base for x in rows.r]
        c += rows.c
        v += rows.v
        b += rows.b
        if kind == "zero":
            cones.append(clarabel.ZeroConeT(rows.n))
        elif kind == "nonneg":
            cones.append(clarabel.NonnegativeConeT(rows.n))
        elif kind.startswith("soc"):
            dim = int(kind[3:])
            cones += [clarabel.SecondOrderConeT(dim)] * (rows.n // dim)
        elif kind == "exp":
            cones += [clarabel.ExponentialConeT()] * (rows.n // 3)
        base += rows.n
    A = sp.csc_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=(base, n_var))
    return A, np.concatenate(b), cones


def rate_step(s, block, x_bar, a_bar, w, settings, fix_power_a=None, fix_trajectory=False, attempt="clarabel"):
    """Direct-Clarabel twin of :func:`tpc.convex.solve_rate_step` on scaled data.

    s: tpc.convex._Scaled; x_bar [3, K, M] scaled; a_bar [K, M]; w [M]. Returns (status, x [3,K,M]
    scaled or None, a [K,M] or None, objective (scaled, maximisation sense, before constants),
    solve_time_s, iterations, build_time_s)."""
    t0 = time.perf_counter()
    K, M = s.K, s.M
    KM = K * M
    idx = np.arange(KM).reshape(K, M)
    col_x = [idx + c * KM for c in range(3)]
    col_a = idx + 3 * KM
    col_w = idx + 4 * KM
    nV = K * (K - 1) * M
    col_v = (np.arange(nV) + 5 * KM).reshape(K, K - 1, M) if K > 1 else None
    col_t = idx + 5 * KM + nV
    n_var = 6 * KM + nV

    zero, nonneg, soc3, soc5, expc = _Rows(), _Rows(), _Rows(), _Rows(), _Rows()
    if fix_trajectory:
        for c in range(3):
            zero.add(KM, x_bar[c].ravel(), [(np.arange(KM), col_x[c].ravel(), 1.0)])
    else:
        _motion_rows(s, M, K, col_x, nonneg, soc3)
        if K > 1:
            _separation_rows(s, M, K, col_x, x_bar, nonneg)
    inter = interference_scaling(s, x_bar, a_bar, fix_power=fix_power_a is not None)
    if fix_power_a is not None:
        zero.add(KM, fix_power_a.ravel(), [(np.arange(KM), col_a.ravel(), 1.0)])
    else:
        free_a = col_a[~inter.silent]  # 0 <= a <= 1; a silent link's a = 0 (interference_scaling)
        nonneg.add(free_a.size, 0.0, [(np.arange(free_a.size), free_a, -1.0)])
        nonneg.add(free_a.size, 1.0, [(np.arange(free_a.size), free_a, 1.0)])
        n_silent = int(inter.silent.sum())
        if n_silent:
            zero.add(n_silent, 0.0, [(np.arange(n_silent), col_a[inter.silent], 1.0)])

    # W epigraph: (W+1, 2dx, 2dy, 2dz, W-1) in SOC5, cone index k*M+n
    cone = idx.ravel()
    b5 = np.zeros((KM, 5))
    b5[:, 0] = 1.0
    b5[:, 4] = -1.0
    ent5 = [(5 * cone + 0, col_w.ravel(), -1.0), (5 * cone + 4, col_w.ravel(), -1.0)]
    for c in range(3):
        b5[:, 1 + c] = -2.0 * x_bar[c].ravel()
        ent5.append((5 * cone + 1 + c, col_x[c].ravel(), -2.0))
    soc5.add(5 * KM, b5.ravel(), ent5)

    bs = s.bs
    g = x_bar[:, :, None, :] - bs.T[:, None, :, None]  # [3, j, k, M]
    d_bar = np.einsum("cjkm,cjkm->jkm", g, g)  # [j, k, M]
    off = ~np.eye(K, dtype=bool)
    i_bar = s.gamma * np.sum(np.where(off[:, :, None], a_bar[:, None, :] ** 2 / d_bar, 0.0), axis=0)  # [k, M]
    c1 = 2.0 * s.gamma * a_bar[:, None, :] / d_bar
    c2 = s.gamma * a_bar[:, None, :] ** 2 / d_bar**2
    gx = np.einsum("cjkm,cjm->jkm", g, x_bar)  # g . x_bar_j  [j, k, M]

    # V: rotated cones (V + l, 2 sqrt(s_k) a_j, V - l), l = d_bar - 2 g.x_bar + 2 g.x, cone order
    # (k, j != k, n), V here being V_hat = s_k V (s = 1 unless interference_scaling rewrote the
    # step); a silent transmitter's cones are replaced by the rows l >= 0.
    if K > 1:
        jj = np.array([[j for j in range(K) if j != k] for k in range(K)])  # [K, K-1]
        kk = np.repeat(np.arange(K)[:, None], K - 1, axis=1)
        lconst = (d_bar - 2.0 * gx)[jj, kk, :]  # [K, K-1, M]
        gl = [g[c][jj, kk, :] for c in range(3)]  # [K, K-1, M] each
        keep = ~inter.silent[jj, :]  # [K, K-1, M]
        nk = int(keep.sum())
        cone_v = np.arange(nk)  # kept cones, in (k, j, n) order
        root = np.broadcast_to(np.sqrt(inter.scale)[:, None, :], keep.shape)
        b3 = np.stack([lconst[keep], np.zeros(nk), -lconst[keep]], axis=-1)  # [nk, 3]
        ent3 = [(3 * cone_v + 0, col_v[keep], -1.0), (3 * cone_v + 2, col_v[keep], -1.0),
                (3 * cone_v + 1, col_a[jj, :][keep], -2.0 * root[keep])]
        for c in range(3):
            ent3.append((3 * cone_v + 0, col_x[c][jj, :][keep], -2.0 * gl[c][keep]))
            ent3.append((3 * cone_v + 2, col_x[c][jj, :][keep], 2.0 * gl[c][keep]))
        soc3.add(3 * nk, b3.ravel(), ent3)
        drop = ~keep
        n_drop = int(drop.sum())
        if n_drop:  # l >= 0 (-2 g.x + s = lconst) and V = 0
            rows = np.arange(n_drop)
            nonneg.add(n_drop, lconst[drop], [(rows, col_x[c][jj, :][drop], -2.0 * gl[c][drop]) for c in range(3)])
            zero.add(n_drop, 0.0, [(rows, col_v[drop], 1.0)])

    # exp cones (t - ln u_bar, 1, u / u_bar) with u = 1 + sum_j [c1 a_j - c2 W_j - 2 c2 g.x_j
    # + 2 c2 g.x_bar_j - c2 d_bar], i.e. t <= ln u. u_bar = 1 + gamma sum_j a_bar_j^2 / d_bar_jk is
    # u at the expansion point (1 + SNR-like, up to ~1e3), so the cone sees u / u_bar ~ 1: the same
    # feasible set, better conditioned (Clarabel's equilibration scales a whole exp cone by one
    # factor, so it cannot do this per entry); about 20% fewer interior-point iterations.
    cone_e = idx  # [k, n] -> k*M+n
    u_bar = 1.0 + s.gamma * np.sum(a_bar[:, None, :] ** 2 / d_bar, axis=0)  # [k, M]
    inv = (1.0 / u_bar)[None, :, :]  # [1, k, M]
    be = np.zeros((K, M, 3))
    be[:, :, 0] = -np.log(u_bar)
    be[:, :, 1] = 1.0
    be[:, :, 2] = (1.0 + np.sum(2.0 * c2 * gx - c2 * d_bar, axis=0)) / u_bar  # [k, M]
    ente = [(3 * cone_e + 0, col_t, -1.0)]
    # for each (j, k, n): entries on row 3*cone_e[k, n] + 2
    rows_u = np.broadcast_to((3 * cone_e + 2)[None, :, :], (K, K, M))  # [j, k, M]
    ente.append((rows_u, np.broadcast_to(col_a[:, None, :], (K, K, M)), -c1 * inv))
    ente.append((rows_u, np.broadcast_to(col_w[:, None, :], (K, K, M)), c2 * inv))
    for c in range(3):
        ente.append((rows_u, np.broadcast_to(col_x[c][:, None, :], (K, K, M)), 2.0 * c2 * g[c] * inv))
    expc.add(3 * KM, be.ravel(), ente)

    norm = 1.0 / (K * float(np.sum(w)))
    qv = np.zeros(n_var)
    qv[col_t.ravel()] = -norm * np.tile(w, K)
    if K > 1:
        coef = s.gamma / (1.0 + i_bar) / inter.scale  # [k, M]
        qv[col_v.ravel()] = (norm * np.broadcast_to((w[None, :] * coef)[:, None, :], (K, K - 1, M))).ravel()
    A, b, cones = _assemble([("zero", zero), ("nonneg", nonneg), ("soc3", soc3), ("soc5", soc5), ("exp", expc)], n_var)
    P = sp.csc_matrix((n_var, n_var))
    build = time.perf_counter() - t0
    sol = _solve(P, qv, A, b, cones, settings, attempt)
    status = STATUS_NAMES.get(str(sol.status), "solver_error")
    x = np.asarray(sol.x)
    if status not in ("optimal", "optimal_inaccurate") or x.size != n_var or not np.all(np.isfinite(x)):
        return status, None, None, None, float(sol.solve_time), int(sol.iterations), build
    xs = np.stack([x[col_x[c]] for c in range(3)])
    a = x[col_a]
    const = float(np.sum(w[None, :] * (-np.log1p(i_bar) + i_bar / (1.0 + i_bar))))
    objective = -float(sol.obj_val) / norm + const  # sum_n w_n sum_k R_tilde, nats
    return status, xs, a, objective, float(sol.solve_time), int(sol.iterations), build


def fpp_step(s, x_bar, settings, attempt="clarabel"):
    """Direct-Clarabel twin of :func:`tpc.convex.solve_fpp_step` (scaled). Returns (status, x or
    None, slack [P, M] or None, objective (slack sum / dmin2), solve_time_s, iterations, build_s)."""
    t0 = time.perf_counter()
    K, M = s.K, s.M
    KM = K * M
    idx = np.arange(KM).reshape(K, M)
    col_x = [idx + c * KM for c in range(3)]
    P_ = s.pairs[0].size
    col_s = (np.arange(P_ * M) + 3 * KM).reshape(P_, M)
    n_var = 3 * KM + P_ * M
    nonneg, soc3 = _Rows(), _Rows()
    _motion_rows(s, M, K, col_x, nonneg, soc3)
    _separation_rows(s, M, K, col_x, x_bar, nonneg, slack_cols=col_s)
    nonneg.add(P_ * M, 0.0, [(np.arange(P_ * M), col_s.ravel(), -1.0)])
    A, b, cones = _assemble([("nonneg", nonneg), ("soc3", soc3)], n_var)
    qv = np.zeros(n_var)
    qv[col_s.ravel()] = 1.0 / s.dmin2
    build = time.perf_counter() - t0
    sol = _solve(sp.csc_matrix((n_var, n_var)), qv, A, b, cones, settings, attempt)
    status = STATUS_NAMES.get(str(sol.status), "solver_error")
    x = np.asarray(sol.x)
    if status not in ("optimal", "optimal_inaccurate") or x.size != n_var or not np.all(np.isfinite(x)):
        return status, None, None, None, float(sol.solve_time), int(sol.iterations), build
    xs = np.stack([x[col_x[c]] for c in range(3)])
    return status, xs, np.maximum(x[col_s], 0.0), float(sol.obj_val), float(sol.solve_time), int(sol.iterations), build
