"""Detours for silent links: a move the SCA cannot make by itself.

Where a link is silent (a_k = 0), the surrogate gives its UAV's position no gradient: the UAV's
own rate does not depend on where it is, and, silent, it interferes with nobody. The interior-
point solver then places it by its tie-break, anywhere feasible, and the SCA can never find out
that the link would be worth switching on somewhere else. On seed-k4 the sum-rate optimum
silences UAV 2 at the hover, and the best answer known (IPOPT) turns it on for a few slots
mid-flight near its own BS, while the UAV that passes there (UAV 4) is silent.

The move: for a UAV silent at the hover slot, replace its flight from slot n0 on by a straight
full-speed flight to above its own BS at H_min (then waiting there), for n0 on a grid; keep
the detour whose exact objective, after the per-slot power pass, is highest among those that
satisfy every constraint exactly. The caller restarts the SCA from it. Every candidate is
checked before it is scored, so the move returns only feasible points, and it returns one only
when it raises the true objective.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tpc.model import channel
from tpc.model import rates as model
from tpc.algorithms.power import allocate_power
from tpc.model.block import Block
from tpc.model.scenario import Scenario

#: Relative margin by which a detour stays inside the speed and altitude limits (so the convex
#: subproblems, which tighten the limits by Settings.margin, accept it as it is).
DETOUR_MARGIN = 1e-5

#: Projected-gradient steps of the screening power pass while detours are compared (the winner
#: gets the full per-slot allocation).
SCREEN_STEPS = 30

#: Stop scanning later departures after this many in a row that do not beat the best so far.
PATIENCE = 3


@dataclasses.dataclass
class Detour:
    """A feasible detour and what it is worth."""

    uav: int  # 0-based
    depart_slot: int  # index into the block's free slots where the straight flight starts
    q: np.ndarray  # [3, K, M]
    p: np.ndarray  # [K, M]
    objective: float  # block objective (bit/s/Hz, weighted sum over the free slots)


def straight_path(scenario: Scenario, start: np.ndarray, target: np.ndarray, n: int) -> np.ndarray:
    """[3, n]: from ``start`` [3] toward ``target`` [3], each slot at most (1 - DETOUR_MARGIN) of
    the level and vertical speed limits, then waiting at the target."""
    vxy = scenario.v_level_mps * scenario.slot_s * (1 - DETOUR_MARGIN)
    up = scenario.v_ascend_mps * scenario.slot_s * (1 - DETOUR_MARGIN)
    down = scenario.v_descend_mps * scenario.slot_s * (1 - DETOUR_MARGIN)
    out = np.empty((3, n))
    cur = np.asarray(start, dtype=float).copy()
    for i in range(n):
        dxy = target[:2] - cur[:2]
        dist = float(np.hypot(*dxy))
        cur[:2] = target[:2] if dist <= vxy else cur[:2] + dxy * (vxy / dist)
        cur[2] += float(np.clip(target[2] - cur[2], -down, up))
        out[:, i] = cur
    return out


def screen_power(scenario: Scenario, q: np.ndarray, p: np.ndarray, uav: int) -> np.ndarray:
    """A cheap power pass for comparing detours of ``uav``: per slot the better of the current
    powers p [K, T] with that UAV off and with it at P_max, each after SCREEN_STEPS projected-
    gradient steps (positions q [3, K, T]); never below p in any slot. The question a detour asks
    is whether that one link is worth switching on along the new path; the full allocation
    (every on/off pattern) is left to the winner."""
    from tpc.algorithms.power import slot_rates, polish_power

    K, T = p.shape
    off, on = p.copy(), p.copy()
    off[uav], on[uav] = 0.0, scenario.p_max_w
    cand = np.concatenate([p, off, on], axis=1)  # [K, 3T]
    qq = np.concatenate([q, q, q], axis=2)
    pol = polish_power(scenario, qq, cand, SCREEN_STEPS)
    g = channel.gains_per_w(scenario, qq)
    r = slot_rates(g, pol).reshape(3, T)
    best = np.argmax(r, axis=0)  # ties keep the current powers
    return pol.reshape(K, 3, T)[:, best, np.arange(T)]


def best_detour(block: Block, q: np.ndarray, p: np.ndarray, uav: int, current: float, *,
                stride: int = 3) -> Detour | None:
    """The best feasible detour of ``uav`` (module docstring) on a block without a right anchor
    (slots 1..M, the last the hover slot), from the iterate (q [3, K, M], p [K, M]) whose block
    objective is ``current``; None when no detour is feasible and better."""
    from tpc.algorithms.sca import block_objective, block_worst_residual

    sc = block.scenario
    M = block.M
    w = block.w()
    h = block.left[2, uav] if sc.level_flight else sc.h_min_m + DETOUR_MARGIN * sc.h_max_m
    target = np.array([sc.bs_m[uav, 0], sc.bs_m[uav, 1], h])
    tail = np.cumsum((w * model.sum_rate_bps_hz(sc, q, p))[::-1])[::-1]  # [M] objective of slots n0..M-1
    best: Detour | None = None
    misses = 0
    for n0 in range(0, M, stride):
        left = block.left[:, uav] if n0 == 0 else q[:, uav, n0 - 1]
        trial = q.copy()
        trial[:, uav, n0:] = straight_path(sc, left, target, M - n0)
        if block_worst_residual(block, trial, p) > 0.0:
            continue
        # only slots n0.. change: score them alone (the power pass separates over slots)
        pt = p.copy()
        pt[:, n0:] = screen_power(sc, trial[:, :, n0:], p[:, n0:], uav)
        f = current - tail[n0] + float(np.dot(w[n0:], model.sum_rate_bps_hz(sc, trial[:, :, n0:], pt[:, n0:])))
        if f > (current if best is None else best.objective):
            best, misses = Detour(uav, n0, trial, pt, f), 0
        else:
            misses += 1
            if best is not None and misses >= PATIENCE:
                break
    if best is None:
        return None
    best.p = allocate_power(sc, best.q, best.p)
    best.objective = block_objective(block, best.q, best.p)
    return best if best.objective > current else None  # the screening estimate was optimistic


__all__ = ["best_detour", "straight_path", "Detour"]
