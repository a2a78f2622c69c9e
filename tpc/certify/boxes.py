"""The bounds of the branch and bound (:mod:`tpc.certify`): the mixed-monotonic rate bound over a
power box, its concave refinement and the box reductions (the gains over a position box are the
channel's: :func:`tpc.model.channel.gain_bounds`)."""

from __future__ import annotations

import math

import numpy as np



LN2 = math.log(2.0)
#: Boxes split per round (all of them when fewer are open), chosen by their bound's excess over
#: the instance's best value, weighted by the slots the instance stands for.
BATCH = 4096
#: Open boxes kept at most (memory: (2K + 6K) doubles each); more stops the search ("box_limit").
MAX_OPEN = 400_000
#: Default budget of boxes evaluated in one search.
MAX_BOXES = 50_000_000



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
