"""Certified quality (issue 30): globally optimal powers for a fixed trajectory, and an upper
bound on the objective over every feasible trajectory.

**Powers** (:func:`certify_powers`). With the positions fixed the sum rate (or a weighted sum,
the separable kinds of :mod:`tpc.objective`) separates over slots; each slot is K-link power
control with interference treated as noise over the box [0, P_max]^K. Its rate is of mixed
monotonic form (Matthiesen, Hellings, Jorswieck, Utschick, "Mixed monotonic programming for fast
global optimization", IEEE TSP 68, 2020, arXiv 1910.07853):

    f(p) = F(p, p),   F(x, y) = sum_k w_k log2(1 + g_kk x_k / (1 + sum_{j != k} g_jk y_j)),

F increasing in x and decreasing in y, so on a box [l, u] every point has f <= F(u, l) (the
*upper corner* for the own signal, the *lower corner* for the interference). Branch and bound
splits the box with the largest bound; a box is dropped once F(u, l) <= best + tol, so the
answer is within ``tol`` of the global optimum. The tolerance is **absolute**, in bit/s/Hz per
slot (``relative=True``: relative to the slot's best value).

**Trajectories** (:func:`sbar_upper_bound`). Dropping the separation constraint and the
coupling of slots by the speed limits, slot n's sum rate is at most the global maximum over the
positions each UAV can reach in n steps from its start and still return from in N + 1 - n
(a disc of radius V_L T_s min(n, N+1-n) times an altitude interval) and over the power box.
The same branch and bound runs over position boxes as well: each gain is bounded from above by
the box's point nearest its BS (own signal) and from below by the farthest (interference),
``g_jk in [gamma0 / d_max^2, gamma0 / d_min^2]``, and the power bound above takes the upper gain
for the own signal and the lower gain for interference. Slots whose reach set is contained in
a computed one share its bound; the largest reach set gives the hover bound.

Everything is vectorised over instances (slots or reach sets): every open box of every instance
sits in one array. Results are deterministic for a given tolerance, box budget and time limit;
the time limit is checked only between rounds, and the result says whether it (or the box
budget) cut the search (:attr:`BnBResult.limited_by`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from tpc import model
from tpc.errors import InputError
from tpc.objective import SUM, Objective
from tpc.scenario import Scenario

LN2 = math.log(2.0)
#: Boxes split per round (all of them when fewer are open), chosen by their bound's excess over
#: the instance's best value, weighted by the slots the instance stands for.
BATCH = 4096
#: Open boxes kept at most (memory: (2K + 6K) doubles each); more stops the search ("box_limit").
MAX_OPEN = 400_000
#: Default budget of boxes evaluated in one search.
MAX_BOXES = 50_000_000
#: Objectives whose value is a sum over slots of one per-slot function.
SEPARABLE = ("sum", "weighted")


# ---- the bounds ------------------------------------------------------------------------------------

def gain_bounds(xlo: np.ndarray, xhi: np.ndarray, bs_m: np.ndarray, gamma0_per_w: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Interval bounds of the channel gains over position boxes.

    Parameters
    ----------
    xlo, xhi : numpy.ndarray
        [B, 3, K] corners of each UAV's position box, metres.
    bs_m : numpy.ndarray
        [K, 3] BS positions, metres.
    gamma0_per_w : float
        gamma0 (1/W): the gain at 1 m over the noise power.

    Returns
    -------
    g_up, g_lo : numpy.ndarray
        [B, K_j, K_k] gamma0 / d^2 from the box point of UAV j nearest BS k (``g_up``) and from
        the farthest (``g_lo``), per watt.
    """
    s = bs_m.T[None, :, None, :]  # [1, 3, 1, K_k]
    lo, hi = xlo[:, :, :, None], xhi[:, :, :, None]  # [B, 3, K_j, 1]
    near = np.maximum(np.maximum(lo - s, s - hi), 0.0)  # [B, 3, K_j, K_k]
    far = np.maximum(np.abs(lo - s), np.abs(hi - s))
    d_near = np.maximum(np.einsum("bijk,bijk->bjk", near, near), 1e-300)
    d_far = np.maximum(np.einsum("bijk,bijk->bjk", far, far), 1e-300)
    return gamma0_per_w / d_near, gamma0_per_w / d_far


def slot_value_bits(g: np.ndarray, p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """sum_k w_k R_k in bit/s/Hz per row: gains g [B, K_j, K_k] (1/W), powers p [B, K] (W)."""
    return rate_upper_bound(g, g, p, p, w)


def rate_upper_bound(g_up: np.ndarray, g_lo: np.ndarray, p_lo: np.ndarray, p_hi: np.ndarray,
                     w: np.ndarray) -> np.ndarray:
    """The mixed-monotonic bound F(upper corner, lower corner) of each box, bit/s/Hz, [B].

    Own signal at the upper corner (``g_up`` [B, K, K] diagonal, ``p_hi`` [B, K]); interference
    at the lower corner (``g_lo`` off the diagonal, ``p_lo``). With g_up = g_lo and p_lo = p_hi it
    is the exact weighted sum rate. ``w``: [K] weights."""
    K = p_lo.shape[1]
    idx = np.arange(K)
    own = g_up[:, idx, idx] * p_hi  # [B, K]
    rx = g_lo * p_lo[:, :, None]  # [B, K_j, K_k]
    rx[:, idx, idx] = 0.0
    interference = rx.sum(axis=1)  # [B, K_k]
    return np.log1p(own / (1.0 + interference)) @ w / LN2


#: Frank-Wolfe steps of :func:`concave_bound`.
FW_STEPS = 8


def concave_bound(g_up: np.ndarray, g_lo: np.ndarray, p_lo: np.ndarray, p_hi: np.ndarray, w: np.ndarray,
                  steps: int = FW_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """A second bound of each box, bit/s/Hz [B]: tight to second order in the box's width.

    R_k = ln(1 + S_k) - ln(1 + I_k) with S_k = sum_j g_jk p_j (all signals) and I_k the
    interference. Over the box, ln(1 + S_k) <= ln(1 + S_k^up(p)) with the upper gains (concave in
    p), and ln(1 + I_k) >= its secant between the box's corners in I_k (lower gains; ln is
    concave), which is affine in p. So f <= h(p) = sum_k w_k [ln(1 + S_k^up(p)) - secant_k(p)],
    concave, and for any x in the box, max h <= h(x) + max_{y in box} grad h(x) . (y - x)
    (a supporting plane of a concave function). x: Frank-Wolfe steps from the box centre; the
    smallest of these bounds is returned, with the last x [B, K] (a good point to try)."""
    B, K = p_lo.shape
    off = ~np.eye(K, dtype=bool)
    gi = np.where(off[None], g_lo, 0.0)  # [B, K_j, K_k]
    i_lo = np.einsum("bjk,bj->bk", gi, p_lo)
    i_hi = np.einsum("bjk,bj->bk", gi, p_hi)
    width = i_hi - i_lo
    wide = width > 1e-12 * (1.0 + i_lo)
    slope = np.where(wide, (np.log1p(i_hi) - np.log1p(i_lo)) / np.where(wide, width, 1.0), 1.0 / (1.0 + i_lo))
    const = (w * (np.log1p(i_lo) - slope * i_lo)).sum(axis=1)  # [B]
    lin = np.einsum("bjk,bk->bj", gi, w * slope)  # [B, K_j]: secant's coefficient on p_j
    best = np.full(B, np.inf)
    x = 0.5 * (p_lo + p_hi)
    for t in range(steps + 1):
        s_up = 1.0 + np.einsum("bjk,bj->bk", g_up, x)  # [B, K_k]
        h = (w * np.log(s_up)).sum(axis=1) - (lin * x).sum(axis=1) - const
        grad = np.einsum("bjk,bk->bj", g_up, w / s_up) - lin  # [B, K_j]
        vertex = np.where(grad > 0, p_hi, p_lo)
        best = np.minimum(best, h + (grad * (vertex - x)).sum(axis=1))
        if t < steps:
            x = x + 2.0 / (t + 3.0) * (vertex - x)
    return best / LN2, x


#: Bisection steps of the upper-corner reduction (each keeps the cut conservative).
REDUCE_STEPS = 24


def reduce_boxes(g_up: np.ndarray, g_lo: np.ndarray, p_lo: np.ndarray, p_hi: np.ndarray, w: np.ndarray,
                 target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shrink power boxes to the part whose bound can exceed ``target`` [B] (monotonic reduction).

    For each UAV j: the points with p_j <= t lie in the box with upper corner u_j = t, whose
    bound is the bound with UAV j's own term at t; where that is <= target they are cut, which
    raises l_j (in closed form). The points with p_j >= t lie in the box with lower corner
    l_j = t, whose bound has more interference at every other BS; where that is <= target they
    are cut, which lowers u_j (by bisection, keeping the conservative end). Every cut region has
    bound <= target, so no point above it is lost. Returns (p_lo, p_hi, empty [B])."""
    B, K = p_lo.shape
    idx = np.arange(K)
    off = ~np.eye(K, dtype=bool)
    gd = np.maximum(g_up[:, idx, idx], 1e-300)  # [B, K]
    glo = np.where(off[None], g_lo, 0.0)  # [B, K_j, K_k] interference gains only
    interference = 1.0 + np.einsum("bjk,bj->bk", glo, p_lo)  # [B, K_k]
    own = w * np.log1p(gd * p_hi / interference) / LN2  # [B, K]
    total = own.sum(axis=1)
    empty = total <= target
    # raise l_j: w_j log2(1 + gd_j t / interference_j) <= target - (total - own_j)
    room = target[:, None] - (total[:, None] - own)  # [B, K]
    t_low = np.where(room > 0, np.expm1(np.maximum(room, 0.0) * LN2 / w) * interference / gd, 0.0)
    new_lo = np.maximum(p_lo, np.minimum(t_low, p_hi))
    empty |= np.any(t_low >= p_hi, axis=1)
    # lower u_j: own_j + sum_{k != j} w_k log2(1 + gd_k u_k / (interference_k + glo_jk (t - l_j))) <= target
    sig = gd * p_hi  # [B, K_k]

    def bound_with(t: np.ndarray) -> np.ndarray:  # t: [B, K_j] -> [B, K_j]
        extra = glo * (t - new_lo)[:, :, None]  # [B, K_j, K_k]
        terms = np.log1p(sig[:, None, :] / (interference[:, None, :] + extra)) * w[None, None, :] / LN2
        terms = np.where(off[None], terms, 0.0).sum(axis=2)
        return own + terms

    lo_t, hi_t = new_lo.copy(), p_hi.copy()
    cut = bound_with(hi_t) <= target[:, None]  # only where the top end is cut at all
    if cut.any():
        for _ in range(REDUCE_STEPS):
            mid = 0.5 * (lo_t + hi_t)
            ok = bound_with(mid) <= target[:, None]
            hi_t = np.where(ok, mid, hi_t)
            lo_t = np.where(ok, lo_t, mid)
    new_hi = np.where(cut, hi_t, p_hi)
    return new_lo, np.maximum(new_hi, new_lo), empty


# ---- the branch and bound ----------------------------------------------------------------------------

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


def _best_per_instance(inst: np.ndarray, value: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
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
        With free positions, split the dimension whose worse child has the smallest bound
        (strong branching); otherwise (and always for a pure power problem) the widest, powers
        measured in t = ln(1 + c p) / ln(1 + c P_max) and positions relative to the root box.
    dominance : bool
        With free positions (K >= 2), drop boxes in which a UAV's position is dominated by the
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
        anchor = _anchors(xlo, xhi, bs_m, disc_center_m, disc_radius_m)  # [I, 3, K]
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
        nonlocal best
        ii, rows = _best_per_instance(inst_rows, value, I)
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


def _anchors(xlo, xhi, bs_m, ctr, rad):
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


# ---- powers for a fixed trajectory ---------------------------------------------------------------------

def separable_weights(objective: Objective, K: int) -> np.ndarray:
    """[K] per-UAV weights of a separable objective; InputError for the others."""
    if objective.kind not in SEPARABLE:
        raise InputError(f"certify: objective '{objective.kind}' is not a sum over slots; the certificate covers "
                         f"{' and '.join(SEPARABLE)}")
    if objective.min_rates_bps_hz is not None:
        raise InputError("certify: minimum rates couple the slots; the certificate covers sum and weighted "
                         "objectives without minimum rates")
    return objective.uav_weights(K)


@dataclasses.dataclass(frozen=True)
class PowerCertificate:
    """The per-slot global power optimum for a fixed trajectory (:func:`certify_powers`).

    Per-slot arrays cover the decision slots 1..N (index 0 = slot 1); values are the objective's
    per-slot weighted sum rate, bit/s/Hz.
    """

    objective: Objective
    tol: float
    relative: bool
    upper_bps_hz: np.ndarray  # [N] certified bound per slot
    best_bps_hz: np.ndarray  # [N] best value found per slot (at best_p_w)
    returned_bps_hz: np.ndarray  # [N] value of the returned powers
    best_p_w: np.ndarray  # [K, N+2] best powers found (slots 0 and N+1 as given)
    distinct_slots: int
    bnb: BnBResult

    @property
    def returned_gap_bps_hz(self) -> np.ndarray:
        """[N] bound minus the returned powers' value."""
        return self.upper_bps_hz - self.returned_bps_hz

    @property
    def within_tol(self) -> np.ndarray:
        """[N] slots where the returned powers are within the tolerance of the certified bound."""
        scale = np.maximum(np.abs(self.best_bps_hz), 1e-12) if self.relative else 1.0
        return self.returned_gap_bps_hz <= self.tol * scale + 1e-12

    def to_dict(self) -> dict[str, Any]:
        gap = self.returned_gap_bps_hz
        return {
            "objective": self.objective.to_dict(),
            "tol": self.tol,
            "tol_kind": "relative" if self.relative else "absolute bit/s/Hz per slot",
            "limited_by": self.bnb.limited_by,
            "time_s": self.bnb.time_s,
            "boxes": self.bnb.boxes,
            "rounds": self.bnb.rounds,
            "distinct_slots": self.distinct_slots,
            "objective_upper_bps_hz": float(self.upper_bps_hz.mean()),
            "objective_best_bps_hz": float(self.best_bps_hz.mean()),
            "objective_returned_bps_hz": float(self.returned_bps_hz.mean()),
            "slots_within_tol": int(self.within_tol.sum()),
            "slots": int(gap.size),
            "largest_slot_gap_bps_hz": float(gap.max()) if gap.size else 0.0,
            "largest_slot_gain_bps_hz": float((self.best_bps_hz - self.returned_bps_hz).max()) if gap.size else 0.0,
            "upper_bps_hz": self.upper_bps_hz.tolist(),
            "best_bps_hz": self.best_bps_hz.tolist(),
            "returned_bps_hz": self.returned_bps_hz.tolist(),
        }


def certify_powers(scenario: Scenario, q: np.ndarray, p: np.ndarray, objective: Objective = SUM, *,
                   tol: float = 1e-2, relative: bool = False, time_limit_s: float | None = None,
                   max_boxes: int = MAX_BOXES, start: bool = True) -> PowerCertificate:
    """The global power optimum of every decision slot of a trajectory, within ``tol``.

    Parameters
    ----------
    scenario : Scenario
    q : numpy.ndarray
        [3, K, N+2] positions, metres (fixed).
    p : numpy.ndarray
        [K, N+2] the returned powers, watts (a feasible point of every slot's problem).
    objective : Objective
        ``sum`` or ``weighted`` (:data:`SEPARABLE`), without minimum rates.
    tol, relative, time_limit_s, max_boxes
        As :func:`branch_and_bound`: absolute bit/s/Hz per slot unless ``relative``.
    start : bool
        Also start from the package's power pass (every on/off pattern plus the gradient
        polish, :func:`tpc.algorithms.power.allocate_power`; only for ``sum``), which gives the
        search a good incumbent.

    Returns
    -------
    PowerCertificate
        Slots with equal positions are solved once (``distinct_slots``).
    """
    K, N = scenario.K, scenario.N
    w = separable_weights(objective, K)
    q = np.asarray(q, dtype=float)
    p = np.clip(np.asarray(p, dtype=float), 0.0, scenario.p_max_w)
    qd = q[:, :, 1:N + 1]  # [3, K, N]
    pd = p[:, 1:N + 1]
    flat = qd.reshape(3 * K, N).T  # [N, 3K]
    uniq, first, inv = np.unique(flat, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    order = np.argsort(first, kind="stable")  # instances in slot order (deterministic either way)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    inst_of_slot = rank[inv]  # [N]
    I = order.size
    x = qd[:, :, first[order]].transpose(2, 0, 1)  # [I, 3, K]
    g_slot = (scenario.gamma0_per_w / model.sq_distances_m2(qd, scenario.bs_m)).transpose(2, 0, 1)  # [N, K, K]
    returned = slot_value_bits(g_slot, pd.T.copy(), w)  # [N]
    cands = [pd]
    if start and objective.kind == "sum":
        from tpc.algorithms.power import allocate_power

        cands.append(allocate_power(scenario, qd, pd))
    inc_v = np.full(I, -np.inf)
    inc_p = np.zeros((I, K))
    for cand in cands:
        v = slot_value_bits(g_slot, cand.T.copy(), w)
        ii, rows = _best_per_instance(inst_of_slot, v, I)
        better = v[rows] > inc_v[ii]
        inc_v[ii[better]] = v[rows[better]]
        inc_p[ii[better]] = cand.T[rows[better]]
    counts = np.bincount(inst_of_slot, minlength=I).astype(float)
    res = branch_and_bound(x, x, scenario.bs_m, scenario.gamma0_per_w, scenario.p_max_w, w, tol=tol,
                           relative=relative, incumbent_value=inc_v, incumbent_p=inc_p, instance_weight=counts,
                           time_limit_s=time_limit_s, max_boxes=max_boxes)
    best_v = res.lower_bps_hz[inst_of_slot]
    best_p_slots = res.powers_w[inst_of_slot].T  # [K, N]
    keep_returned = returned >= best_v  # a slot keeps its own powers unless something beats them
    best_p = p.copy()
    best_p[:, 1:N + 1] = np.where(keep_returned[None, :], pd, best_p_slots)
    return PowerCertificate(objective=objective, tol=float(tol), relative=bool(relative),
                            upper_bps_hz=res.upper_bps_hz[inst_of_slot],
                            best_bps_hz=np.maximum(best_v, returned), returned_bps_hz=returned,
                            best_p_w=best_p, distinct_slots=I, bnb=res)


# ---- an upper bound over every trajectory ----------------------------------------------------------------

def reach_sets(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each decision slot's reach set per UAV: the disc radius [N, K] (metres, around the start,
    which is also the end) and the altitude interval zlo, zhi [N, K]: reachable in n steps from
    the start and left in N + 1 - n steps to return."""
    N, T = scenario.N, scenario.slot_s
    n = np.arange(1, N + 1, dtype=float)[:, None]  # [N, 1]
    back = N + 1 - n
    z0 = scenario.uav_start_m[None, :, 2]  # [1, K]
    radius = np.broadcast_to(scenario.v_level_mps * T * np.minimum(n, back), (N, scenario.K)).copy()
    up, down = scenario.v_ascend_mps * T, scenario.v_descend_mps * T
    zlo = np.maximum.reduce([np.full_like(radius, scenario.h_min_m), z0 - down * n, z0 - up * back])
    zhi = np.minimum.reduce([np.full_like(radius, scenario.h_max_m), z0 + up * n, z0 + down * back])
    return radius, zlo, zhi


def bound_slots(scenario: Scenario, dense: int = 12, ratio: float = 1.25) -> np.ndarray:
    """Slot indices (0-based over the decision slots) whose reach sets the bound computes:
    every slot of the first ``dense`` steps, then steps growing by ``ratio``, up to the middle
    slot (the largest reach set, the hover bound)."""
    N = scenario.N
    c = (N + 1) // 2  # the middle slot, 1-based: its reach set contains every other's
    steps, h = [], 1
    while h < c:
        steps.append(h)
        h = h + 1 if h < dense else max(h + 1, int(math.ceil(h * ratio)))
    steps.append(c)
    return np.array(sorted(set(steps))) - 1


@dataclasses.dataclass(frozen=True)
class SbarBound:
    """An upper bound on the objective's average over every feasible trajectory (:func:`sbar_upper_bound`).

    ``upper_bps_hz`` bounds the average per-slot value (S-bar for ``sum``); ``slot_upper_bps_hz``
    [N] bounds each slot's value. ``achieved_bps_hz`` is the value of the trajectory compared
    against (when given); ``gap`` = (upper - achieved) / achieved.
    """

    objective: Objective
    upper_bps_hz: float
    slot_upper_bps_hz: np.ndarray  # [N]
    relaxed_best_bps_hz: float  # average of the instances' best relaxed points (no trajectory attains it)
    achieved_bps_hz: float | None
    instances: int
    instance_slots: list[int]  # 1-based slot of each computed reach set
    instance_upper_bps_hz: np.ndarray  # [I]
    instance_best_bps_hz: np.ndarray  # [I]
    instance_count: np.ndarray  # [I] slots each instance's bound covers
    searches: int  # distinct searches (reach sets whose non-dominated boxes coincide share one)
    tol: float
    bnb: BnBResult

    @property
    def gap(self) -> float | None:
        if self.achieved_bps_hz is None or self.achieved_bps_hz <= 0:
            return None
        return (self.upper_bps_hz - self.achieved_bps_hz) / self.achieved_bps_hz

    def to_dict(self) -> dict[str, Any]:
        widest = int(np.argmax((self.instance_upper_bps_hz - self.instance_best_bps_hz) * self.instance_count))
        return {
            "objective": self.objective.to_dict(),
            "upper_bps_hz": self.upper_bps_hz,
            "achieved_bps_hz": self.achieved_bps_hz,
            "gap": self.gap,
            "relaxed_best_bps_hz": self.relaxed_best_bps_hz,
            "tol_relative": self.tol,
            "limited_by": self.bnb.limited_by,
            "time_s": self.bnb.time_s,
            "boxes": self.bnb.boxes,
            "rounds": self.bnb.rounds,
            "instances": self.instances,
            "instance_slots": list(self.instance_slots),
            "instance_upper_bps_hz": self.instance_upper_bps_hz.tolist(),
            "instance_best_bps_hz": self.instance_best_bps_hz.tolist(),
            "instance_count": self.instance_count.astype(int).tolist(),
            "instance_open_boxes": self.bnb.open_boxes.astype(int).tolist(),
            "searches": self.searches,
            "widest_instance_slot": self.instance_slots[widest],
        }


def sbar_upper_bound(scenario: Scenario, objective: Objective = SUM, *, q: np.ndarray | None = None,
                     p: np.ndarray | None = None, tol: float = 1e-2, time_limit_s: float | None = 600.0,
                     max_boxes: int = MAX_BOXES, max_open: int = MAX_OPEN, dense: int = 12,
                     ratio: float = 1.25) -> SbarBound:
    """An upper bound on the average per-slot objective over every feasible trajectory.

    Relaxation: per slot, each UAV anywhere in its reach set (:func:`reach_sets`; separation
    and the coupling between slots dropped), powers in the box; the slot's maximum is bounded by
    branch and bound over position and power boxes (module docstring) to ``tol`` relative, or
    until ``time_limit_s``. A slot takes the bound of the smallest computed reach set
    (:func:`bound_slots`) that contains its own.

    Parameters
    ----------
    scenario, objective
        The scenario; a separable objective (:data:`SEPARABLE`).
    q, p : numpy.ndarray, optional
        A feasible trajectory [3, K, N+2], [K, N+2] (e.g. the result being certified): its value
        is the ``achieved`` side of the gap, and its slots start each search's best point.
    tol, time_limit_s, max_boxes, max_open
        As :func:`branch_and_bound` (``tol`` relative).
    dense, ratio
        Which reach sets are computed (:func:`bound_slots`).
    """
    K, N = scenario.K, scenario.N
    w = separable_weights(objective, K)
    radius, zlo, zhi = reach_sets(scenario)
    chosen = bound_slots(scenario, dense, ratio)  # [I] 0-based slots
    # each slot takes the first chosen reach set containing its own
    contains = ((radius[chosen][:, None, :] >= radius[None, :, :] - 1e-9)
                & (zlo[chosen][:, None, :] <= zlo[None, :, :] + 1e-9)
                & (zhi[chosen][:, None, :] >= zhi[None, :, :] - 1e-9)).all(axis=2)  # [I, N]
    if not contains.any(axis=0).all():  # cannot happen for start = end; kept as a guard
        raise InputError("certify: a slot's reach set is in no computed one (start and end differ?)")
    owner = np.argmax(contains, axis=0)  # [N]
    I = chosen.size
    start = scenario.uav_start_m.T  # [3, K]
    r = radius[chosen]  # [I, K]
    xlo = np.empty((I, 3, K))
    xhi = np.empty((I, 3, K))
    xlo[:, 0:2, :] = start[None, 0:2, :] - r[:, None, :]
    xhi[:, 0:2, :] = start[None, 0:2, :] + r[:, None, :]
    xlo[:, 2, :], xhi[:, 2, :] = zlo[chosen], zhi[chosen]
    ctr = np.broadcast_to(start[None, 0:2, :], (I, 2, K)).copy()
    inc_v = inc_p = inc_x = None
    achieved = None
    if q is not None and p is not None:
        qd, pd = np.asarray(q, float)[:, :, 1:N + 1], np.asarray(p, float)[:, 1:N + 1]
        g = (scenario.gamma0_per_w / model.sq_distances_m2(qd, scenario.bs_m)).transpose(2, 0, 1)
        vals = slot_value_bits(g, pd.T.copy(), w)  # [N]
        achieved = float(vals.mean())
        inc_v = np.full(I, -np.inf)
        inc_p = np.zeros((I, K))
        inc_x = xlo.copy()
        # a slot of the trajectory lies in every reach set that contains its own
        ii, nn = np.nonzero(contains)
        ii, rows = ii, nn
        sel_i, sel = _best_per_instance(ii, vals[rows], I)
        inc_v[sel_i] = vals[rows[sel]]
        inc_p[sel_i] = pd.T[rows[sel]]
        inc_x[sel_i] = qd[:, :, rows[sel]].transpose(2, 0, 1)
    # reach sets whose non-dominated boxes coincide (inside both discs) share one search: the
    # first (smallest) stands for the others, whose maximum lies in the same box
    rep = np.arange(I)
    if K > 1:
        anchor = _anchors(xlo, xhi, scenario.bs_m, ctr, r)
        g_a = gain_bounds(anchor, anchor, scenario.bs_m, scenario.gamma0_per_w)[0]
        rho = g_a / g_a[:, np.arange(K), np.arange(K)][:, :, None]
        rlo, rhi = dominance_roots(xlo, xhi, scenario.bs_m, scenario.gamma0_per_w, rho, ctr, r)
        far_xy = np.maximum(np.abs(rlo[:, 0:2] - ctr), np.abs(rhi[:, 0:2] - ctr))  # [I, 2, K]
        inside = ((far_xy ** 2).sum(axis=1) <= r ** 2).all(axis=1)  # [I]
        seen: dict[bytes, int] = {}
        for i in range(I):
            if not inside[i]:
                continue
            key = np.concatenate([rlo[i].ravel(), rhi[i].ravel()]).tobytes()
            rep[i] = seen.setdefault(key, i)
    owner = rep[owner]
    count = np.bincount(owner, minlength=I).astype(float)
    reps = np.unique(rep)
    pos = np.searchsorted(reps, rep)  # [I] each instance's search
    if inc_v is not None:  # a represented instance's best point is its representative's too (see above)
        best_rep = np.full(reps.size, -np.inf)
        np.maximum.at(best_rep, pos, inc_v)
        from_i = np.array([int(np.flatnonzero((pos == k) & (inc_v == best_rep[k]))[0]) for k in range(reps.size)])
        inc_v, inc_p, inc_x = best_rep, inc_p[from_i], inc_x[from_i]
    sub = branch_and_bound(xlo[reps], xhi[reps], scenario.bs_m, scenario.gamma0_per_w, scenario.p_max_w, w,
                           tol=tol, relative=True, disc_center_m=ctr[reps], disc_radius_m=r[reps],
                           incumbent_value=inc_v, incumbent_p=inc_p, incumbent_x=inc_x,
                           instance_weight=np.bincount(pos[owner], minlength=reps.size).astype(float),
                           time_limit_s=time_limit_s, max_boxes=max_boxes, max_open=max_open)
    res = dataclasses.replace(sub, upper_bps_hz=sub.upper_bps_hz[pos], lower_bps_hz=sub.lower_bps_hz[pos],
                              powers_w=sub.powers_w[pos], positions_m=sub.positions_m[pos],
                              open_boxes=np.where(rep == np.arange(I), sub.open_boxes[pos], 0))
    # a reach set inside a computed larger one has that one's bound too (the maximum is monotone)
    nested = ((r[:, None, :] <= r[None, :, :] + 1e-9) & (zlo[chosen][:, None, :] >= zlo[chosen][None, :, :] - 1e-9)
              & (zhi[chosen][:, None, :] <= zhi[chosen][None, :, :] + 1e-9)).all(axis=2)  # [i, j]: i in j
    inst_upper = np.where(nested, res.upper_bps_hz[None, :], np.inf).min(axis=1)
    res = dataclasses.replace(res, upper_bps_hz=inst_upper)
    slot_upper = res.upper_bps_hz[owner]
    return SbarBound(objective=objective, upper_bps_hz=float(slot_upper.mean()), slot_upper_bps_hz=slot_upper,
                     relaxed_best_bps_hz=float(res.lower_bps_hz[owner].mean()), achieved_bps_hz=achieved,
                     instances=I, instance_slots=[int(s) + 1 for s in chosen],
                     instance_upper_bps_hz=res.upper_bps_hz, instance_best_bps_hz=res.lower_bps_hz,
                     instance_count=count, searches=int(reps.size), tol=float(tol), bnb=res)




# ---- certificate.json ------------------------------------------------------------------------------------

CERTIFICATE_JSON = "certificate.json"
CERTIFICATE_KIND = "tpc-certificate"
CERTIFICATE_VERSION = 1


def trajectory_fingerprint(q: np.ndarray, p: np.ndarray) -> str:
    """16 hex digits of SHA-256 over the float64 bytes of q and p: which trajectory a certificate is of."""
    import hashlib

    h = hashlib.sha256()
    for a in (q, p):
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]


def certificate_payload(scenario: Scenario, q: np.ndarray, p: np.ndarray, power: PowerCertificate,
                        bound: SbarBound | None, *, time_limit_s: float | None,
                        bound_time_limit_s: float | None) -> dict[str, Any]:
    """The content of ``certificate.json`` (plain JSON values)."""
    from tpc.result_file import scenario_fingerprint
    from tpc.storage import jsonable

    return jsonable({
        "kind": CERTIFICATE_KIND,
        "schema_version": CERTIFICATE_VERSION,
        "scenario_fingerprint": scenario_fingerprint(scenario),
        "trajectory_fingerprint": trajectory_fingerprint(q, p),
        "time_limit_s": time_limit_s,
        "bound_time_limit_s": bound_time_limit_s,
        "powers": power.to_dict(),
        "sbar_bound": None if bound is None else bound.to_dict(),
    })


def is_certificate(data: Any) -> bool:
    """``data`` (read JSON) is a certificate this package wrote."""
    return isinstance(data, dict) and data.get("kind") == CERTIFICATE_KIND and isinstance(data.get("schema_version"), int)


def write_certificate(folder: Path, payload: dict[str, Any]) -> Path:
    """Write ``folder/certificate.json`` atomically; an existing file there is replaced only when it
    is a certificate of this package (OutputError otherwise)."""
    import json
    from tpc.errors import OutputError
    from tpc.storage import read_json, write_text_atomic

    path = Path(folder) / CERTIFICATE_JSON
    if os.path.lexists(path):
        if path.is_symlink() or not path.is_file():
            raise OutputError(f"certificate file '{path}': exists and is not a regular file; tpc replaces only its "
                              "own certificate.json")
        try:
            ours = is_certificate(read_json(path))
        except (OSError, ValueError):
            ours = False
        if not ours:
            raise OutputError(f"certificate file '{path}': exists and is not a tpc certificate; move it away first")
    try:
        return write_text_atomic(path, json.dumps(payload, indent=2, allow_nan=False) + "\n")
    except OSError as exc:
        raise OutputError(f"certificate file '{path}': cannot be written ({exc.strerror or exc}); nothing was "
                          "written") from None


def read_certificate(npz: Path) -> dict[str, Any] | None:
    """``certificate.json`` beside ``npz`` (None when there is none); InputError if it cannot be read
    or is not a tpc certificate."""
    from tpc.storage import read_json

    path = Path(npz).parent / CERTIFICATE_JSON
    if not path.is_file():
        return None
    try:
        data = read_json(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"certificate file '{path}': cannot be read ({str(exc).splitlines()[0] if str(exc) else 'not JSON'})") from None
    if not is_certificate(data):
        raise InputError(f"certificate file '{path}': is not a tpc certificate")
    return data


def certificate_lines(data: dict[str, Any], q: np.ndarray | None = None, p: np.ndarray | None = None) -> list[str]:
    """Human-readable lines of a certificate (``tpc certify`` and ``tpc check``); with q and p, a
    line saying whether it is this trajectory's."""
    out = []
    if q is not None and p is not None and data.get("trajectory_fingerprint") != trajectory_fingerprint(q, p):
        out.append("certificate: STALE, it was computed for another trajectory (rerun tpc certify)")
        return out
    pw = data.get("powers") or {}
    try:
        out.append(
            f"certificate: powers ({pw['objective']['kind']}, tol {pw['tol']:g} {pw['tol_kind']}): returned "
            f"{pw['objective_returned_bps_hz']:.4f}, per-slot global optimum <= {pw['objective_upper_bps_hz']:.4f} "
            f"bit/s/Hz (best found {pw['objective_best_bps_hz']:.4f}); {pw['slots_within_tol']} of {pw['slots']} "
            f"slots within tolerance, largest slot gap {pw['largest_slot_gap_bps_hz']:.3g}; "
            f"{pw['time_s']:.2f} s, limited by {pw['limited_by']}")
        sb = data.get("sbar_bound")
        if sb:
            gap = "n/a" if sb.get("gap") is None else f"{100 * sb['gap']:.1f}%"
            out.append(f"certificate: upper bound on the objective over every trajectory {sb['upper_bps_hz']:.4f} "
                       f"bit/s/Hz (reach-set relaxation), gap {gap} to the returned "
                       f"{sb['achieved_bps_hz']:.4f}; {sb['time_s']:.1f} s, limited by {sb['limited_by']} "
                       f"(loosest reach set: slot {sb['widest_instance_slot']})")
    except (KeyError, TypeError, ValueError):
        out.append("certificate: unreadable fields (written by another version?)")
    return out


__all__ = ["gain_bounds", "rate_upper_bound", "concave_bound", "reduce_boxes", "slot_value_bits", "branch_and_bound", "BnBResult",
           "PowerCertificate", "certify_powers", "reach_sets", "bound_slots", "SbarBound", "sbar_upper_bound",
           "separable_weights", "SEPARABLE", "CERTIFICATE_JSON", "certificate_payload",
           "write_certificate", "read_certificate", "certificate_lines", "trajectory_fingerprint"]
