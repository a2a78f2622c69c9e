"""Power polish: projected-gradient ascent of the exact sum rate in the powers, positions fixed.

Why: the SCA surrogate works in amplitudes a = sqrt(p) and linearises each link's own signal in
a, so a link that should fade (or be switched off) shrinks by a roughly constant factor per SCA
step; that geometric tail is most of the flight-phase iterations. With the trajectory fixed the
power problem is cheap and exact: the constraint set is the box [0, P_max] (projection is a
clip) and the objective separates over slots. So between SCA steps the expansion point's powers
are moved uphill on the TRUE objective; the next convex step then works mostly on the
trajectory. Every accepted move raises its slot's sum rate, so the SCA stays monotone and the
expansion point stays feasible.
"""

from __future__ import annotations

import numpy as np

from tpc import model
from tpc.scenario import Scenario

#: A slot's step is accepted only if it raises that slot's sum rate by more than this (nats,
#: relative), so rounding noise cannot pass for progress.
MIN_GAIN = 1e-13


def _slot_rates(g: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Sum rate per slot in nats, [T], from gains g [j, k, T] (gamma0 / d) and powers p [K, T]."""
    return model.rates_from_received(g * p[:, None, :]).sum(axis=0)


def _gradient(scenario: Scenario, g: np.ndarray, p: np.ndarray) -> np.ndarray:
    """d(sum_k R_k[t]) / d p_j[t] in nats per watt, [K, T]."""
    rx = g * p[:, None, :]
    total = 1.0 + rx.sum(axis=0)  # [k, T]: 1 + signal + interference at BS k
    own = np.einsum("kkt->kt", rx)
    interference = total - own
    off = ~np.eye(scenario.K, dtype=bool)
    # R_k = ln(total_k) - ln(interference_k); p_j enters both, except its own link's interference
    d = g / total[None, :, :] - np.where(off[:, :, None], g / interference[None, :, :], 0.0)
    return d.sum(axis=1)


def polish_power(scenario: Scenario, q: np.ndarray, p: np.ndarray, steps: int) -> np.ndarray:
    """Up to ``steps`` projected-gradient steps on the powers p [K, T] (watts) at fixed positions
    q [3, K, T], each slot with its own step length (doubled after a success, halved until the
    slot's sum rate rises, else the slot stops). Returns powers in [0, P_max] whose per-slot sum
    rate is no lower than p's."""
    p = np.clip(np.asarray(p, dtype=float), 0.0, scenario.p_max_w)
    if steps <= 0 or p.size == 0:
        return p
    g = scenario.gamma0_per_w / model.sq_distances_m2(q, scenario.bs_m)  # [j, k, T]
    f = _slot_rates(g, p)
    grad = _gradient(scenario, g, p)
    # first trial step: the largest gradient entry moves by P_max
    step = scenario.p_max_w / np.maximum(np.abs(grad).max(axis=0), 1e-300)  # [T]
    active = np.ones(p.shape[1], dtype=bool)
    for _ in range(steps):
        trial = np.clip(p + step[None, :] * grad, 0.0, scenario.p_max_w)
        ft = _slot_rates(g, trial)
        moved = np.any(trial != p, axis=0)
        ok = active & moved & (ft > f + MIN_GAIN * np.abs(f))
        p = np.where(ok[None, :], trial, p)
        f = np.where(ok, ft, f)
        step = np.where(ok, 2.0 * step, 0.5 * step)
        active &= moved & (step * np.abs(grad).max(axis=0) > 1e-9 * scenario.p_max_w)
        if not active.any():
            break
        if ok.any():
            grad[:, ok] = _gradient(scenario, g[:, :, ok], p[:, ok])
    return p


#: Up to this many UAVs every on/off pattern is tried (2^K - 1); above it, greedy switch-offs.
EXHAUSTIVE_ON_OFF_MAX_K = 12


def best_on_off(scenario: Scenario, q: np.ndarray) -> tuple[float, np.ndarray]:
    """The binary power allocation (each link at 0 or P_max, at least one on) with the highest
    sum rate at positions q [3, K, 1]: (sum rate in bit/s/Hz, powers [K, 1]). Exhaustive for
    K <= EXHAUSTIVE_ON_OFF_MAX_K; above that, from all on, the best single switch-off is taken
    while it helps. For two links binary power control is the sum-rate optimum (Gjendemsjo et
    al., IEEE Trans. Wireless Commun. 7(5), 2008), which a full-power SCA start can miss."""
    K = scenario.K
    g = scenario.gamma0_per_w / model.sq_distances_m2(q[:, :, :1], scenario.bs_m)  # [j, k, 1]

    def rate(on: np.ndarray) -> np.ndarray:  # on: [K, P] patterns -> [P] sum rates in nats
        return _slot_rates(np.broadcast_to(g, (K, K, on.shape[1])), on * scenario.p_max_w)

    if K <= EXHAUSTIVE_ON_OFF_MAX_K:
        codes = np.arange(1, 2**K)
        on = ((codes[None, :] >> np.arange(K)[:, None]) & 1).astype(float)  # [K, 2^K - 1]
        r = rate(on)
        best = int(np.argmax(r))
        return float(r[best] / np.log(2.0)), on[:, best:best + 1] * scenario.p_max_w
    on = np.ones(K)
    current = float(rate(on[:, None])[0])
    while on.sum() > 1:
        trials = np.repeat(on[:, None], K, axis=1)
        trials[np.arange(K), np.arange(K)] = 0.0  # column i: link i switched off
        live = on > 0
        r = np.where(live, rate(trials), -np.inf)
        i = int(np.argmax(r))
        if not r[i] > current:
            break
        on[i], current = 0.0, float(r[i])
    return current / np.log(2.0), on[:, None] * scenario.p_max_w
