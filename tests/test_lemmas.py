"""Model §5 (Lemma 1, its V_A != V_D counterexample) and model §7 (the (6.2) clearance fact)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from helpers import hover_at_start, objective, rel_ge, tiny
from tpc.model.checker import check, segment_clearance_m
from tpc.algorithms.assembly import mirror_better_half
from tpc.model.scenario import Scenario, slot_bound_s

SQRT3_2 = math.sqrt(3.0) / 2.0
unit = st.floats(-1.0, 1.0)


@st.composite
def feasible_instances(draw, parity: int):
    """A symmetric scenario (V_A = V_D) with N of the given parity and a feasible trajectory, by
    construction: K in {2, 3} UAVs start 300 m apart at z = 200 m in the band [80, 320] m; each
    takes N+1 random steps of at most half the speed limits, minus their mean so they sum to zero
    (each step then stays within the limits and the UAV is back at its start at slot N+1). A UAV
    strays at most ceil((N+1)/2) steps <= d_min/2 each = 100 m (N <= 19) from its start, so
    altitude and separation hold too. Powers are arbitrary in [0, P_max]."""
    K = draw(st.integers(2, 3))
    N = 2 * draw(st.integers(1 - parity, 9)) + parity  # even: 2..18, odd: 1..19
    v_l = draw(st.floats(2.0, 30.0))
    v_v = draw(st.floats(0.5, 10.0))
    starts = [[300.0 * k, 0.0, 200.0] for k in range(K)]
    offsets = draw(hnp.arrays(float, (K, 2), elements=st.floats(-400.0, 400.0)))
    bss = [[300.0 * k + offsets[k, 0], offsets[k, 1], 0.0] for k in range(K)]
    sc = Scenario(
        name="lemma1", slots=N, h_min_m=80.0, h_max_m=320.0, v_level_mps=v_l, v_ascend_mps=v_v,
        v_descend_mps=v_v, d_min_m=20.0, p_max_w=draw(st.floats(0.1, 10.0)), bandwidth_hz=1e7,
        noise_psd_dbm_per_hz=-160.0, gain_1m_db=-50.0, uav_start_m=starts, bs_m=bss,
    )
    raw = draw(hnp.arrays(float, (3, K, N + 1), elements=unit))  # [3, K, N+1] steps in [-1, 1]
    steps = np.empty_like(raw)
    steps[0:2] = raw[0:2] * (0.5 * v_l * sc.slot_s / math.sqrt(2.0))  # |level| <= V_L T_s / 2
    steps[2] = raw[2] * (0.5 * v_v * sc.slot_s)  # |vertical| <= V T_s / 2
    steps -= steps.mean(axis=2, keepdims=True)  # sum to zero; each within the full limits
    q = np.empty((3, K, N + 2))
    q[:, :, 0] = sc.uav_start_m.T
    q[:, :, 1:] = sc.uav_start_m.T[:, :, None] + np.cumsum(steps, axis=2)
    q[:, :, N + 1] = sc.uav_start_m.T  # exact, absorbing the cumsum's rounding
    p = draw(hnp.arrays(float, (K, N + 2), elements=st.floats(0.0, 1.0))) * sc.p_max_w
    return sc, q, p


def _lemma1(sc: Scenario, q: np.ndarray, p: np.ndarray) -> None:
    before = check(sc, q, p)
    assert before.ok, before.failures()  # the construction is feasible
    q2, p2 = mirror_better_half(sc, q, p)
    after = check(sc, q2, p2)
    assert after.ok, after.failures()
    assert rel_ge(objective(after), objective(before), 1e-9)
    N = sc.N
    # symmetric: slot n equals slot N+1-n, and one half is untouched
    np.testing.assert_array_equal(q2, q2[:, :, ::-1])
    np.testing.assert_array_equal(p2[:, 1:N + 1], p2[:, N:0:-1])
    h = N // 2
    kept_first = np.array_equal(q2[:, :, :h + 1], q[:, :, :h + 1])
    kept_second = np.array_equal(q2[:, :, N + 1 - h:], q[:, :, N + 1 - h:])
    assert kept_first or kept_second
    if N % 2:
        np.testing.assert_array_equal(q2[:, :, sc.half_slots], q[:, :, sc.half_slots])
    else:
        np.testing.assert_array_equal(q2[:, :, h], q2[:, :, h + 1])  # zero step across the middle
    # the better half is the one kept: the objective is twice it (plus the middle slot)
    s = before.sum_rate_bps_hz
    best = max(s[:h].sum(), s[N - h:].sum())
    middle = s[h] if N % 2 else 0.0
    assert objective(after) == pytest.approx(2 * best + middle, rel=1e-12, abs=1e-12)


@given(feasible_instances(parity=1))
def test_lemma1_odd_n(instance):
    """Property: for odd N, mirroring the better half of a feasible trajectory is feasible and
    does not lower the objective (model §5, Lemma 1)."""
    _lemma1(*instance)


@given(feasible_instances(parity=0))
def test_lemma1_even_n(instance):
    """Property: for even N (which the seed's proof excludes) Lemma 1 holds as well."""
    _lemma1(*instance)


def test_lemma1_counterexample_when_ascend_and_descend_differ():
    """V_A = 5 > V_D = 2 m/s: a UAV climbs fast (5 T_s per slot) while transmitting, then descends
    slowly (2 T_s per slot) silently. Mirroring the better (climbing) half turns the climb into a
    descent at 5 T_s > V_D T_s: the checker flags speed_vertical and nothing else."""
    sc = tiny(K=1, N=10, v_ascend_mps=5.0, v_descend_mps=2.0)
    T = sc.slot_s
    q, p = hover_at_start(sc, power_w=1.0)
    climb = np.array([5.0, 10.0, 8.0, 6.0, 4.0, 2.0, 0.0, 0.0, 0.0, 0.0]) * T  # slots 1..10
    q[2, 0, 1:11] += climb
    p[0, 6:11] = 0.0  # silent second half
    before = check(sc, q, p)
    assert before.ok, before.failures()
    q2, p2 = mirror_better_half(sc, q, p)
    after = check(sc, q2, p2)
    assert after.failed_items() == ["speed_vertical"]
    assert after.residuals["speed_vertical"] == pytest.approx(5.0 / 2.0 - 1.0, rel=1e-9)
    assert "descent" in after.failures()[0]
    assert objective(after) > objective(before)  # better, but infeasible
    # the same construction with V_A = V_D = 5 stays feasible after mirroring
    sym = sc.replace(v_descend_mps=5.0, slot_s=T, allow_slot_above_bound=True)  # K = 1: no pairs
    assert check(sym, *mirror_better_half(sym, q, p)).ok


# ---- (6.2): continuous-time clearance ----------------------------------------------------------

@st.composite
def one_slot_moves(draw):
    """Speeds, d_min, T_s = the (6.2) bound, two feasible one-slot moves m_j, m_k, and a relative
    position r0 with |r0| >= d_min and |r0 + m_k - m_j| >= d_min, by construction: r0 lies along
    a random direction u at radius max(rho, t*), where t* is the smallest t >= d_min with
    |t u + delta| >= d_min (a root of a quadratic whose discriminant is >= 0 since |delta| <= d_min)."""
    v_l, v_a, v_d = draw(st.floats(0.1, 50.0)), draw(st.floats(0.1, 20.0)), draw(st.floats(0.1, 20.0))
    d_min = draw(st.floats(1.0, 100.0))
    T = slot_bound_s(d_min, v_l, v_a, v_d)

    def move():
        ang = draw(st.floats(0.0, 2.0 * math.pi))
        frac = draw(st.floats(0.0, 1.0))
        dz = draw(st.floats(-v_d * T, v_a * T))
        return np.array([frac * v_l * T * math.cos(ang), frac * v_l * T * math.sin(ang), dz])

    m_j, m_k = move(), move()
    delta = m_k - m_j
    u = draw(hnp.arrays(float, 3, elements=unit))
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-3 else np.array([0.0, 0.0, 1.0])
    ud = float(u @ delta)
    disc = max(ud * ud - float(delta @ delta) + d_min * d_min, 0.0)
    t_star = max(d_min, -ud + math.sqrt(disc))
    rho = d_min * draw(st.floats(1.0, 3.0))
    r0 = max(rho, t_star) * u
    return d_min, T, (v_l, v_a, v_d), m_j, m_k, r0


@given(one_slot_moves())
@example((20.0, 20.0 / math.sqrt(1700.0), (20.0, 5.0, 5.0),  # the tight case of model §7
          np.array([-20.0, 0.0, -5.0]) / math.sqrt(1700.0) * 20.0,
          np.array([20.0, 0.0, 5.0]) / math.sqrt(1700.0) * 20.0,
          np.array([-20.0 / math.sqrt(1700.0) * 20.0, SQRT3_2 * 20.0, -5.0 / math.sqrt(1700.0) * 20.0])))
def test_slot_bound_keeps_continuous_clearance(case):
    """Property: with T_s at the (6.2) bound, two UAVs >= d_min apart at both ends of a slot,
    each making a feasible move, stay >= (sqrt 3 / 2) d_min apart along their straight segments."""
    d_min, T, (v_l, v_a, v_d), m_j, m_k, r0 = case
    r1 = r0 + (m_k - m_j)
    # the construction is what the property assumes
    for m in (m_j, m_k):
        assert np.hypot(m[0], m[1]) <= v_l * T * (1 + 1e-12)
        assert -v_d * T * (1 + 1e-12) <= m[2] <= v_a * T * (1 + 1e-12)
    assert np.linalg.norm(r0) >= d_min * (1 - 1e-12)
    assert np.linalg.norm(r1) >= d_min * (1 - 1e-12)
    assert np.linalg.norm(r1 - r0) <= d_min * (1 + 1e-12)
    assert float(segment_clearance_m(r0, r1)) >= SQRT3_2 * d_min * (1 - 1e-9)


def test_clearance_fails_above_bound():
    """Above the bound the same construction can come closer than (sqrt 3/2) d_min: the
    guarantee depends on (6.2)."""
    d_min, T = 20.0, 2.0 * slot_bound_s(20.0, 20.0, 5.0, 5.0)
    m_j = np.array([-20.0 * T, 0.0, -5.0 * T])
    m_k = -m_j
    delta = m_k - m_j  # |delta| = 2 d_min
    r0 = -delta / 2 + np.array([0.0, 0.5 * d_min, 0.0])
    r1 = r0 + delta
    assert min(np.linalg.norm(r0), np.linalg.norm(r1)) >= d_min
    assert float(segment_clearance_m(r0, r1)) == pytest.approx(0.5 * d_min)


def test_checker_applies_62_on_whole_trajectory():
    """The checker's clearance over a feasible multi-slot trajectory at the bound meets the
    (sqrt 3/2) d_min it requires: two UAVs exactly d_min apart, diametrically opposite on a 10 m
    circle, turn by pi/8 per slot out to pi/2 and back; the chords cut inside the circle."""
    sc = tiny(K=2, N=8, spacing=20.0)
    q, p = hover_at_start(sc)
    ang = np.pi / 8 * np.array([0, 1, 2, 3, 4, 4, 3, 2, 1, 0])  # slots 0..9
    center = (sc.uav_start_m[0] + sc.uav_start_m[1]) / 2
    ring = 10.0 * np.array([np.cos(ang), np.sin(ang)])  # [2, N+2]
    q[0:2, 0, :] = center[0:2, None] - ring
    q[0:2, 1, :] = center[0:2, None] + ring
    for slot in (0, sc.N + 1):  # the ring starts and ends at the given starts
        np.testing.assert_allclose(q[:, :, slot], sc.uav_start_m.T, atol=1e-12)
    r = check(sc, q, p)
    assert r.ok, r.failures()
    assert r.min_separation_m == pytest.approx(sc.d_min_m, rel=1e-12)
    assert r.continuous_clearance_m == pytest.approx(sc.d_min_m * math.cos(np.pi / 16), rel=1e-12)
    assert r.continuous_clearance_m >= r.continuous_clearance_required_m
