"""Errata of the seed report and its authors' code that a test can demonstrate (REPLICATION.md).

Each test of an error evaluates the seed's printed form and shows that it fails, beside the
corrected form passing (replication/errata.py names the tests; the rows are named here by what
they are about, since their numbers move when rows are added)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.helpers import REPO_ROOT, hover_at_start, objective, seed_k4, tiny
from tpc.model import channel
from tpc.model import rates as model
from tpc.algorithms.initial import layered_path
from tpc.algorithms.slots import lower_bound_m, slots_needed
from tpc.model.checker import check
from tpc.conic.cvxpy_backend import linearised_separation_m2, surrogate_rates_nats
from tpc.algorithms.assembly import mirror_better_half


def test_linearisation_without_the_norm_term_admits_collisions():
    """Errata, authors' code (eq. 17): their `simulation/run2.py` uses 2 (q_bar_k - q_bar_j)^T
    (q_k - q_j) >= d_min^2, dropping -||q_bar_k - q_bar_j||^2. At q = q_bar with the UAVs 15 m apart (< d_min = 20 m) that
    constraint holds (2 * 225 = 450 >= 400), so it admits collisions; eq. 17 as printed rejects it."""
    d_min = 20.0
    q = np.zeros((3, 2, 1))
    q[0, 1, 0] = 15.0
    j, k = 0, 1
    db = q[:, k, 0] - q[:, j, 0]
    code_lhs = 2.0 * db @ (q[:, k, 0] - q[:, j, 0])
    assert code_lhs >= d_min**2  # the code's constraint is satisfied ...
    assert np.linalg.norm(db) < d_min  # ... by a colliding pair
    assert linearised_separation_m2(q, q)[0, 0] < d_min**2  # eq. 17 rejects it


def test_hover_problem_is_not_concave():
    """Errata, section V.B: problem (10) is not convex. Along UAV 1's hover position (others fixed at their
    BSs at P_max) the sum rate at the midpoint of two feasible points is below the chord."""
    sc = seed_k4()
    q = sc.bs_m.T.copy()[:, :, None]
    q[2] = sc.h_min_m
    p = np.full((sc.K, 1), sc.p_max_w)
    vals = []
    for dx in (300.0, 900.0, 600.0):
        qq = q.copy()
        qq[0, 0, 0] = sc.bs_m[0, 0] + dx
        vals.append(model.sum_rate_bps_hz(sc, qq, p)[0])
    assert vals[2] < (vals[0] + vals[1]) / 2


coord = st.floats(-400.0, 400.0, allow_nan=False)


@given(st.tuples(coord, coord, st.floats(100.0, 200.0)))
def test_closed_form_m_l_is_the_relaxed_minimum(target):
    """Errata, section III (improvement): no bisection is needed for the collision-free relaxation of (12). With m_k
    steps the straight full-speed path (layered_path) reaches the target within the limits,
    and with m_k - 1 steps the level or vertical distance exceeds what the limits allow."""
    sc = tiny(K=1, N=401, z=150.0)
    q_h = np.array(target, dtype=float)[:, None]
    m = int(slots_needed(sc, q_h)[0])
    assert lower_bound_m(sc, q_h) == m
    path = layered_path(sc, q_h, m, None)
    res = model.residuals(sc, path, None, free_slots=slice(1, m))
    assert max(res.speed_level, res.speed_vertical, res.altitude) <= 1e-9
    if m > 1:
        ts = sc.slot_s
        start = sc.uav_start_m[0]
        dxy = np.linalg.norm(q_h[0:2, 0] - start[0:2])
        dz = q_h[2, 0] - start[2]
        fits = (dxy <= sc.v_level_mps * ts * (m - 1) * (1 + 1e-9)
                and -sc.v_descend_mps * ts * (m - 1) * (1 + 1e-9) <= dz <= sc.v_ascend_mps * ts * (m - 1) * (1 + 1e-9))
        assert not fits


# ---- the seed's printed forms, evaluated: each fails where the corrected form holds ------------

def _printed_rates_nats(q, a, gamma0, bs_m, reading):
    """Eqs. (13c) and (14) as printed: R_k = ln(1 + g sum_j a[k,j]^2 / d_jk) - ln(1 + g sum_{j!=k}
    a[k,j]^2 / d_jk). ``reading`` "own": a[k,j] is UAV k's amplitude in the same slot (the index j
    dropped); "matrix": a[k,j] is element (k, j) of the amplitude matrix [K, T] (UAV k in slot j)."""
    d = channel.sq_distances_m2(q, bs_m)  # [j, k, T]
    K, T = a.shape
    amp = np.empty((K, K, T))  # amp[j, k, t] = the printed a[k, j] in slot t
    for k in range(K):
        for j in range(K):
            amp[j, k] = a[k] if reading == "own" else a[k, j]
    off = ~np.eye(K, dtype=bool)[:, :, None]
    total = 1.0 + gamma0 * np.sum(amp**2 / d, axis=0)
    interf = 1.0 + gamma0 * np.sum(np.where(off, amp**2 / d, 0.0), axis=0)
    return np.log(total) - np.log(interf)


@pytest.mark.parametrize("reading", ["own", "matrix"])
def test_printed_interference_ignores_the_other_uavs(reading):
    """Errata, eqs. 13c/13d/14: read as printed, the interference I_k (13c and 13d print a_[k,n],
    the reading "own"; (14) prints a[k,j], the reading "matrix") and the rate (14) of UAV k depend
    on UAV k's amplitudes only: raising another UAV's power leaves the printed rate unchanged, while
    the true rate (model §3) falls. With a_j in place of a[k,j] the formula is the true rate."""
    sc = seed_k4()
    K = sc.K
    q = np.repeat(sc.bs_m.T[:, :, None], K, axis=2).copy()  # [3, K, K]: slots 0..K-1
    q[2] = sc.h_min_m
    a = np.full((K, K), 0.5)
    louder = a.copy()
    louder[1:, 0] = 1.0  # UAVs 2..K louder in slot 0; UAV 1's row unchanged
    printed = _printed_rates_nats(q, a, sc.gamma0_per_w, sc.bs_m, reading)[0, 0]
    printed_louder = _printed_rates_nats(q, louder, sc.gamma0_per_w, sc.bs_m, reading)[0, 0]
    true = model.rates_nats(q, a**2, sc.gamma0_per_w, sc.bs_m)[0, 0]
    true_louder = model.rates_nats(q, louder**2, sc.gamma0_per_w, sc.bs_m)[0, 0]
    assert printed_louder == printed  # the printed form does not see the interferers' powers
    assert true_louder < true * (1 - 1e-3)  # the true rate does
    # corrected (a_j): the printed structure with the right index is the true rate
    d = channel.sq_distances_m2(q, sc.bs_m)
    off = ~np.eye(K, dtype=bool)[:, :, None]
    fixed = (np.log1p(sc.gamma0_per_w * np.sum((a**2)[:, None, :] / d, axis=0))
             - np.log1p(sc.gamma0_per_w * np.sum(np.where(off, (a**2)[:, None, :] / d, 0.0), axis=0)))
    np.testing.assert_allclose(fixed, model.rates_nats(q, a**2, sc.gamma0_per_w, sc.bs_m), rtol=1e-12)


def _eq16(q, a, qb, ab, gamma0, bs_m, printed_first=False, printed_last=False):
    """Eq. (16) in NumPy; ``printed_first``: its first term with a_bar[k,j] read as a_bar_k (as
    printed) in place of a_bar_j; ``printed_last``: its last term with the printed numerator
    a_[j,k,n] + 2 (q_bar_j - s_k)^T (q_j - q_bar_j), a_[j,k,n] read as a_j, in place of a_j^2.
    Both off: the corrected surrogate (model §4)."""
    d_bar = channel.sq_distances_m2(qb, bs_m)  # [j, k, T]
    d = channel.sq_distances_m2(q, bs_m)
    K = q.shape[1]
    off = ~np.eye(K, dtype=bool)[:, :, None]
    w = np.broadcast_to(ab[None, :, :], d.shape) if printed_first else np.broadcast_to(ab[:, None, :], d.shape)
    first = 1.0 + gamma0 * np.sum(2.0 * ab[:, None, :] * a[:, None, :] / d_bar - w**2 * d / d_bar**2, axis=0)
    i_bar = gamma0 * np.sum(np.where(off, ab[:, None, :] ** 2 / d_bar, 0.0), axis=0)
    g = qb[:, :, None, :] - bs_m.T[:, None, :, None]
    lin = 2.0 * np.einsum("cjkt,cjkt->jkt", g, (q - qb)[:, :, None, :])
    num = (a[:, None, :] + lin) if printed_last else np.broadcast_to(a[:, None, :] ** 2, d.shape)
    last = np.sum(np.where(off, num / (d_bar + lin), 0.0), axis=0)
    return np.log(first) - np.log1p(i_bar) + i_bar / (1.0 + i_bar) - gamma0 / (1.0 + i_bar) * last


def _expansion_point(p_w):
    """seed-k4, every UAV 100 m above a point 150 m from its BS, powers p_w [K] (W), one slot."""
    sc = seed_k4()
    q = sc.bs_m.T.copy()[:, :, None]
    q[0] += 150.0
    q[2] = sc.h_min_m
    return sc, q, np.sqrt(np.asarray(p_w, dtype=float))[:, None]


def test_printed_eq16_first_term_is_not_tight():
    """Errata, eqs. 13c/13d/14 and 16's first term: with a_bar_k in place of a_bar_j in the first term, the surrogate at its
    own expansion point is 1 + g sum_j (2 a_bar_j^2 - a_bar_k^2)/d_bar_jk inside the first log, not
    the true 1 + g sum_j a_bar_j^2/d_bar_jk: it is not tight, and for a UAV quieter than another it
    lies above the true rate, so it is not a lower bound either. The corrected form is tight."""
    sc, q, a = _expansion_point([0.1, 1.0, 0.5, 0.25])
    true = model.rates_nats(q, a**2, sc.gamma0_per_w, sc.bs_m)
    fixed = _eq16(q, a, q, a, sc.gamma0_per_w, sc.bs_m)
    np.testing.assert_allclose(fixed, true, rtol=1e-12)
    np.testing.assert_allclose(fixed, surrogate_rates_nats(q, a, q, a, sc.gamma0_per_w, sc.bs_m), rtol=1e-12)
    printed = _eq16(q, a, q, a, sc.gamma0_per_w, sc.bs_m, printed_first=True)
    assert np.all(np.abs(printed - true) > 1e-3 * np.abs(true))  # not tight at its expansion point
    assert printed[0, 0] > true[0, 0]  # UAV 1 is the quietest: above the true rate


def test_printed_eq16_last_term_is_neither_tight_nor_a_bound():
    """Errata, eq. 16's last term: with the printed last term (numerator a_j + 2 (q_bar_j - s_k)^T (q_j - q_bar_j)),
    the surrogate at its expansion point subtracts g/(1 + I_bar) sum a_bar_j/d_bar in place of
    sum a_bar_j^2/d_bar: below the true rate for amplitudes under 1 sqrt(W) (not tight) and above
    it for amplitudes over 1 (P_max = 10 W: not a lower bound). The corrected form is tight."""
    for p_w, above in (([0.25, 0.25, 0.25, 0.25], False), ([9.0, 9.0, 9.0, 9.0], True)):
        sc, q, a = _expansion_point(p_w)
        true = model.rates_nats(q, a**2, sc.gamma0_per_w, sc.bs_m)
        np.testing.assert_allclose(_eq16(q, a, q, a, sc.gamma0_per_w, sc.bs_m), true, rtol=1e-12)
        printed = _eq16(q, a, q, a, sc.gamma0_per_w, sc.bs_m, printed_last=True)
        gap = printed - true
        assert np.all(np.abs(gap) > 1e-6 * np.abs(true))
        assert np.all(gap > 0) if above else np.all(gap < 0)


def _k1(N, **overrides):
    """One UAV hovering at (0, 0, 150) m above ground, its BS at (40, 60, 0) unless overridden."""
    fields = dict(uav_start_m=[[0.0, 0.0, 150.0]], bs_m=[[40.0, 60.0, 0.0]])
    fields.update(overrides)
    return tiny(K=1, N=N, **fields)


def test_printed_lemma1_halves_are_unequal_and_can_pick_the_worse_half():
    """Errata, Lemma 1's proof: the proof's R_1 sums paper slots 2..(N+1)/2 and R_2 slots (N+1)/2+1..N+1, that is
    array slots 1..(N-1)/2 and (N+1)/2..N: one slot apart in length for every odd N (the middle
    slot is in R_2). Mirroring the half with the larger printed sum can then lower the objective:
    with N = 3 and rates (S1, S2, S3), R_1 = S1 < R_2 = S2 + S3, and mirroring R_2's half gives
    2 S3 + S2 < S1 + S2 + S3 whenever S3 < S1. The corrected rule (equal halves) does not."""
    for N in range(3, 42, 2):
        r1 = np.arange(1, (N - 1) // 2 + 1)
        r2 = np.arange((N + 1) // 2, N + 1)
        assert len(r2) == len(r1) + 1
    sc = _k1(3)
    q, p = hover_at_start(sc)
    p[0, 1:4] = [0.5, 1.0, 0.1]  # S1 > S3, S2 largest
    before = check(sc, q, p)
    assert before.ok
    s = before.sum_rate_bps_hz
    r1, r2 = s[0], s[1] + s[2]
    assert r2 > r1  # the printed comparison picks the second half
    q2, p2 = q.copy(), p.copy()
    for n in (2, 3):  # the printed construction: slot n's values to slot N+1-n (array), n in R_2's half
        q2[:, :, sc.N + 1 - n], p2[:, sc.N + 1 - n] = q[:, :, n], p[:, n]
    printed = check(sc, q2, p2)
    assert printed.ok and objective(printed) < objective(before) * (1 - 1e-3)
    fixed = check(sc, *mirror_better_half(sc, q, p))
    assert fixed.ok and objective(fixed) >= objective(before)


def test_printed_lemma2_construction_breaks_the_speed_limit():
    """Errata, Lemma 2's proof: the proof holds slot M (the best slot up to M0) until M0 and keeps
    slot M0+1, claiming this 'will not violate any constraints'. M0 is 'the time when the UAVs need
    to return': here the slot of the UAV's farthest point from its start, after which it heads
    back. One UAV flies a loop of 9 m steps (V_L T_s = 9.70 m), out along y = 0 over its BS at
    (18, 0) and back along x = 0: M0 = 4, the best slot up to it is M = 2 (over the BS), and
    holding it through slot 4 leaves a 20.1 m step to slot 5. The corrected construction (model
    §5: mirror the better half, then hold slot m through N+1-m of the symmetric solution) is
    feasible and no worse. (Slots are array slots: paper slot n+1 is array slot n.)"""
    sc = _k1(7, bs_m=[[18.0, 0.0, 0.0]])
    assert 9.0 < sc.v_level_mps * sc.slot_s < 18.0
    q, p = hover_at_start(sc)
    q[0, 0, :] = [0.0, 9.0, 18.0, 18.0, 18.0, 9.0, 0.0, 0.0, 0.0]
    q[1, 0, :] = [0.0, 0.0, 0.0, 9.0, 18.0, 18.0, 18.0, 9.0, 0.0]
    before = check(sc, q, p)
    assert before.ok, before.failures()
    away = np.linalg.norm(q[0:2, 0, :] - q[0:2, 0, :1], axis=0)
    m0 = int(np.argmax(away))  # the time to return: the farthest point, after which the UAV heads back
    assert m0 == 4 and np.all(np.diff(away[m0:]) < 0)
    s = before.sum_rate_bps_hz  # slot n at index n-1
    m = int(np.argmax(s[:m0])) + 1
    assert m == 2
    q2, p2 = q.copy(), p.copy()
    q2[:, :, m + 1:m0 + 1] = q[:, :, m:m + 1]
    p2[:, m + 1:m0 + 1] = p[:, m:m + 1]
    printed = check(sc, q2, p2)
    assert printed.failed_items() == ["speed_level"]
    assert np.linalg.norm(q2[0:2, 0, m0 + 1] - q2[0:2, 0, m0]) > 2 * sc.v_level_mps * sc.slot_s
    assert objective(printed) >= objective(before)  # better, but infeasible
    # corrected: Lemma 1 first (mirror the better half), then hold the best slot of the first half
    qs, ps = mirror_better_half(sc, q, p)
    sym = check(sc, qs, ps)
    assert sym.ok and objective(sym) >= objective(before)
    c = sc.half_slots
    m = int(np.argmax(sym.sum_rate_bps_hz[:c])) + 1
    q3, p3 = qs.copy(), ps.copy()
    q3[:, :, m:sc.N + 2 - m] = qs[:, :, m:m + 1]
    p3[:, m:sc.N + 2 - m] = ps[:, m:m + 1]
    fixed = check(sc, q3, p3)
    assert fixed.ok, fixed.failures()
    assert objective(fixed) >= objective(before)


def test_printed_lemma2_statement_holds_for_any_rates():
    """Errata, Lemma 2's statement: 'for some M0 in {2..N+1} and M in {2..M0}: R_s[n] <= R_s[M] =
    R_s[M+1] = ... = R_s[M0] for all n in 2..M' (paper slots). Evaluated as printed on rate
    sequences that are not fly-hover-fly (random, strictly increasing, strictly decreasing), it
    holds for every one of them (M = M0 = 2 makes it R_s[2] <= R_s[2]); and on a sequence with no
    two equal values no pair M < M0 satisfies it, so the statement does not imply any hover."""

    def printed_8(r, m, m0):  # r[n] for paper slots n = 2..N+1 at index n - 2
        seg = r[m - 2:m0 - 1]
        return bool(np.all(r[:m - 1] <= r[m - 2]) and np.all(seg == seg[0]))

    rng = np.random.default_rng(29)
    N = 9
    for r in (rng.random(N), np.arange(1.0, N + 1), np.arange(N, 0.0, -1.0)):
        holding = [(m, m0) for m0 in range(2, N + 2) for m in range(2, m0 + 1) if printed_8(r, m, m0)]
        assert (2, 2) in holding  # the printed statement holds, whatever the rates
        assert all(m == m0 for m, m0 in holding)  # but never with a hover of more than one slot


def test_printed_eq19_signed_slacks_accept_a_collision():
    """Errata, eq. 19 and Algorithm 2: (19) is ||q_k - q_j||^2 >= d_min^2 - s_kj with s_kj in R, one
    slack per pair for every slot, and V = sum over the pairs of s_kj; Algorithm 2 declares (12)
    feasible when V <= delta. Three UAVs: UAVs 1 and 2 come 15 m apart in slot 1 (< d_min = 20 m),
    UAV 3 stays 300 m away. The smallest slacks (19) allows are positive for the colliding pair and
    large and negative for the two far pairs, so V < 0 <= delta although the trajectory collides.
    Both readings of V (over pairs, or over pairs and slots with the slot-less s_kj) agree. The
    corrected form (one slack s_kjn >= 0 per pair and slot, model §6) gives V = 175 m^2 > delta."""
    from tpc.model.settings import Settings

    delta = Settings().fpp_slack_tol_m2
    sc = tiny(K=3, N=3, uav_start_m=[[0.0, 0.0, 150.0], [24.0, 0.0, 150.0], [300.0, 0.0, 150.0]],
              bs_m=[[0.0, 60.0, 0.0], [24.0, 60.0, 0.0], [300.0, 60.0, 0.0]])
    q, p = hover_at_start(sc)
    q[0, 1, 1] = 15.0  # UAV 2 steps 9 m towards UAV 1 in slot 1, and back in slot 2
    rep = check(sc, q, p)
    assert set(rep.failed_items()) <= {"separation", "continuous_clearance"}  # only the collision is wrong
    assert "separation" in rep.failed_items()
    d2 = np.sum((q[:, :, None, 1:sc.N + 1] - q[:, None, :, 1:sc.N + 1]) ** 2, axis=0)  # [K, K, N] m^2
    pairs = [(k, j) for k in range(sc.K) for j in range(k + 1, sc.K)]
    dmin2 = sc.d_min_m ** 2
    s_printed = {kj: dmin2 - d2[kj[0], kj[1]].min() for kj in pairs}  # smallest s_kj meeting (19) in every slot
    assert s_printed[(0, 1)] == pytest.approx(dmin2 - 15.0 ** 2)
    assert s_printed[(0, 2)] < 0 and s_printed[(1, 2)] < 0
    v_pairs = sum(s_printed.values())
    v_pairs_slots = sc.N * v_pairs
    assert v_pairs <= delta and v_pairs_slots <= delta  # Algorithm 2: "(12) is feasible" ...
    assert not rep.ok  # ... for a trajectory that collides
    v_fixed = sum(max(0.0, dmin2 - d2[k, j, n]) for k, j in pairs for n in range(sc.N))
    assert v_fixed == pytest.approx(dmin2 - 15.0 ** 2) and v_fixed > delta  # corrected: infeasible


def test_printed_rate_units_do_not_give_the_fig3_values():
    """Errata, section V.C: the report quotes Fig. 3's aggregate rate as 'around 3.5 bit per second'
    initially and above 11 after optimisation, while (5.1) R = B log2(1 + SINR) with B = 10 MHz is
    in bit/s. Evaluated at the stated parameters where the seed's initial trajectory starts (the
    stated UAV positions, every UAV at P_max, 'Initially, all the UAVs use the maximum transmission
    power'), and anywhere within one slot's flight of them, for P_max from 0.01 W to 30 W (the
    report states none), the aggregate rate is millions of bit/s, not 3.5 or 11."""
    sc0 = seed_k4()
    rng = np.random.default_rng(3)
    step = sc0.v_level_mps * sc0.slot_s
    for p_max in (0.01, 1.0, 30.0):
        p = np.full((sc0.K, 1), p_max)
        for _ in range(50):
            q = sc0.uav_start_m.T.copy()[:, :, None]
            q[0:2] += rng.uniform(-step, step, size=(2, sc0.K, 1)) / np.sqrt(2.0)
            rate_bit_per_s = sc0.bandwidth_hz * model.sum_rate_bps_hz(sc0, q, p)[0]
            assert rate_bit_per_s > 1e6  # at least 10^6 bit/s: five orders of magnitude above 11


def test_printed_eq9_weight_is_not_the_full_horizon_objective():
    """Errata, eq. 9: in array slots, the printed (9) is sum_{n<m} S[n] + ((N+1)/2 - m) S_h, while a
    fly-hover-fly trajectory's full objective is 2 sum_{n<m} S[n] + (N + 2 - 2m) S_h = 2 x (9) + S_h.
    So (9) is not a rescaling of the full objective, and with the hover point free (as in (9)) they
    rank two trajectories differently: A (better flight, worse hover) wins by (9), B by the full
    objective. With the hover point fixed, as in (11), S_h is a constant and the argmax agrees."""
    sc = _k1(5)
    N, m = sc.N, 2  # flight slot 1, hover slots 2..4, return slot 5
    snr_per_w = sc.gamma0_per_w / float(channel.sq_distances_m2(sc.uav_start_m.T[:, :, None], sc.bs_m)[0, 0, 0])

    def fly_hover_fly(s_flight, s_hover):  # powers giving these rates at the start position
        q, p = hover_at_start(sc)
        p[0, 1:N + 1] = (2.0 ** np.array([s_flight, s_hover, s_hover, s_hover, s_flight]) - 1.0) / snr_per_w
        rep = check(sc, q, p)
        assert rep.ok
        return rep

    def printed_eq9(s):
        return float(s[:m - 1].sum() + ((N + 1) / 2 - m) * s[m - 1])

    a, b = fly_hover_fly(5.0, 3.0), fly_hover_fly(4.0, 3.8)
    for rep in (a, b):
        s = rep.sum_rate_bps_hz
        assert objective(rep) == pytest.approx(2 * printed_eq9(s) + s[m - 1], rel=1e-12)
        assert abs(objective(rep) - 2 * printed_eq9(s)) > 1.0  # not twice (9)
        assert objective(rep) == pytest.approx(2 * s[:m - 1].sum() + (N + 2 - 2 * m) * s[m - 1], rel=1e-12)
    assert printed_eq9(a.sum_rate_bps_hz) > printed_eq9(b.sum_rate_bps_hz)
    assert objective(a) < objective(b)


def test_every_test_the_errata_table_names_exists():
    """The errata table (replication/errata.py, rendered into REPLICATION.md) names tests that
    exist: every `tests/<file>.py::<name>` it cites is defined in that file. Every row has one of
    the kinds errata.KINDS; every row of kind "error" names a test of tests/test_errata.py (which
    evaluates the printed form); the rows about the authors' code are a kind of their own and say
    where they were checked (the cited repository and commit); every other row is verifiable here."""
    import json
    import re

    from replication import errata
    from replication.provenance import CODE_COMMIT

    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())
    table = errata.rows(numbers)
    assert [r["what"] for r in numbers["errata"]] == [r["what"] for r in table], "run `make replicate`"
    cited = set()
    for row in table:
        cited.update(re.findall(r"(tests/[\w/]+\.py)::(\w+)", row["shown"]))
    assert cited
    for path, name in sorted(cited):
        assert re.search(rf"^def {name}\(", (REPO_ROOT / path).read_text(), re.M), f"{path}::{name} is missing"
    for row in table:
        assert row["kind"] in errata.KINDS, row["where"]
        if row["kind"] == "error":
            assert re.search(r"tests/test_errata\.py::test_\w+", row["shown"]), row["where"]
        if row["kind"] == "authors' code":
            assert row["verifiable"] == errata.BY_READING and CODE_COMMIT[:10] in row["verifiable"], row["where"]
        else:
            assert row["verifiable"] == "yes", row["where"]
    assert any(r["kind"] == "error" and "eq. 19" in r["where"] for r in table)
