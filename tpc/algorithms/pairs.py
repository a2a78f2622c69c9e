"""Pair pruning (issue 16): which separation rows a block's SCA step needs at all.

Within a block, free slot i (0-based) is at most ``left_steps + i`` transitions after the left
anchor and ``(M - 1 - i) + right_steps`` before the right anchor. Every point a step can return
that also passes the exact checker moves at most (1 + check_tol) V_L T_s per transition
horizontally and within [-V_D, V_A] (1 + check_tol) T_s vertically, so UAV k's position at slot i
lies in

    D_k(i) x Z_k(i):  a disc of radius r around each anchor's (x, y) (both discs contain it), and
                      an altitude interval (both anchors' vertical reach, intersected with the
                      altitude band).

For two UAVs j, k: ||q_j - q_k||^2 = ||h_j - h_k||^2 + (z_j - z_k)^2 >= dh^2 + dz^2, with
dh = max(0, max over the anchor choices (a, b) of ||c_j^a - c_k^b|| - r_j^a - r_k^b) (each choice
is a lower bound on the horizontal distance of any two points of those discs) and dz the gap
between the altitude intervals. When that bound exceeds d_min (1 + margin) at every free slot of
the block, no such step can bring the pair within d_min, and the pair's rows are left out
(model §6b gives the argument in full). The step is still run through the exact checker, so a
wrong bound could only cost a rejected step, never an infeasible iterate.

Working sets (:func:`working_rows`) are the other way to build fewer rows: a guess of the rows a
step needs, from the previous step's moves, made exact by :func:`tpc.conic.step_solver.solve_working_set`,
which adds every row the solution violates and solves again (model §6c).
"""

from __future__ import annotations

import numpy as np

from tpc.model.block import Block
from tpc.model.settings import Settings


def slot_distance_bound_m(block: Block, check_tol: float) -> np.ndarray:
    """[P, M] lower bound on ||q_j[i] - q_k[i]|| (metres) over every step result that passes the
    exact checker, for the P = K (K - 1) / 2 pairs j < k in np.triu_indices order."""
    sc = block.scenario
    K, M = sc.K, block.M
    j, k = np.triu_indices(K, 1)
    grow = 1.0 + check_tol
    i = np.arange(M, dtype=float)
    n_left = block.left_steps + i  # transitions from the left anchor to free slot i
    step_l = sc.v_level_mps * sc.slot_s * grow
    step_up, step_down = sc.v_ascend_mps * sc.slot_s * grow, sc.v_descend_mps * sc.slot_s * grow
    centres = [block.left]  # [3, K] each
    radii = [np.broadcast_to(step_l * n_left, (K, M))]
    z_lo = np.maximum(sc.h_min_m - check_tol * sc.h_max_m, block.left[2][:, None] - step_down * n_left[None, :])
    z_hi = np.minimum(sc.h_max_m * (1.0 + check_tol), block.left[2][:, None] + step_up * n_left[None, :])
    if block.right is not None:
        n_right = (M - 1 - i) + block.right_steps
        centres.append(block.right)
        radii.append(np.broadcast_to(step_l * n_right, (K, M)))
        # z_i -> z_right takes n_right transitions: z_i in [z_r - V_A T n, z_r + V_D T n]
        z_lo = np.maximum(z_lo, block.right[2][:, None] - step_up * n_right[None, :])
        z_hi = np.minimum(z_hi, block.right[2][:, None] + step_down * n_right[None, :])
    dh = np.zeros((j.size, M))
    for ca, ra in zip(centres, radii):
        for cb, rb in zip(centres, radii):
            gap = np.linalg.norm(ca[0:2, j] - cb[0:2, k], axis=0)[:, None] - ra[j] - rb[k]  # [P, M]
            dh = np.maximum(dh, gap)
    dz = np.maximum(0.0, np.maximum(z_lo[j] - z_hi[k], z_lo[k] - z_hi[j]))
    return np.sqrt(dh**2 + dz**2)


def prune_pairs(block: Block, settings: Settings) -> np.ndarray:
    """[P', 2] the pairs (j < k) whose separation rows a step on ``block`` needs: those whose
    distance bound (:func:`slot_distance_bound_m`) is at most d_min (1 + margin) at some free
    slot. The others cannot come within d_min in any step result the exact checker accepts."""
    sc = block.scenario
    j, k = np.triu_indices(sc.K, 1)
    if block.M == 0 or j.size == 0:
        return np.zeros((0, 2), dtype=int)
    bound = slot_distance_bound_m(block, settings.check_tol)
    need = np.any(bound <= sc.d_min_m * (1.0 + settings.margin) * (1.0 + 1e-9), axis=1)
    return np.column_stack([j[need], k[need]]).astype(int)


#: A working set (:func:`working_rows`) holds the (pair, slot)s within d_min (1 + margin) plus
#: this many times the two UAVs' largest moves, in the previous step, over the slot and its
#: WORKING_SET_WINDOW neighbours on either side.
WORKING_SET_SAFETY = 2.0
WORKING_SET_WINDOW = 2


def largest_moves(dq: np.ndarray) -> np.ndarray:
    """[K, M] m: each UAV's largest move over each slot and its WORKING_SET_WINDOW neighbours on
    either side, from a displacement dq [3, K, M]."""
    move = np.linalg.norm(dq, axis=0)  # [K, M]
    out = move.copy()
    for s in range(1, WORKING_SET_WINDOW + 1):
        out[:, s:] = np.maximum(out[:, s:], move[:, :-s])
        out[:, :-s] = np.maximum(out[:, :-s], move[:, s:])
    return out


def working_rows(block: Block, q_bar: np.ndarray, settings: Settings, reach: np.ndarray | None) -> np.ndarray | None:
    """[P, M] bool over the block's pairs (:meth:`Block.pair_index`) and slots: the separation
    rows a step expanded at q_bar [3, K, M] starts with, those of the (pair, slot)s at most
    d_min (1 + margin) + WORKING_SET_SAFETY (reach_j + reach_k) apart, ``reach`` [K, M] m being
    how far each UAV moved near that slot in the previous step (:func:`largest_moves`); None
    (every row) without a previous step. A guess only: :func:`tpc.conic.step_solver.solve_working_set` adds
    every row the solution violates and solves again."""
    if reach is None:
        return None
    sc = block.scenario
    j, k = block.pair_index()
    dist = np.linalg.norm(q_bar[:, k, :] - q_bar[:, j, :], axis=0)  # [P, M] m
    return dist <= sc.d_min_m * (1.0 + settings.margin) + WORKING_SET_SAFETY * (reach[j] + reach[k])
