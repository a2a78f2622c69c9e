"""The power pass of an objective over average rates: time-sharing of on/off patterns (model §10).

With the positions fixed, the powers of different slots interact only through the UAVs' average
rates. For a separable objective (sum, weighted) each slot's best power is its own problem
(:func:`tpc.algorithms.power.allocate_power`); for max-min and proportional fairness the best
powers *time-share*: some slots serve one subset of the UAVs, others another, which no single
slot's problem sees, and which the amplitude surrogate of an SCA step cannot discover (a link at
zero power has zero slope, model §6a). This pass chooses, per slot, one power vector among
candidates (the slot's current powers and on/off patterns at P_max) to maximise the objective of
the resulting average rates: an integer programme whose linear relaxation

    max  F(A)   over   x[n, c] >= 0,  sum_c x[n, c] = 1,  A_k = sum_{n,c} s_n x[n, c] r[n, c, k]

(s_n = w_n / sum w, F linear for sum and weighted, the epigraph of min_k A_k / w_k for max-min,
tangent cuts of sum_k w_k ln A_k for proportional fairness, plus A_k >= r_k for minimum rates, or
A_k + s_k >= r_k with s_k >= 0 at a cost ``penalty`` each for soft ones) is
solved to a vertex by HiGHS' dual simplex. A vertex has at most as many fractional slots as the
problem has rows besides the M convexity rows (K + 1 for max-min), so rounding each slot to its
largest x loses little; the rounded point is kept only if its exact objective beats the current
powers' (which are a candidate), so the pass never lowers the objective.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp

from tpc.model import channel
from tpc.model.block import Block

#: Up to this many UAVs every on/off pattern is a candidate (2^K - 1 of them); above it the
#: single-UAV patterns, all-on and every leave-one-out pattern.
ALL_PATTERNS_MAX_K = 8

#: Tangent points of ln for the proportional-fairness cuts, relative to each UAV's current average
#: rate, besides 16 on a geometric grid from 1e-3 of the largest slot rate to it.
LOG_CUTS = np.array([0.25, 0.5, 0.7, 0.85, 1.0, 1.2, 1.5, 2.0, 4.0])


def candidate_patterns(K: int) -> np.ndarray:
    """[C, K] bool on/off patterns (never all off) the pass time-shares."""
    if K <= ALL_PATTERNS_MAX_K:
        pats = np.array(list(itertools.product((0, 1), repeat=K))[1:], dtype=bool)
        return pats
    eye = np.eye(K, dtype=bool)
    return np.concatenate([eye, ~eye, np.ones((1, K), dtype=bool)])


def _slot_rates(scenario, q: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """[M, C, K] bit/s/Hz of power vectors ``powers`` [M, C, K] W at positions q [3, K, M]."""
    g = channel.gains_per_w(scenario, q)  # [j, k, M]
    rx = np.einsum("mcj,jkm->mcjk", powers, g)  # [M, C, j, k] received power (noise units)
    sig = np.einsum("mckk->mck", rx)
    interf = rx.sum(axis=2) - sig
    return np.log2(1.0 + sig / (1.0 + interf))


def share_power(block: Block, q: np.ndarray, p: np.ndarray, value, patterns: np.ndarray | None = None) -> np.ndarray:
    """The time-sharing power pass (module docstring) for ``block.objective`` at positions
    q [3, K, M], from powers p [K, M] W. ``value(block, q, p)`` is the exact block objective
    (:func:`tpc.algorithms.sca.block_objective`). Returns powers [K, M] whose value is at least
    p's (p itself when the rounded pass does not gain). ``patterns`` [C, K] bool: the on/off
    patterns to share (default :func:`candidate_patterns`; the TDMA baseline passes the K
    single-UAV ones)."""
    sc, obj = block.scenario, block.objective
    K, M = p.shape
    pats = (candidate_patterns(K) if patterns is None else np.asarray(patterns, dtype=bool)).astype(float) * sc.p_max_w
    C = pats.shape[0] + 1
    powers = np.concatenate([p.T[:, None, :], np.broadcast_to(pats[None], (M,) + pats.shape)], axis=1)  # [M, C, K]
    r = _slot_rates(sc, q, powers)  # [M, C, K]
    w = block.w()
    s = w / float(np.sum(w))
    uw = obj.uav_weights(K)
    nx = M * C
    coef = (s[:, None, None] * r).reshape(nx, K)  # A_k = coef[:, k] . x
    # convexity rows: sum_c x[n, c] = 1
    a_eq = sp.csr_matrix((np.ones(nx), (np.repeat(np.arange(M), C), np.arange(nx))), shape=(M, nx))
    rows, b_ub = [], []
    rmin = obj.min_rates(K)
    soft = obj.penalty is not None  # soft minimum rates: -A_k - s_k <= -r_k, s_k >= 0 in the extra columns 1..K
    for k in np.flatnonzero(rmin > 0):  # -A_k <= -r_k
        e = np.zeros(K + 1)
        e[1 + k] = -1.0 if soft else 0.0
        rows.append(np.concatenate([-coef[:, k], e]))
        b_ub.append(-rmin[k])
    n_extra = 0
    if obj.kind in ("sum", "weighted"):
        c = np.concatenate([-(coef @ uw), np.zeros(K + 1)])
        if soft:
            n_extra = K + 1
            c[nx + 1:] = obj.penalty
    elif obj.kind == "max-min":  # tau <= A_k / w_k:  w_k tau - A_k <= 0
        n_extra = 1
        for k in range(K):
            e = np.zeros(K + 1)
            e[0] = uw[k]
            rows.append(np.concatenate([-coef[:, k], e]))
            b_ub.append(0.0)
        c = np.concatenate([np.zeros(nx), [-1.0], np.zeros(K)])
    else:  # proportional: s_k <= ln a + (A_k - a) / a at LOG_CUTS points a per UAV
        n_extra = K + 1
        top = max(float(r.max()), 1e-6)
        now = r[:, 0, :].T @ s  # [K] the current powers' averages: cuts around them
        for k in range(K):
            points = np.geomspace(top * 1e-3, top, 16)
            if now[k] > 0:
                points = np.concatenate([points, now[k] * LOG_CUTS])
            for a in points:
                e = np.zeros(K + 1)
                e[1 + k] = 1.0
                rows.append(np.concatenate([-coef[:, k] / a, e]))
                b_ub.append(np.log(a) - 1.0)
        c = np.concatenate([np.zeros(nx), [0.0], -uw])
    n = nx + K + 1
    a_eq = sp.hstack([a_eq, sp.csr_matrix((M, K + 1))]).tocsr()
    bounds = [(0.0, None)] * nx + [(None, None)] * (K + 1)
    if n_extra == 0:
        bounds[nx:] = [(0.0, 0.0)] * (K + 1)
    elif soft:
        bounds[nx:] = [(0.0, 0.0)] + [(0.0, None)] * K
    import scipy.optimize  # HiGHS; imported here: only the objective stage needs it (~0.3 s)

    res = scipy.optimize.linprog(c, A_ub=np.array(rows) if rows else None, b_ub=np.array(b_ub) if rows else None,
                                 A_eq=a_eq, b_eq=np.ones(M), bounds=bounds, method="highs-ds")
    if res.status != 0 or res.x is None or res.x.size != n:
        return p
    pick = res.x[:nx].reshape(M, C).argmax(axis=1)  # [M]
    pn = powers[np.arange(M), pick, :].T.copy()  # [K, M]
    return pn if value(block, q, pn) > value(block, q, p) else p


__all__ = ["share_power", "candidate_patterns", "ALL_PATTERNS_MAX_K"]
