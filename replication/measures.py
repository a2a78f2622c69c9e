"""What the claims are measured on: functions of a trajectory (q [3, K, N+2] m, p [K, N+2] W) and
its scenario, each a stated rule, so that every verdict and explanation in REPLICATION.md rests on
a number computed here.

UAVs and slots are 1-based in everything these functions return (as in REPLICATION.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tpc.model import rates as model
from tpc.model.scenario import Scenario

#: A link transmits in a slot when its power exceeds this fraction of P_max (1 mW at P_max = 1 W).
SILENT_FRAC = 1e-3
#: Horizontal distance (m) within which a UAV counts as "at" its hover point's x-y.
AT_XY_M = 1.0
#: Altitude (m) above the hover altitude that counts as "waiting at altitude".
WAIT_ALT_M = 5.0
#: A UAV "descends to its hover point" when its out leg rises more than this (m) above the hover
#: altitude: the same height as "waiting at altitude" (WAIT_ALT_M), so that a bump of a few metres
#: (seed-k4's UAV 1 rises 2.5 m in slots 1-5 of the pipeline's answer) is not a descent.
CLIMB_M = 5.0
#: A hover point is "near its BS, close to H_min" within this fraction of the start-BS distance ...
NEAR_FRAC = 0.1
#: ... and this many metres above H_min.
NEAR_ALT_M = 1.0
#: Spread of descent-start slots, as a fraction of m, that counts as "descending almost together".
TOGETHER_FRAC = 0.1
#: Fractions of the peak aggregate rate at which "reaching the steady (maximum) rate" is measured.
STEADY_THRESHOLDS = (0.99, 0.999, 0.9999)
#: A slot is a "close" slot when the closest pair of UAVs is within this many d_min.
CLOSE_D_MIN = 2.0
#: Two runs share a flight phase when they have the same m and positions within this (m) on slots 0..m.
SAME_FLIGHT_M = 1.0
#: A UAV hovers between two slots when it moves at most this far (m).
HOVER_MOVE_M = 0.01
#: A held run "is at the maximum rate" when within this relative gap of it (the SCA stopping tolerance).
HOVER_RATE_RTOL = 1e-4


def ascend_initial(sc: Scenario, initial_q: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The seed's initial route read as its text says (§V.B, "each UAV first ascend[s] to different
    altitudes, then straightly head[s] to their destinations"; tpc.algorithms.initial, reading
    "ascend"): the layered construction of ``initial_q`` [3, K, N+2] (the solver's, reading "h_min")
    to the same hover points initial_q[:, :, m], every layer d_min higher, at P_max. Returns
    (q [3, K, N+2] m, p [K, N+2] W); the return leg is the out leg's mirror (Lemma 1)."""
    from tpc.algorithms.assembly import assemble_at_p_max
    from tpc.algorithms.initial import layer_altitudes_m, layered_path

    q_h = initial_q[:, :, m]
    out = layered_path(sc, q_h, m, layer_altitudes_m(sc, q_h, "ascend"))[:, :, 1:m]
    return assemble_at_p_max(sc, q_h, m, out)


def slot_rates(sc: Scenario, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """[N] aggregate rate S[n] (bit/s/Hz) of the decision slots 1..N."""
    return model.sum_rate_bps_hz(sc, q[:, :, 1:-1], p[:, 1:-1])


def transmit_slots(sc: Scenario, p: np.ndarray) -> list[int]:
    """Per UAV, the number of decision slots in which it transmits (power above SILENT_FRAC P_max)."""
    return [int(v) for v in (p[:, 1:-1] > SILENT_FRAC * sc.p_max_w).sum(axis=1)]


def descents(sc: Scenario, q: np.ndarray, m: int, uavs: list[int], climb_m: float = CLIMB_M) -> list[dict[str, Any]]:
    """The final descent to the hover point of each UAV in ``uavs`` (1-based) whose out leg (slots
    0..m) rises more than ``climb_m`` (default CLIMB_M) above its hover altitude q[2, k, m]. It
    ends at the first slot after which the UAV stays within 0.5 m of the hover altitude, and
    starts at the first slot of the last run of strictly falling altitude before that end."""
    out = []
    for u in uavs:
        k = u - 1
        z, hz = q[2, k, :m + 1], q[2, k, m]
        if z.max() <= hz + climb_m:
            continue
        end = int(np.flatnonzero(z > hz + 0.5)[-1]) + 1
        start = end
        while start > 0 and z[start - 1] > z[start] + 1e-6:
            start -= 1
        out.append({"uav": u, "start": start, "end": end, "from_altitude_m": float(z[start])})
    return out


def arrivals(sc: Scenario, q: np.ndarray, m: int) -> list[dict[str, Any]]:
    """Per UAV: the first slot at which it is within AT_XY_M of its hover point's x-y, and its
    altitude above the hover altitude then (the seed's "waits at altitude" when above WAIT_ALT_M)."""
    hover = q[:, :, m]
    out = []
    for k in range(sc.K):
        gap = np.linalg.norm(q[0:2, k, :m + 1] - hover[0:2, k, None], axis=0)
        first = int(np.argmax(gap <= AT_XY_M))
        above = float(q[2, k, first] - hover[2, k])
        out.append({"uav": k + 1, "slot": first, "above_hover_m": above, "waits": bool(above > WAIT_ALT_M)})
    return out


def qualitative(sc: Scenario, q: np.ndarray, p: np.ndarray, m: int, p_final: np.ndarray | None = None) -> dict[str, Any]:
    """The seed's §V.C descriptions measured on a fly-hover-fly trajectory. ``p_final`` (default p)
    decides which UAVs transmit: descents are judged over the UAVs that transmit in at least one
    slot of the final answer, hover points over the UAVs that transmit at the hover slot m."""
    pf = p if p_final is None else p_final
    hover = q[:, :, m]  # [3, K]
    tx = transmit_slots(sc, pf)
    transmitting = [k + 1 for k in range(sc.K) if tx[k] > 0]
    at_hover = [k + 1 for k in range(sc.K) if pf[k, m] > SILENT_FRAC * sc.p_max_w]
    dist_bs = np.linalg.norm(hover[0:2] - sc.bs_m.T[0:2], axis=0)
    dist_start = np.linalg.norm(sc.uav_start_m.T[0:2] - sc.bs_m.T[0:2], axis=0)
    alt_above = hover[2] - sc.h_min_m
    near = [bool(dist_bs[k] <= NEAR_FRAC * max(dist_start[k], 1.0) and alt_above[k] <= NEAR_ALT_M) for k in range(sc.K)]
    arr = arrivals(sc, q, m)
    desc = descents(sc, q, m, transmitting)
    starts = [d["start"] for d in desc]
    ends = [d["end"] for d in desc]
    spread = (max(starts) - min(starts)) if len(starts) >= 2 else 0
    return {
        "transmit_slots": tx, "transmitting": transmitting, "transmitting_at_hover": at_hover,
        "silent": [k + 1 for k in range(sc.K) if tx[k] == 0],
        "hover_to_bs_m": dist_bs.tolist(),
        "hover_altitude_above_h_min_m": alt_above.tolist(),
        "hover_near_bs_at_h_min_per_uav": near,
        "hover_near_bs_at_h_min": bool(all(near[u - 1] for u in at_hover)),
        "arrivals": arr,
        "uav1_altitude_above_hover_then_m": arr[0]["above_hover_m"],
        "uav1_waits_at_altitude": arr[0]["waits"],
        "waiting_uavs": [a["uav"] for a in arr if a["waits"]],
        "descents": desc, "descent_start_slots": starts, "descent_end_slots": ends,
        "descent_start_spread_slots": int(spread),
        "descent_end_spread_slots": int((max(ends) - min(ends)) if len(ends) >= 2 else 0),
        "descend_almost_together": bool(len(starts) >= 2 and spread <= TOGETHER_FRAC * m),
        "max_altitude_per_uav_m": q[2].max(axis=1).tolist(),
        "max_altitude_m": float(q[2].max()),
    }


def near_perturbed(sc: Scenario, q: np.ndarray, p: np.ndarray, m: int, factors: tuple[float, ...] = (0.5, 2.0)
                   ) -> list[dict[str, Any]]:
    """Claim 4's rule with NEAR_FRAC and NEAR_ALT_M each multiplied by every factor (the other at
    its value): are the hover points of the UAVs that transmit at the hover all near their BSs?"""
    hover = q[:, :, m]
    dist_bs = np.linalg.norm(hover[0:2] - sc.bs_m.T[0:2], axis=0)
    dist_start = np.maximum(np.linalg.norm(sc.uav_start_m.T[0:2] - sc.bs_m.T[0:2], axis=0), 1.0)
    alt = hover[2] - sc.h_min_m
    on = p[:, m] > SILENT_FRAC * sc.p_max_w
    out = []
    for frac, up in [(NEAR_FRAC * f, NEAR_ALT_M) for f in factors] + [(NEAR_FRAC, NEAR_ALT_M * f) for f in factors]:
        ok = (dist_bs <= frac * dist_start) & (alt <= up)
        out.append({"frac": float(frac), "alt_m": float(up), "near": bool(np.all(ok[on]))})
    return out


def together_perturbed(sc: Scenario, q: np.ndarray, p: np.ndarray, m: int,
                       climbs_m: tuple[float, ...] = (0.5 * CLIMB_M, CLIMB_M, 2.0 * CLIMB_M),
                       fracs: tuple[float, ...] = (0.5 * TOGETHER_FRAC, TOGETHER_FRAC, 2.0 * TOGETHER_FRAC)
                       ) -> list[dict[str, Any]]:
    """Claim 7's inputs with its two thresholds perturbed: for every climb threshold (m) and
    together fraction, the UAVs that count as descending (over the UAVs that transmit in some
    slot of p), their start slots, the spread, whether it is within the fraction of m, and
    whether every transmitting UAV descends."""
    tx = [k + 1 for k, n in enumerate(transmit_slots(sc, p)) if n > 0]
    out = []
    for c in climbs_m:
        desc = descents(sc, q, m, tx, climb_m=c)
        starts = [d["start"] for d in desc]
        spread = (max(starts) - min(starts)) if len(starts) >= 2 else 0
        for f in fracs:
            out.append({"climb_m": float(c), "together_frac": float(f), "uavs": [d["uav"] for d in desc],
                        "starts": starts, "spread": int(spread),
                        "together": bool(len(starts) >= 2 and spread <= f * m),
                        "all_descend": bool(set(d["uav"] for d in desc) == set(tx))})
    return out


def lower_flight(final: dict[str, Any], base: dict[str, Any], uavs: list[int]) -> dict[str, Any]:
    """Per UAV in ``uavs``: does the final trajectory's maximum altitude lie below the baseline's?"""
    f, b = final["max_altitude_per_uav_m"], base["max_altitude_per_uav_m"]
    lower = [u for u in uavs if f[u - 1] < b[u - 1]]
    return {"uavs": uavs, "lower": lower, "higher": [u for u in uavs if u not in lower],
            "all_lower": bool(len(lower) == len(uavs))}


def steady_slots(s: np.ndarray) -> dict[str, int]:
    """For each threshold in STEADY_THRESHOLDS, the first slot (1-based) at which the aggregate
    rate s [N] reaches that fraction of its maximum."""
    return {f"{t:g}": int(np.argmax(s >= t * s.max())) + 1 for t in STEADY_THRESHOLDS}


def phases(sc: Scenario, m: int) -> dict[str, np.ndarray]:
    """Boolean masks [N] over slots 1..N: out flight (1..m-1), hover (m..N+1-m), return (N+2-m..N)."""
    n = np.arange(1, sc.slots + 1)
    return {"out": n < m, "hover": (n >= m) & (n <= sc.slots + 1 - m), "back": n > sc.slots + 1 - m}


def advantage(sc: Scenario, qa: np.ndarray, pa: np.ndarray, qb: np.ndarray, pb: np.ndarray, m: int) -> dict[str, Any]:
    """Where run b's total objective sum_n S[n] exceeds run a's: the difference by phase of a's
    fly-hover-fly structure, on a's "close" slots (its closest pair within CLOSE_D_MIN d_min), and
    how much a per-slot power allocation at a's own positions would gain on those close slots
    (tpc.algorithms.power.allocate_power): when that exceeds b's advantage there, positions are
    not what b gains by."""
    from tpc.algorithms.power import allocate_power

    sa, sb = slot_rates(sc, qa, pa), slot_rates(sc, qb, pb)
    d = sb - sa
    ph = phases(sc, m)
    close = model.min_separation_m(qa[:, :, 1:-1]) < CLOSE_D_MIN * sc.d_min_m
    realloc = allocate_power(sc, qa[:, :, 1:-1], pa[:, 1:-1])
    gain = model.sum_rate_bps_hz(sc, qa[:, :, 1:-1], realloc) - sa
    idx = np.flatnonzero(close) + 1
    return {
        "total": float(d.sum()), "out": float(d[ph["out"]].sum()), "hover": float(d[ph["hover"]].sum()),
        "back": float(d[ph["back"]].sum()), "close": float(d[close].sum()),
        "not_close_flight": float(d[~close & ~ph["hover"]].sum()),
        "close_slots": int(close.sum()),
        "close_first_out": int(idx[idx < m].min()) if np.any(idx < m) else 0,
        "close_last_out": int(idx[idx < m].max()) if np.any(idx < m) else 0,
        "realloc_gain_close": float(gain[close].sum()),
    }


def same_flight_phase(a, b) -> bool:
    """Two cached runs (replication.common.Run) share a flight phase: the same m and positions
    within SAME_FLIGHT_M on slots 0..m."""
    ma, mb = a.summary.get("m"), b.summary.get("m")
    if ma is None or ma != mb:
        return False
    return bool(np.abs(a.q[:, :, :ma + 1] - b.q[:, :, :mb + 1]).max() <= SAME_FLIGHT_M)


def _longest_run(still: np.ndarray) -> tuple[int, int]:
    """(length, first index) of the longest run of True in ``still``."""
    best, best_start, run, run_start = 0, 0, 0, 0
    for i, ok in enumerate(still):
        if ok:
            if run == 0:
                run_start = i
            run += 1
            if run > best:
                best, best_start = run, run_start
        else:
            run = 0
    return best, best_start


def fly_hover_fly_form(sc: Scenario, q: np.ndarray, p: np.ndarray, hover_move_m: float = HOVER_MOVE_M) -> dict[str, Any]:
    """Is a full-horizon answer fly-hover-fly (model §5)? Its asymmetry (largest |q[n] - q[N+1-n]|,
    m, over every UAV and over the UAVs that transmit in some slot; |p[n] - p[N+1-n]|, W; the
    aggregate rate's largest |S[n] - S[N+1-n]| relative to its peak) and the longest run of
    consecutive slots in which every UAV that transmits on either side of a step moves at most
    ``hover_move_m`` (default HOVER_MOVE_M), with the aggregate rate's relative spread on that
    run and whether the run reaches the rate's maximum (within HOVER_RATE_RTOL); the same run
    counting every UAV, silent or not, and how far the silent ones move on the first run."""
    N = sc.slots
    s = slot_rates(sc, q, p)
    on = p[:, 1:N + 1] > SILENT_FRAC * sc.p_max_w  # [K, N]
    live = on[:, :-1] | on[:, 1:]  # [K, N-1]: UAV k transmits in slot n or n+1
    move = np.linalg.norm(np.diff(q[:, :, 1:N + 1], axis=2), axis=0)  # [K, N-1], slot n -> n+1
    step = np.where(live, move, 0.0).max(axis=0)  # [N-1]: a silent UAV's place does not enter any rate
    best, best_start = _longest_run(step <= hover_move_m)
    best_all, _ = _longest_run(move.max(axis=0) <= hover_move_m)
    lo, hi = best_start + 1, best_start + best + 1  # 1-based slots lo..hi are held (best + 1 slots)
    on_run = s[lo - 1:hi] if best else s[:0]
    tx = on.any(axis=1)  # [K]
    asym = np.abs(q - q[:, :, ::-1])  # [3, K, N+2]
    silent_move = np.where(live, 0.0, move)[:, best_start:best_start + best]  # [K, run]
    return {
        "asymmetry_q_m": float(asym.max()),
        "asymmetry_q_transmitting_m": float(asym[:, tx].max()) if tx.any() else 0.0,
        "asymmetry_p_w": float(np.abs(p[:, 1:N + 1] - p[:, N:0:-1]).max()),
        "asymmetry_rate_rel": float(np.abs(s - s[::-1]).max() / s.max()),
        "hover_run_slots": int(best + 1 if best else 0), "hover_run_first": int(lo if best else 0),
        "hover_run_last": int(hi if best else 0),
        "hover_run_slots_all_uavs": int(best_all + 1 if best_all else 0),
        "silent_path_on_run_m": float(silent_move.sum(axis=1).max()) if best else 0.0,
        "rate_spread_on_run": float((on_run.max() - on_run.min()) / on_run.max()) if best else float("nan"),
        "gap_to_max_on_run": float(1.0 - on_run.max() / s.max()) if best else float("nan"),
        "max_on_run": bool(best and on_run.max() >= s.max() * (1 - HOVER_RATE_RTOL)),
        "sbar": float(s.mean()),
    }


def interference_free_bound(sc: Scenario) -> dict[str, float]:
    """The trivial upper bound on S-bar: every link alone (no interference) at P_max and at its
    shortest possible distance, H_min above its BS, in every slot: K log2(1 + gamma0 P_max / H_min^2)
    when every BS is at ground level (in general the sum over links of log2(1 + gamma0 P_max /
    d_k^2), d_k = max(H_min - z_BS, 0) floored at 1 m)."""
    d = np.maximum(sc.h_min_m - sc.bs_m[:, 2], 1.0)  # [K]
    per = np.log2(1.0 + sc.gamma0_per_w * sc.p_max_w / d**2)
    return {"bound_bps_hz": float(per.sum()), "per_link_bps_hz": per.tolist()}


def relaxed_12(sc: Scenario, q_h: np.ndarray, m_l: int) -> dict[str, Any]:
    """The seed's relaxed problem (12) (no collision constraint) at fixed M, built in CVXPY: is it
    a convex (DCP) program, feasible with m_L flying slots and infeasible with m_L - 1?"""
    import cvxpy as cp

    def build(m: int):
        start = sc.uav_start_m.T  # [3, K]
        q = cp.Variable((3 * sc.K, m + 1))
        cons = []
        for k in range(sc.K):
            x, y, z = q[3 * k], q[3 * k + 1], q[3 * k + 2]
            cons += [x[0] == start[0, k], y[0] == start[1, k], z[0] == start[2, k],
                     x[m] == q_h[0, k], y[m] == q_h[1, k], z[m] == q_h[2, k],
                     z[1:m] >= sc.h_min_m, z[1:m] <= sc.h_max_m,
                     cp.diff(z) <= sc.v_ascend_mps * sc.slot_s, -cp.diff(z) <= sc.v_descend_mps * sc.slot_s,
                     cp.norm(cp.vstack([cp.diff(x), cp.diff(y)]), 2, axis=0) <= sc.v_level_mps * sc.slot_s]
        return cp.Problem(cp.Minimize(0), cons)

    at, below = build(m_l), build(m_l - 1)
    at.solve(solver=cp.CLARABEL)
    below.solve(solver=cp.CLARABEL)
    return {"is_dcp": bool(at.is_dcp() and below.is_dcp()), "status_at_m_L": at.status,
            "status_below_m_L": below.status,
            "consistent": bool(at.status == "optimal" and below.status == "infeasible")}


def seed_code_units(sc: Scenario, q: np.ndarray) -> dict[str, float]:
    """Rates as the seed authors' code computes them (its `simulation/run2.py`; model §9): gamma = G0_dB /
    (B * N0_dBm) taken as linear numbers, power "30" as 30 W, rates multiplied by B * 1024."""
    gamma_code = sc.gain_1m_db / (sc.bandwidth_hz * sc.noise_psd_dbm_per_hz)
    p = np.full((sc.K, q.shape[2] - 2), 30.0)
    s = model.rates_nats(q[:, :, 1:-1], p, gamma_code, sc.bs_m).sum(axis=0) / math.log(2) * sc.bandwidth_hz * 1024
    # no trajectory does better: each link alone (no interference) at its shortest distance, H_min above its BS
    ceiling = float(sc.K * math.log2(1.0 + gamma_code * 30.0 / sc.h_min_m**2) * sc.bandwidth_hz * 1024)
    return {"gamma_code": gamma_code, "average": float(s.mean()), "peak": float(s.max()), "ceiling": ceiling}


def nonconcavity_witness(sc: Scenario, q: np.ndarray, p: np.ndarray, m: int) -> dict[str, float]:
    """Problem (10) is not convex: along a line of UAV 1's hover position (others fixed) the sum
    rate falls below the chord. Points at 300 m and 900 m east of BS 1, midpoint 600 m."""
    hq, hp = q[:, :, m:m + 1].copy(), p[:, m:m + 1].copy()
    vals = []
    for dx in (300.0, 900.0, 600.0):
        qq = hq.copy()
        qq[0, 0, 0] = sc.bs_m[0, 0] + dx
        qq[1, 0, 0] = sc.bs_m[0, 1]
        qq[2, 0, 0] = sc.h_min_m
        vals.append(float(model.sum_rate_bps_hz(sc, qq, hp)[0]))
    a, b, mid = vals
    return {"f_a": a, "f_b": b, "f_mid": mid, "chord_mid": (a + b) / 2, "concavity_violated": bool(mid < (a + b) / 2)}


def surrogate_tightness(sc: Scenario, q: np.ndarray, p: np.ndarray, q_other: np.ndarray, p_other: np.ndarray) -> dict[str, Any]:
    """The concave surrogate of model §4 (tpc.conic.cvxpy_backend.surrogate_rates_nats) expanded at (q, p): its
    largest relative gap to the true rates at the expansion point itself (tight: 0) and, at another
    point (q_other, p_other), its largest excess over the true rates (a minoriser: at most 0)."""
    from tpc.conic.cvxpy_backend import surrogate_rates_nats

    sl = slice(1, -1)
    a, a2 = np.sqrt(p[:, sl]), np.sqrt(p_other[:, sl])
    true = model.rates_nats(q[:, :, sl], p[:, sl], sc.gamma0_per_w, sc.bs_m)
    at = surrogate_rates_nats(q[:, :, sl], a, q[:, :, sl], a, sc.gamma0_per_w, sc.bs_m)
    true2 = model.rates_nats(q_other[:, :, sl], p_other[:, sl], sc.gamma0_per_w, sc.bs_m)
    away = surrogate_rates_nats(q_other[:, :, sl], a2, q[:, :, sl], a, sc.gamma0_per_w, sc.bs_m)
    ok = np.isfinite(away)
    return {"gap_at_expansion_rel": float(np.abs(at - true).max() / max(true.max(), 1e-300)),
            "excess_elsewhere_nats": float((away - true2)[ok].max()) if ok.any() else float("nan"),
            "points_in_domain": int(ok.sum()), "points": int(ok.size)}
