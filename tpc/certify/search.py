"""The branch and bound of :mod:`tpc.certify`, vectorised over instances (slots or reach sets),
and the dominance rule that moves a UAV to its nearest point to its BS."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.model.channel import gain_bounds
from tpc.certify.boxes import (BATCH, MAX_BOXES, MAX_OPEN, concave_bound, rate_upper_bound,
                               reduce_boxes, slot_value_bits)


@dataclasses.dataclass(frozen=True)
class BnBResult:
    """What :func:`branch_and_bound` returns, per instance i.

    Attributes
    ----------
    upper_bps_hz : numpy.ndarray
        [I] certified upper bound of the instance's maximum.
    lower_bps_hz : numpy.ndarray
        [I] the best value found (attained at ``powers_w`` and ``positions_m``).
    powers_w : numpy.ndarray
        [I, K] the best powers found.
    positions_m : numpy.ndarray
        [I, 3, K] the positions of the best point (the fixed ones for a power problem).
    open_boxes : numpy.ndarray
        [I] boxes still open when the search stopped (0 for every instance: within tolerance).
    boxes : int
        Boxes whose bound was evaluated.
    rounds : int
        Rounds of splitting.
    limited_by : str
        ``tolerance`` (every instance within tolerance), ``time_limit`` or ``box_limit``.
    time_s : float
        Wall time of the search.
    """

    upper_bps_hz: np.ndarray
    lower_bps_hz: np.ndarray
    powers_w: np.ndarray
    positions_m: np.ndarray
    open_boxes: np.ndarray
    boxes: int
    rounds: int
    limited_by: str
    time_s: float


def best_per_instance(inst: np.ndarray, value: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(instances that have a row, index of their best row): ties keep the earliest row."""
    order = np.lexsort((np.arange(inst.size), -value, inst))
    first = np.ones(order.size, dtype=bool)
    first[1:] = inst[order][1:] != inst[order][:-1]
    rows = order[first]
    return inst[rows], rows


def branch_and_bound(xlo: np.ndarray, xhi: np.ndarray, bs_m: np.ndarray, gamma0_per_w: float, p_max_w: float,
                     weights: np.ndarray, *, tol: float = 1e-2, relative: bool = False,
                     disc_center_m: np.ndarray | None = None, disc_radius_m: np.ndarray | None = None,
                     incumbent_value: np.ndarray | None = None, incumbent_p: np.ndarray | None = None,
                     incumbent_x: np.ndarray | None = None, instance_weight: np.ndarray | None = None,
                     time_limit_s: float | None = None, max_boxes: int = MAX_BOXES,
                     batch: int = BATCH, reduce: bool = False, second_order: bool = True,
                     strong: bool = True, dominance: bool = True, max_open: int = MAX_OPEN) -> BnBResult:
    """Global maximum of the weighted sum rate over position boxes and the power box, per instance.

    Parameters
    ----------
    xlo, xhi : numpy.ndarray
        [I, 3, K] each UAV's position box per instance, metres (xlo == xhi: positions fixed, a
        pure power problem: positions are then never split).
    bs_m : numpy.ndarray
        [K, 3] BS positions, metres.
    gamma0_per_w, p_max_w : float
        gamma0 (1/W) and P_max (W).
    weights : numpy.ndarray
        [K] per-UAV weights (ones for the sum rate).
    tol : float
        A box is dropped when its bound is at most the instance's best + ``tol`` (bit/s/Hz), or
        best * (1 + ``tol``) with ``relative``.
    disc_center_m, disc_radius_m : numpy.ndarray, optional
        [I, 2, K] and [I, K]: each UAV's horizontal position is also within this disc; boxes
        outside it are dropped, and candidate points are projected into it.
    incumbent_value, incumbent_p, incumbent_x : numpy.ndarray, optional
        [I], [I, K], [I, 3, K]: known feasible points and their values (e.g. the returned powers).
    instance_weight : numpy.ndarray, optional
        [I] how much each instance counts (slots it stands for) when choosing what to split.
    time_limit_s : float, optional
        Stop after the first round that ends past it (checked only between rounds).
    max_boxes : int
        Stop once this many boxes were evaluated.
    max_open : int
        Stop once more boxes than this are open (memory: about 8K + 2 doubles each).
    batch : int
        Boxes split per round.
    reduce : bool
        Shrink each new box by :func:`reduce_boxes` before bounding it.
    second_order : bool
        Also bound each box by :func:`concave_bound` (the smaller bound is kept).
    strong : bool
        When positions are searched too, split the dimension whose worse child has the smallest bound
        (strong branching); otherwise (and always for a pure power problem) the widest, powers
        measured in t = ln(1 + c p) / ln(1 + c P_max) and positions relative to the root box.
    dominance : bool
        When positions are searched too (K >= 2), drop boxes in which a UAV's position is dominated by the
        domain's point nearest its BS (``_dominated``; its power scaled down to keep its own
        signal, no interference rises): the maximum is attained outside them.

    Returns
    -------
    BnBResult
    """
    t0 = time.perf_counter()
    xlo = np.asarray(xlo, dtype=float)
    xhi = np.asarray(xhi, dtype=float)
    I, _, K = xlo.shape
    w = np.asarray(weights, dtype=float)
    free_x = bool(np.any(xhi > xlo))
    iw = np.ones(I) if instance_weight is None else np.asarray(instance_weight, dtype=float)
    g_root_up, g_fixed = gain_bounds(xlo, xhi, bs_m, gamma0_per_w)
    if not free_x:
        g_fixed = g_root_up
    # power split coordinate: t = ln(1 + c p) / ln(1 + c P_max), c = the root's own-gain bound
    c = np.maximum(g_root_up[:, np.arange(K), np.arange(K)], 1e-300)  # [I, K]
    span = np.log1p(c * p_max_w)  # [I, K]
    x_scale = np.maximum(xhi - xlo, 1e-300)  # [I, 3, K]

    def t_of(p: np.ndarray, inst: np.ndarray) -> np.ndarray:
        return np.log1p(c[inst] * p) / span[inst]

    def evaluate(plo, phi, bxlo, bxhi, inst, target):
        """(p_lo, p_hi reduced, bound [B], candidate value [B], candidate p [B, K], candidate x [B, 3, K])."""
        if free_x:
            g_up, g_lo = gain_bounds(bxlo, bxhi, bs_m, gamma0_per_w)
        else:
            g_up = g_lo = g_fixed[inst]
        empty = np.zeros(inst.size, dtype=bool)
        if reduce and np.all(np.isfinite(target)):
            for _ in range(2):
                plo, phi, e = reduce_boxes(g_up, g_lo, plo, phi, w, target)
                empty |= e
        ub = rate_upper_bound(g_up, g_lo, plo, phi, w)
        p_fw = None
        if second_order:
            ub2, p_fw = concave_bound(g_up, g_lo, plo, phi, w)
            ub = np.minimum(ub, ub2)
        if free_x:
            x = 0.5 * (bxlo + bxhi)
            if disc_center_m is not None:
                ctr, rad = disc_center_m[inst], disc_radius_m[inst]  # [B, 2, K], [B, K]
                off = x[:, 0:2, :] - ctr
                dist = np.sqrt((off ** 2).sum(axis=1))
                shrink = np.where(dist > rad, rad / np.maximum(dist, 1e-300), 1.0)
                x[:, 0:2, :] = ctr + off * shrink[:, None, :]
                empty |= _outside_disc(bxlo, bxhi, ctr, rad)
            g = gain_bounds(x, x, bs_m, gamma0_per_w)[0]
        else:
            g = g_up
            x = xlo[inst]
        if rho_anchor is not None:
            empty |= _dominated(g_up, g_lo, rho_anchor[inst])
        ub = np.where(empty, -np.inf, ub)
        tm = 0.5 * (t_of(plo, inst) + t_of(phi, inst))
        pm = np.minimum(np.expm1(tm * span[inst]) / c[inst], phi)
        v_hi = slot_value_bits(g, phi, w)
        v_mid = slot_value_bits(g, pm, w)
        take = v_mid > v_hi
        val, cand = np.where(take, v_mid, v_hi), np.where(take[:, None], pm, phi)
        if p_fw is not None:
            v_fw = slot_value_bits(g, p_fw, w)
            take = v_fw > val
            val, cand = np.where(take, v_fw, val), np.where(take[:, None], p_fw, cand)
        return plo, phi, ub, val, cand, x

    rho_anchor = None
    if free_x and dominance and K > 1:
        anchor = dominance_anchors(xlo, xhi, bs_m, disc_center_m, disc_radius_m)  # [I, 3, K]
        g_a = gain_bounds(anchor, anchor, bs_m, gamma0_per_w)[0]  # [I, K_j, K_k]
        rho_anchor = g_a / g_a[:, np.arange(K), np.arange(K)][:, :, None]  # [I, j, k] = d_jj^2 / d_jk^2
        xlo, xhi = dominance_roots(xlo, xhi, bs_m, gamma0_per_w, rho_anchor, disc_center_m, disc_radius_m)
        x_scale = np.maximum(xhi - xlo, 1e-300)

    # state: every open box of every instance
    inst = np.arange(I)
    plo = np.zeros((I, K))
    phi = np.full((I, K), float(p_max_w))
    bxlo, bxhi = xlo.copy(), xhi.copy()
    best = np.full(I, -np.inf)
    best_p = np.zeros((I, K))
    best_x = xlo.copy()
    if incumbent_value is not None:
        best = np.asarray(incumbent_value, dtype=float).copy()
        best_p = np.asarray(incumbent_p, dtype=float).copy()
        if incumbent_x is not None:
            best_x = np.asarray(incumbent_x, dtype=float).copy()

    def improve(inst_rows, value, p, x):
        ii, rows = best_per_instance(inst_rows, value, I)
        better = value[rows] > best[ii]
        ii, rows = ii[better], rows[better]
        best[ii] = value[rows]
        best_p[ii] = p[rows]
        best_x[ii] = x[rows]

    def slack_of(values):
        if not relative:
            return np.full(values.shape, tol)
        return np.where(np.isfinite(values), tol * np.maximum(np.abs(values), 1e-12), 0.0)

    plo, phi, ub, val, cp, cx = evaluate(plo, phi, bxlo, bxhi, inst, best + slack_of(best))
    improve(inst, val, cp, cx)
    pruned_max = np.full(I, -np.inf)
    boxes, rounds, limited_by = I, 0, "tolerance"
    while True:
        slack = slack_of(best)
        keep = ub > best[inst] + slack[inst]
        if not keep.all():
            gone = ~keep & np.isfinite(ub)
            np.maximum.at(pruned_max, inst[gone], ub[gone])
            inst, plo, phi, ub = inst[keep], plo[keep], phi[keep], ub[keep]
            if free_x:
                bxlo, bxhi = bxlo[keep], bxhi[keep]
        if inst.size == 0:
            break
        if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
            limited_by = "time_limit"
            break
        if boxes >= max_boxes or inst.size > max_open:
            limited_by = "box_limit"
            break
        rounds += 1
        if inst.size > batch:
            priority = (ub - best[inst]) * iw[inst]
            sel = np.sort(np.argsort(-priority, kind="stable")[:batch])
        else:
            sel = np.arange(inst.size)
        rest = np.ones(inst.size, dtype=bool)
        rest[sel] = False
        s_inst, s_plo, s_phi = inst[sel], plo[sel], phi[sel]
        # widths: powers in the t coordinate, positions relative to the instance's root box
        wp = t_of(s_phi, s_inst) - t_of(s_plo, s_inst)  # [S, K]
        if free_x:
            s_xlo, s_xhi = bxlo[sel], bxhi[sel]
            wx = ((s_xhi - s_xlo) / x_scale[s_inst]).reshape(sel.size, 3 * K)
            widths = np.concatenate([wp, wx], axis=1)
        else:
            widths = wp
        dim = np.argmax(widths, axis=1)  # [S]
        if free_x and strong:
            dim = _strong_dims(s_inst, s_plo, s_phi, s_xlo, s_xhi, t_of, span, c, bs_m, gamma0_per_w, w,
                               disc_center_m, disc_radius_m, widths)
        rows = np.arange(sel.size)
        lo_p, hi_p = s_plo.copy(), s_phi.copy()  # children: (lower half, upper half)
        lo2_p, hi2_p = s_plo.copy(), s_phi.copy()
        on_p = dim < K
        r_p, d_p = rows[on_p], dim[on_p]
        tm = 0.5 * (t_of(s_plo, s_inst) + t_of(s_phi, s_inst))[r_p, d_p]
        mid = np.expm1(tm * span[s_inst[r_p], d_p]) / c[s_inst[r_p], d_p]
        mid = np.clip(mid, s_plo[r_p, d_p], s_phi[r_p, d_p])
        hi_p[r_p, d_p] = mid
        lo2_p[r_p, d_p] = mid
        child_inst = np.concatenate([s_inst, s_inst])
        child_plo = np.concatenate([lo_p, lo2_p])
        child_phi = np.concatenate([hi_p, hi2_p])
        if free_x:
            lo_x, hi_x = s_xlo.copy(), s_xhi.copy()
            lo2_x, hi2_x = s_xlo.copy(), s_xhi.copy()
            r_x, d_x = rows[~on_p], dim[~on_p] - K
            a, kk = d_x // K, d_x % K
            mid_x = 0.5 * (s_xlo[r_x, a, kk] + s_xhi[r_x, a, kk])
            hi_x[r_x, a, kk] = mid_x
            lo2_x[r_x, a, kk] = mid_x
            child_xlo = np.concatenate([lo_x, lo2_x])
            child_xhi = np.concatenate([hi_x, hi2_x])
        else:
            child_xlo = child_xhi = None
        child_plo, child_phi, c_ub, c_val, c_p, c_x = evaluate(child_plo, child_phi, child_xlo, child_xhi, child_inst,
                                                               (best + slack)[child_inst])
        c_ub = np.minimum(c_ub, np.concatenate([ub[sel], ub[sel]]))  # a child's bound is its parent's at most
        boxes += child_inst.size
        improve(child_inst, c_val, c_p, c_x)
        inst = np.concatenate([inst[rest], child_inst])
        plo = np.concatenate([plo[rest], child_plo])
        phi = np.concatenate([phi[rest], child_phi])
        ub = np.concatenate([ub[rest], c_ub])
        if free_x:
            bxlo = np.concatenate([bxlo[rest], child_xlo])
            bxhi = np.concatenate([bxhi[rest], child_xhi])
    open_max = np.full(I, -np.inf)
    if inst.size:
        np.maximum.at(open_max, inst, ub)
    upper = np.maximum(np.maximum(best, pruned_max), open_max)
    return BnBResult(upper_bps_hz=upper, lower_bps_hz=best, powers_w=best_p, positions_m=best_x,
                     open_boxes=np.bincount(inst, minlength=I), boxes=int(boxes), rounds=rounds,
                     limited_by=limited_by, time_s=time.perf_counter() - t0)


def dominance_anchors(xlo, xhi, bs_m, ctr, rad):
    """[I, 3, K] each UAV's point of its domain nearest its own BS (the box, and the disc if given)."""
    s = bs_m.T[None]  # [1, 3, K]
    a = np.clip(s, xlo, xhi)
    if ctr is not None:
        off = s[:, 0:2, :] - ctr
        dist = np.sqrt((off ** 2).sum(axis=1))
        shrink = np.where(dist > rad, rad / np.maximum(dist, 1e-300), 1.0)
        a[:, 0:2, :] = ctr + off * shrink[:, None, :]
    return a


#: Cells of :func:`dominance_roots` stop splitting at this edge length, metres.
DOMINANCE_CELL_M = 4.0
#: ... and the boxes they leave are rounded outwards to this grid, metres.
DOMINANCE_SNAP_M = 16.0
#: At most this many cells are refined at once by :func:`dominance_roots`.
MAX_CELLS = 200_000


def dominance_roots(xlo: np.ndarray, xhi: np.ndarray, bs_m: np.ndarray, gamma0_per_w: float,
                    rho_anchor: np.ndarray, ctr: np.ndarray | None, rad: np.ndarray | None,
                    cell_m: float = DOMINANCE_CELL_M, snap_m: float = DOMINANCE_SNAP_M
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Shrink each UAV's root position box to the bounding box of its non-dominated points.

    Per instance and UAV (independently: whether UAV j's position is dominated by its anchor
    depends on j's position alone, ``_dominated``), the box is bisected along its longest
    edge down to ``cell_m``; cells wholly dominated (or outside the disc) are dropped, and the
    bounding box of what is left replaces the root box. The maximum is attained in the new boxes
    (move every dominated UAV to its anchor, which is never in a dropped cell). Returns (xlo, xhi)."""
    I, _, K = xlo.shape
    if I > 1:  # one instance at a time: the cell budget is per instance
        out = [dominance_roots(xlo[i:i + 1], xhi[i:i + 1], bs_m, gamma0_per_w, rho_anchor[i:i + 1],
                               None if ctr is None else ctr[i:i + 1], None if rad is None else rad[i:i + 1],
                               cell_m, snap_m) for i in range(I)]
        return np.concatenate([o[0] for o in out]), np.concatenate([o[1] for o in out])
    off = ~np.eye(K, dtype=bool)
    new_lo, new_hi = xlo.copy(), xhi.copy()
    pair_i, pair_j = np.divmod(np.arange(I * K), K)
    lo = xlo[pair_i, :, pair_j]  # [C, 3] one cell per (instance, UAV) to start
    hi = xhi[pair_i, :, pair_j]
    owner = np.arange(I * K)
    done_lo, done_hi, done_owner = [], [], []
    limit = np.full(I * K, float(cell_m))
    while owner.size:
        edge = hi - lo
        small = edge.max(axis=1) <= limit[owner]
        if owner.size > MAX_CELLS:  # memory: stop refining, keep what is left
            small[:] = True
        done_lo.append(lo[small]), done_hi.append(hi[small]), done_owner.append(owner[small])
        lo, hi, owner, edge = lo[~small], hi[~small], owner[~small], edge[~small]
        if owner.size == 0:
            break
        axis = np.argmax(edge, axis=1)
        rows = np.arange(owner.size)
        mid = 0.5 * (lo[rows, axis] + hi[rows, axis])
        lo1, hi1, lo2, hi2 = lo.copy(), hi.copy(), lo.copy(), hi.copy()
        hi1[rows, axis] = mid
        lo2[rows, axis] = mid
        lo, hi, owner = np.concatenate([lo1, lo2]), np.concatenate([hi1, hi2]), np.concatenate([owner, owner])
        pi, pj = np.divmod(owner, K)
        s = bs_m.T  # [3, K]
        near = np.maximum(np.maximum(lo[:, :, None] - s[None], s[None] - hi[:, :, None]), 0.0)  # [C, 3, K_k]
        far = np.maximum(np.abs(lo[:, :, None] - s[None]), np.abs(hi[:, :, None] - s[None]))
        d_near = np.maximum((near ** 2).sum(axis=1), 1e-300)  # [C, K_k]
        d_far = np.maximum((far ** 2).sum(axis=1), 1e-300)
        rows = np.arange(owner.size)
        ratio_lo = d_near[rows, pj][:, None] / d_far  # lower bound of d_jj^2 / d_jk^2 over the cell
        ok = (rho_anchor[pi, pj, :] < ratio_lo * (1.0 - 1e-9)) | ~off[pj]
        dead = np.all(ok, axis=1) if K > 1 else np.zeros(owner.size, dtype=bool)
        if ctr is not None:
            nxy = np.maximum(np.maximum(lo[:, 0:2] - ctr[pi, :, pj], ctr[pi, :, pj] - hi[:, 0:2]), 0.0)
            dead |= (nxy ** 2).sum(axis=1) > rad[pi, pj] ** 2 * (1.0 + 1e-12) + 1e-12
        lo, hi, owner = lo[~dead], hi[~dead], owner[~dead]
    lo, hi, owner = np.concatenate(done_lo), np.concatenate(done_hi), np.concatenate(done_owner)
    bl = np.full((I * K, 3), np.inf)
    bh = np.full((I * K, 3), -np.inf)
    np.minimum.at(bl, owner, lo)
    np.maximum.at(bh, owner, hi)
    kept = np.isfinite(bl).all(axis=1)  # always (the anchor's cell stays); a guard
    if snap_m:  # outwards to a grid, so that equal non-dominated sets give equal boxes
        bl, bh = np.floor(bl / snap_m) * snap_m, np.ceil(bh / snap_m) * snap_m
    pi, pj = np.divmod(np.arange(I * K), K)
    new_lo[pi[kept], :, pj[kept]] = np.maximum(bl[kept], xlo[pi[kept], :, pj[kept]])
    new_hi[pi[kept], :, pj[kept]] = np.minimum(bh[kept], xhi[pi[kept], :, pj[kept]])
    return new_lo, new_hi


def _dominated(g_up: np.ndarray, g_lo: np.ndarray, rho_anchor: np.ndarray) -> np.ndarray:
    """[B] boxes in which some UAV j's position is dominated by its anchor x'_j (the domain's
    point nearest BS j): moving UAV j to x'_j with its power scaled by g_jj(x) / g_jj(x') <= 1
    keeps its own signal and does not raise its interference at any other BS k when
    rho_jk(x') = d_jj(x')^2 / d_jk(x')^2 <= d_jj(x)^2 / d_jk(x)^2 for every x of the box, which
    holds when rho_jk(x') is below g_lo_jk / g_up_jj (strictly, so the anchor's own box stays)."""
    K = g_up.shape[1]
    off = ~np.eye(K, dtype=bool)
    ratio_lo = g_lo / g_up[:, np.arange(K), np.arange(K)][:, :, None]  # [B, j, k]
    ok = (rho_anchor < ratio_lo * (1.0 - 1e-9)) | ~off[None]
    return np.any(np.all(ok, axis=2), axis=1)


def _strong_dims(inst, plo, phi, xlo, xhi, t_of, span, c, bs_m, gamma0_per_w, w, ctr, rad, widths):
    """[S] the dimension to split per box (strong branching): the one whose worse child has the
    smallest bound F(upper, lower); dimensions of zero width are never chosen."""
    S, K = plo.shape
    D = widths.shape[1]
    score = np.full((S, D), np.inf)
    g_up, g_lo = gain_bounds(xlo, xhi, bs_m, gamma0_per_w)
    tm = 0.5 * (t_of(plo, inst) + t_of(phi, inst))
    mid = np.clip(np.expm1(tm * span[inst]) / c[inst], plo, phi)  # [S, K]
    for d in range(K):
        hi1 = phi.copy()
        hi1[:, d] = mid[:, d]
        lo2 = plo.copy()
        lo2[:, d] = mid[:, d]
        score[:, d] = np.maximum(rate_upper_bound(g_up, g_lo, plo, hi1, w), rate_upper_bound(g_up, g_lo, lo2, phi, w))
    for d in range(3 * K):
        a, k = d // K, d % K
        m = 0.5 * (xlo[:, a, k] + xhi[:, a, k])
        worse = np.full(S, -np.inf)
        for lo_side in (True, False):
            bl, bh = xlo.copy(), xhi.copy()
            if lo_side:
                bh[:, a, k] = m
            else:
                bl[:, a, k] = m
            gu, gl = gain_bounds(bl, bh, bs_m, gamma0_per_w)
            ub = rate_upper_bound(gu, gl, plo, phi, w)
            if ctr is not None:
                ub = np.where(_outside_disc(bl, bh, ctr[inst], rad[inst]), -np.inf, ub)
            worse = np.maximum(worse, ub)
        score[:, K + d] = worse
    score = np.where(widths > 1e-9, score, np.inf)
    # ties (and a score no split improves) fall back to the widest dimension
    best = score.min(axis=1, keepdims=True)
    cand = score <= best * (1.0 + 1e-12)
    return np.argmax(np.where(cand, widths, -1.0), axis=1)


def _outside_disc(xlo: np.ndarray, xhi: np.ndarray, ctr: np.ndarray, rad: np.ndarray) -> np.ndarray:
    """[B] some UAV's horizontal box [B, 2 of 3, K] lies wholly outside its disc (ctr [B, 2, K],
    rad [B, K])."""
    near = np.maximum(np.maximum(xlo[:, 0:2, :] - ctr, ctr - xhi[:, 0:2, :]), 0.0)
    return np.any((near ** 2).sum(axis=1) > rad ** 2 * (1.0 + 1e-12) + 1e-12, axis=1)
