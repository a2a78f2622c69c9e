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

from tpc.model import channel
from tpc.model import rates as model
from tpc.model.scenario import Scenario

#: A slot's step is accepted only if it raises that slot's sum rate by more than this (nats,
#: relative), so rounding noise cannot pass for progress.
MIN_GAIN = 1e-13


def slot_rates(g: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Sum rate per slot in nats, [T], from gains g [j, k, T] (gamma0 / d) and powers p [K, T]."""
    return model.rates_from_received(g * p[:, None, :]).sum(axis=0)


def _gradient(scenario: Scenario, g: np.ndarray, p: np.ndarray) -> np.ndarray:
    """d(sum_k R_k[t]) / d p_j[t] in nats per watt, [K, T]."""
    return _gradient_rx(g, g * p[:, None, :], ~np.eye(scenario.K, dtype=bool))


def _gradient_rx(g: np.ndarray, rx: np.ndarray, off: np.ndarray) -> np.ndarray:
    """:func:`_gradient` from the received SNRs rx = g * p [j, k, T] already formed; ``off`` [K, K]
    is True off the diagonal. The same arithmetic as :func:`_gradient`, with fewer temporaries
    (a masked quotient is the quotient times 0 or 1: the quotients are finite)."""
    total = rx.sum(axis=0)
    total += 1.0  # [k, T]: 1 + signal + interference at BS k
    own = np.einsum("kkt->kt", rx)
    interference = total - own
    lost = interference < 0.5  # >= 1 in exact arithmetic (noise); cancelled when own >> 1e15
    if lost.any():
        interference = np.where(lost, 1.0 + np.where(off[:, :, None], rx, 0.0).sum(axis=0), interference)
    # R_k = ln(total_k) - ln(interference_k); p_j enters both, except its own link's interference
    d = g / total[None, :, :]
    e = g / interference[None, :, :]
    e *= off[:, :, None]
    d -= e
    return d.sum(axis=1)


def polish_power(scenario: Scenario, q: np.ndarray, p: np.ndarray, steps: int) -> np.ndarray:
    """Up to ``steps`` projected-gradient steps on the powers p [K, T] (watts) at fixed positions
    q [3, K, T], each slot with its own step length (doubled after a success, halved until the
    slot's sum rate rises, else the slot stops). Returns powers in [0, P_max] whose per-slot sum
    rate is no lower than p's."""
    p = np.clip(np.asarray(p, dtype=float), 0.0, scenario.p_max_w)
    if steps <= 0 or p.size == 0:
        return p
    g = channel.gains_per_w(scenario, q)  # [j, k, T]
    return _polish(scenario, g, p, steps)[0]


def _polish(scenario: Scenario, g: np.ndarray, p: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`polish_power` from the gains g [j, k, T] (gamma0 / d) and clipped powers p [K, T]
    (written in place): (the powers [K, T], their per-slot sum rates [T] in nats).

    Every slot's arithmetic is its own (elementwise, or reductions over the UAV axes alone), so the
    slots still moving are kept packed in arrays of their own, repacked only when some stop: the
    same numbers as one pass over every slot per step, without gathering the gains each step. A
    step's trial SNRs g * p give both its sum rates and, where it is accepted, the new gradient."""
    pm = scenario.p_max_w
    off = ~np.eye(scenario.K, dtype=bool)
    f = slot_rates(g, p)
    grad = _gradient(scenario, g, p)
    # first trial step: the largest gradient entry moves by P_max
    step = pm / np.maximum(np.abs(grad).max(axis=0), 1e-300)  # [T]
    live = np.arange(p.shape[1])  # slots still moving; the packed arrays below hold these alone
    gl, pl, fl, gradl, sl = g, p.copy(), f.copy(), grad, step
    for _ in range(steps):
        trial = np.clip(pl + sl[None, :] * gradl, 0.0, pm)
        rx = gl * trial[:, None, :]  # [j, k, L]
        ft = model.rates_from_received(rx).sum(axis=0)
        moved = np.any(trial != pl, axis=0)
        ok = moved & (ft > fl + MIN_GAIN * np.abs(fl))
        if ok.any():
            pl[:, ok] = trial[:, ok]
            fl[ok] = ft[ok]
            gradl[:, ok] = _gradient_rx(gl[:, :, ok], rx[:, :, ok], off)
        sl = np.where(ok, 2.0 * sl, 0.5 * sl)
        keep = moved & (sl * np.abs(gradl).max(axis=0) > 1e-9 * pm)
        if not keep.all():
            gone = ~keep
            p[:, live[gone]] = pl[:, gone]
            f[live[gone]] = fl[gone]
            live = live[keep]
            if live.size == 0:
                return p, f
            gl, pl, fl, gradl, sl = gl[:, :, keep], pl[:, keep], fl[keep], gradl[:, keep], sl[keep]
    p[:, live] = pl
    f[live] = fl
    return p, f


#: Up to this many UAVs every on/off pattern is tried (2^K - 1); above it, greedy switch-offs.
EXHAUSTIVE_ON_OFF_MAX_K = 12


def best_on_off(scenario: Scenario, q: np.ndarray) -> tuple[float, np.ndarray]:
    """The binary power allocation (each link at 0 or P_max, at least one on) with the highest
    sum rate at positions q [3, K, 1]: (sum rate in bit/s/Hz, powers [K, 1]). Exhaustive for
    K <= EXHAUSTIVE_ON_OFF_MAX_K; above that, from all on, the best single switch-off is taken
    while it helps. For two links binary power control is the sum-rate optimum (Gjendemsjo et
    al., IEEE Trans. Wireless Commun. 7(5), 2008), which a full-power SCA start can miss."""
    K = scenario.K
    g = channel.gains_per_w(scenario, q[:, :, :1])  # [j, k, 1]

    def rate(on: np.ndarray) -> np.ndarray:  # on: [K, P] patterns -> [P] sum rates in nats
        return slot_rates(np.broadcast_to(g, (K, K, on.shape[1])), on * scenario.p_max_w)

    if K <= EXHAUSTIVE_ON_OFF_MAX_K:
        on = _patterns(K)  # [K, 2^K - 1]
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


# ---- per-slot power allocation at fixed positions ------------------------------------------------

#: Binary patterns polished per slot (the best ones by their binary sum rate); all of them for
#: K <= 5 (at most 31), so small problems are searched from every vertex of the power box.
POLISHED_PATTERNS = 32

#: Projected-gradient steps per candidate in :func:`allocate_power`.
ALLOCATION_POLISH_STEPS = 200


def _patterns(K: int) -> np.ndarray:
    """[K, 2^K - 1] every on/off pattern with at least one link on (bit i of code = link i)."""
    codes = np.arange(1, 2**K)
    return ((codes[None, :] >> np.arange(K)[:, None]) & 1).astype(float)


def _binary_candidates(scenario: Scenario, g: np.ndarray, keep: int) -> np.ndarray:
    """[K, keep, T] 0/1 patterns: per slot the ``keep`` best by binary sum rate. Exhaustive for
    K <= EXHAUSTIVE_ON_OFF_MAX_K (in chunks of patterns, to bound memory); above it a greedy
    switch-off from all on followed by single-link flips while they help (one pattern, repeated)."""
    K, T = scenario.K, g.shape[2]
    pm = scenario.p_max_w
    if K <= EXHAUSTIVE_ON_OFF_MAX_K:
        on = _patterns(K)  # [K, P]
        P = on.shape[1]
        rates = np.empty((P, T))
        chunk = max(1, int(2e7 // max(1, K * K * T)))
        for s in range(0, P, chunk):
            o = on[:, s:s + chunk]  # [K, c]
            rx = g[:, :, None, :] * (o[:, None, :, None] * pm)  # [j, k, c, T]
            c = o.shape[1]
            rates[s:s + c] = model.rates_from_received(rx.reshape(K, K, c * T)).sum(axis=0).reshape(c, T)
        keep = min(keep, P)
        top = np.argsort(-rates, axis=0, kind="stable")[:keep]  # [keep, T]
        return on[:, top]  # [K, keep, T]
    on = np.ones((K, T))
    cur = slot_rates(g, on * pm)
    idx = np.arange(K)
    off = ~np.eye(K, dtype=bool)
    while True:  # best single flip per slot while it helps (starts with switch-offs from all on)
        # every flip at once: flipping link i changes UAV i's terms only, so the trial's own
        # signal and interference at each BS k are the current ones plus that change ([i, k, T])
        rx = g * (on * pm)[:, None, :]  # [j, k, T]
        own = rx[idx, idx, :]  # [k, T]
        interference = np.where(off[:, :, None], rx, 0.0).sum(axis=0)  # [k, T]
        delta = (1.0 - 2.0 * on) * pm  # [i, T] power change of flipping link i
        d_rx = g * delta[:, None, :]  # [i, k, T]
        own_t = own[None, :, :] + np.where(~off[:, :, None], d_rx, 0.0)
        int_t = interference[None, :, :] + np.where(off[:, :, None], d_rx, 0.0)
        r = np.log1p(np.clip(own_t, 0.0, None) / (1.0 + np.clip(int_t, 0.0, None))).sum(axis=1)  # [i, T]
        valid = (on.sum(axis=0)[None, :] + (1.0 - 2.0 * on)) > 0  # [i, T] at least one link stays on
        r = np.where(valid, r, -np.inf)
        best = np.argmax(r, axis=0)
        gain = r[best, np.arange(T)] > cur * (1.0 + 1e-12)
        if not gain.any():
            break
        cols = np.flatnonzero(gain)
        on[best[cols], cols] = 1.0 - on[best[cols], cols]
        cur = np.where(gain, r[best, np.arange(T)], cur)
    return on[:, None, :]


def allocate_power(scenario: Scenario, q: np.ndarray, p: np.ndarray, *,
                   patterns: int = POLISHED_PATTERNS, steps: int = ALLOCATION_POLISH_STEPS) -> np.ndarray:
    """Sum-rate power allocation per slot at fixed positions, all slots at once.

    With positions q [3, K, T] fixed the problem separates over slots: each is the K-link
    sum-rate maximisation over the box [0, P_max]^K. Candidates per slot: the current powers
    p [K, T] and the ``patterns`` best on/off patterns (every pattern is scored for
    K <= EXHAUSTIVE_ON_OFF_MAX_K; a greedy flip search above), each followed by ``steps``
    projected-gradient steps on the exact sum rate (:func:`polish_power`). Returns, per slot, the
    best candidate: watts [K, T] whose sum rate is never below p's in any slot (p itself is a
    candidate and the polish only accepts gains). For K = 2 the binary optimum is the global one
    (Gjendemsjo et al. 2008), and it is among the candidates.
    """
    p = np.clip(np.asarray(p, dtype=float), 0.0, scenario.p_max_w)
    K, T = p.shape
    if T == 0:
        return p
    g = channel.gains_per_w(scenario, q)  # [j, k, T]
    on = _binary_candidates(scenario, g, patterns)  # [K, C, T]
    C = on.shape[1]
    cand = np.concatenate([p[:, None, :], on * scenario.p_max_w], axis=1)  # [K, C + 1, T]
    flat = cand.reshape(K, (C + 1) * T)
    gg = np.broadcast_to(g[:, :, None, :], (K, K, C + 1, T)).reshape(K, K, (C + 1) * T)
    polished = _polish(scenario, gg, flat, steps)[0] if steps > 0 else flat  # [K, (C + 1) T]
    r = slot_rates(gg, polished).reshape(C + 1, T)
    best = np.argmax(r, axis=0)  # ties keep the earliest: the current powers first
    out = polished.reshape(K, C + 1, T)[:, best, np.arange(T)]
    base = slot_rates(g, p)
    return np.where((r[best, np.arange(T)] >= base)[None, :], out, p)


def top_on_off(scenario: Scenario, q: np.ndarray, n: int) -> list[np.ndarray]:
    """The ``n`` best binary power allocations at positions q [3, K, 1] by sum rate, best first:
    a list of powers [K, 1] in watts (0 or P_max). The first is :func:`best_on_off`'s for
    K <= EXHAUSTIVE_ON_OFF_MAX_K; above it only the greedy pattern is returned."""
    if scenario.K > EXHAUSTIVE_ON_OFF_MAX_K or n <= 1:
        return [best_on_off(scenario, q)[1]]
    g = channel.gains_per_w(scenario, q[:, :, :1])  # [j, k, 1]
    on = _binary_candidates(scenario, g, n)  # [K, n, 1]
    return [on[:, i, :] * scenario.p_max_w for i in range(on.shape[1])]
