"""Issue 26, item 3 (cheaper SCA steps), change 1: the power pass's projected-gradient polish keeps
the slots still moving packed (gathered once per repack, not every step) and reuses a step's trial
SNRs for the gradient, with the same numbers as the plain form, bit for bit (the ``pipeline`` and
``seed`` schemes' power allocations may not move)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import tiny
from tpc.model import channel
from tpc.algorithms import power
from tpc.algorithms.power import MIN_GAIN, _binary_candidates, slot_rates


def _gradient(sc, g, p):
    """The gradient as it stood before (commit 1b019af), d(sum_k R_k) / d p_j [K, T]."""
    rx = g * p[:, None, :]
    total = 1.0 + rx.sum(axis=0)
    own = np.einsum("kkt->kt", rx)
    interference = total - own
    off = ~np.eye(sc.K, dtype=bool)
    lost = interference < 0.5
    if lost.any():
        interference = np.where(lost, 1.0 + np.where(off[:, :, None], rx, 0.0).sum(axis=0), interference)
    d = g / total[None, :, :] - np.where(off[:, :, None], g / interference[None, :, :], 0.0)
    return d.sum(axis=1)


def _plain_polish(sc, q, p, steps):
    """The polish as it stood before (commit 1b019af): every step gathers the moving slots' gains
    and recomputes the accepted slots' gradients from their powers."""
    p = np.clip(np.asarray(p, dtype=float), 0.0, sc.p_max_w)
    g = channel.gains_per_w(sc, q)
    f = slot_rates(g, p)
    grad = _gradient(sc, g, p)
    step = sc.p_max_w / np.maximum(np.abs(grad).max(axis=0), 1e-300)
    live = np.arange(p.shape[1])
    for _ in range(steps):
        gl, pl, sl = grad[:, live], p[:, live], step[live]
        trial = np.clip(pl + sl[None, :] * gl, 0.0, sc.p_max_w)
        ft = slot_rates(g[:, :, live], trial)
        moved = np.any(trial != pl, axis=0)
        ok = moved & (ft > f[live] + MIN_GAIN * np.abs(f[live]))
        idx = live[ok]
        p[:, idx] = trial[:, ok]
        f[idx] = ft[ok]
        step[live] = np.where(ok, 2.0 * sl, 0.5 * sl)
        if idx.size:
            grad[:, idx] = _gradient(sc, g[:, :, idx], p[:, idx])
        keep = moved & (step[live] * np.abs(grad[:, live]).max(axis=0) > 1e-9 * sc.p_max_w)
        live = live[keep]
        if live.size == 0:
            break
    return p


def _plain_allocate(sc, q, p, patterns=power.POLISHED_PATTERNS, steps=power.ALLOCATION_POLISH_STEPS):
    """allocate_power as it stood before, on :func:`_plain_polish` (positions broadcast per candidate)."""
    p = np.clip(np.asarray(p, dtype=float), 0.0, sc.p_max_w)
    K, T = p.shape
    g = channel.gains_per_w(sc, q)
    on = _binary_candidates(sc, g, patterns)
    C = on.shape[1]
    flat = np.concatenate([p[:, None, :], on * sc.p_max_w], axis=1).reshape(K, (C + 1) * T)
    qq = np.broadcast_to(q[:, :, None, :], (3, K, C + 1, T)).reshape(3, K, (C + 1) * T)
    polished = _plain_polish(sc, qq, flat, steps)
    gg = np.broadcast_to(g[:, :, None, :], (K, K, C + 1, T)).reshape(K, K, (C + 1) * T)
    r = slot_rates(gg, polished).reshape(C + 1, T)
    best = np.argmax(r, axis=0)
    out = polished.reshape(K, C + 1, T)[:, best, np.arange(T)]
    return np.where((r[best, np.arange(T)] >= slot_rates(g, p))[None, :], out, p)


def _layout(K, T, seed):
    """A K-UAV scenario whose BSs sit 60-300 m apart and positions q [3, K, T] scattered over them
    (strong and weak links, some slots where switching a link off pays)."""
    rng = np.random.default_rng(seed)
    sc = tiny(K=K, N=max(T, 2), spacing=90.0)
    q = np.concatenate([rng.uniform(-50.0, 90.0 * K, (2, K, T)), rng.uniform(100.0, 200.0, (1, K, T))])
    p = rng.uniform(0.0, 1.0, (K, T)) * sc.p_max_w
    return sc, q, p


@pytest.mark.parametrize("K,T,seed", [(2, 7, 1), (3, 11, 2), (4, 23, 3), (8, 9, 4), (9, 5, 5)])
def test_packed_polish_is_the_plain_polish_bit_for_bit(K, T, seed):
    """The packed polish (tpc.algorithms.power._polish, through polish_power) returns exactly the
    plain form's powers, including K >= 8 (where numpy's sums over the UAV axis depend on the
    arrays' memory order) and slots that stop at different steps (repacking)."""
    sc, q, p = _layout(K, T, seed)
    for steps in (1, 7, 200):
        assert np.array_equal(power.polish_power(sc, q, p, steps), _plain_polish(sc, q, p.copy(), steps))


@pytest.mark.parametrize("K,T,seed", [(2, 6, 11), (4, 9, 12), (8, 4, 13)])
def test_allocation_is_the_plain_allocation_bit_for_bit(K, T, seed):
    """allocate_power (the power pass of every scheme) polishes its candidates from the gains
    directly and gives the plain form's allocation, bit for bit."""
    sc, q, p = _layout(K, T, seed)
    assert np.array_equal(power.allocate_power(sc, q, p), _plain_allocate(sc, q, p))


def test_gradient_from_trial_snrs_is_the_gradient():
    """_gradient_rx (the gradient from a step's trial SNRs, fewer temporaries) and power._gradient
    are the plain gradient, bit for bit."""
    sc, q, p = _layout(5, 13, 21)
    g = channel.gains_per_w(sc, q)
    rx = g * p[:, None, :]
    assert np.array_equal(power._gradient_rx(g, rx, ~np.eye(5, dtype=bool)), _gradient(sc, g, p))
    assert np.array_equal(power._gradient(sc, g, p), _gradient(sc, g, p))
