"""The run tables: every number REPLICATION.md quotes, computed from the cached results, and the
claims table with verdicts decided by the rules below (not by hand).

Writes ``results/numbers.json`` and ``results/claims.md`` and prints the claims table.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from replication.common import REPO, RESULTS, Run, load
from replication.run_sensitivity import joint_name, runs as sensitivity_runs
from tpc import model
from tpc.results import jsonable
from tpc.scenario import Scenario

#: Horizontal distance (m) within which a UAV counts as "at" its hover point's x-y.
AT_XY_M = 1.0
#: Altitude (m) above the hover altitude that counts as "waiting at altitude".
WAIT_ALT_M = 5.0
#: Spread of descent-end slots, as a fraction of m, that counts as "descending almost together".
TOGETHER_FRAC = 0.1


def _sum_rate(run_or_sc, q, p) -> np.ndarray:
    sc = run_or_sc.scenario if isinstance(run_or_sc, Run) else run_or_sc
    return model.sum_rate_bps_hz(sc, q[:, :, 1:-1], p[:, 1:-1])


def qualitative(sc: Scenario, q: np.ndarray, m: int) -> dict[str, Any]:
    """The seed's qualitative claims (§V.C) measured on a fly-hover-fly trajectory q [3, K, N+2]."""
    K = sc.K
    hover = q[:, :, m]  # [3, K]
    dist_bs = np.linalg.norm(hover[0:2] - sc.bs_m.T[0:2], axis=0)
    dist_start = np.linalg.norm(sc.uav_start_m.T[0:2] - sc.bs_m.T[0:2], axis=0)
    alt_above = hover[2] - sc.h_min_m
    out_leg = q[:, :, : m + 1]
    # UAV 1: altitude above its hover altitude when it first reaches its hover x-y
    xy_gap = np.linalg.norm(out_leg[0:2, 0, :] - hover[0:2, 0, None], axis=0)
    first = int(np.argmax(xy_gap <= AT_XY_M))
    wait = float(out_leg[2, 0, first] - hover[2, 0])
    # end of each climbing UAV's final descent: first slot after which it stays within 0.5 m of hover z
    ends = []
    for k in range(K):
        z = out_leg[2, k]
        if z.max() <= hover[2, k] + 1.0:
            continue
        above = np.flatnonzero(z > hover[2, k] + 0.5)
        ends.append(int(above[-1]) + 1)
    spread = (max(ends) - min(ends)) if len(ends) >= 2 else 0
    return {
        "hover_to_bs_m": dist_bs.tolist(),
        "hover_to_bs_fraction_of_start_distance": (dist_bs / np.maximum(dist_start, 1e-9)).tolist(),
        "hover_altitude_above_h_min_m": alt_above.tolist(),
        "hover_near_bs_at_h_min": bool(np.all(dist_bs <= 0.1 * np.maximum(dist_start, 1.0)) and np.all(alt_above <= 1.0)),
        "uav1_reaches_xy_at_slot": first,
        "uav1_altitude_above_hover_then_m": wait,
        "uav1_waits_at_altitude": bool(wait > WAIT_ALT_M),
        "descent_end_slots": ends,
        "descent_end_spread_slots": int(spread),
        "descend_almost_together": bool(len(ends) >= 2 and spread <= TOGETHER_FRAC * m),
        "max_altitude_m": float(q[2].max()),
    }


def steady_slot(s: np.ndarray) -> int:
    """First slot (1-based) at which the aggregate rate reaches 99% of its maximum."""
    return int(np.argmax(s >= 0.99 * s.max())) + 1


def seed_code_units(sc: Scenario, q: np.ndarray) -> dict[str, float]:
    """Rates as the seed authors' code computes them (model §9): gamma = G0_dB / (B * N0_dBm)
    taken as linear numbers, power "30" as 30 W, and rates multiplied by B * 1024."""
    gamma_code = sc.gain_1m_db / (sc.bandwidth_hz * sc.noise_psd_dbm_per_hz)
    p = np.full((sc.K, q.shape[2] - 2), 30.0)
    s = model.rates_nats(q[:, :, 1:-1], p, gamma_code, sc.bs_m).sum(axis=0) / math.log(2) * sc.bandwidth_hz * 1024
    return {"gamma_code": gamma_code, "average": float(s.mean()), "peak": float(s.max())}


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


def compute() -> dict[str, Any]:
    pipe, bench = load("seed-k4/pipeline"), load("seed-k4/full-horizon")
    traj, power = load("seed-k4/trajectory-only"), load("seed-k4/power-only")
    sc = pipe.scenario
    S = pipe.summary
    m = S["m"]
    s_init = _sum_rate(pipe, pipe.arrays["initial_q"], pipe.arrays["initial_p"])
    s_fin = _sum_rate(pipe, pipe.q, pipe.p)
    q_init = qualitative(sc, pipe.arrays["initial_q"], m)
    q_fin = qualitative(sc, pipe.q, m)
    flight = S["stages"]["flight_sca"]
    seed = {
        "m_L": S["m_L"], "m": m, "N": sc.slots, "slot_s": sc.slot_s,
        "hover_slots": sc.slots + 2 - 2 * m,
        "hover_sum_rate": S["hover_sum_rate_bps_hz"],
        "hover_sum_rate_p_max": S["hover_sum_rate_at_p_max_bps_hz"],
        "hover_points_m": pipe.q[:, :, m].T.tolist(),
        "hover_power_w": pipe.p[:, m].tolist(),
        "links_off": int(np.sum(pipe.p[:, m] < 1e-3 * sc.p_max_w)),
        "initial_sbar": float(s_init.mean()), "initial_peak": float(s_init.max()),
        "final_sbar": float(s_fin.mean()), "final_peak": float(s_fin.max()),
        "sca_start_sbar": float(_sum_rate(pipe, pipe.arrays["start_q"], pipe.arrays["start_p"]).mean()),
        "peak_ratio": float(s_fin.max() / s_init.max()), "sbar_ratio": float(s_fin.mean() / s_init.mean()),
        "steady_slot_initial": steady_slot(s_init), "steady_slot_final": steady_slot(s_fin),
        "init_source": S["stages"]["init"]["source"],
        "layered_feasible": S["stages"]["init"]["layered_feasible"],
        "layered_min_separation_m": float(np.min(model.min_separation_m(pipe.arrays["initial_q"][:, :, 1:-1]))),
        "final_min_separation_m": S["check"]["min_separation_m"],
        "final_clearance_m": S["check"]["continuous_clearance_m"],
        "flight_iterations": flight["iterations"], "flight_outcome": flight["outcome"],
        "hover_iterations": S["stages"]["hover"]["iterations"],
        "wall_time_s": S["wall_time_s"], "solver_time_s": S["solver_time_s"],
        "qualitative_initial": q_init, "qualitative_final": q_fin,
    }
    B = bench.summary
    bstage = B["stages"]["full_horizon_sca"]
    benchmark = {
        "sbar": B["final_average_sum_rate_bps_hz"], "peak": B["final_peak_sum_rate_bps_hz"],
        "iterations": bstage["iterations"], "outcome": bstage["outcome"],
        "wall_time_s": B["wall_time_s"], "solver_time_s": B["solver_time_s"],
        "speedup_wall": B["wall_time_s"] / S["wall_time_s"],
        "sbar_gain_pipeline_over_benchmark": S["final_average_sum_rate_bps_hz"] / B["final_average_sum_rate_bps_hz"] - 1.0,
    }
    ablations = {
        "trajectory_only_sbar": traj.summary["final_average_sum_rate_bps_hz"],
        "power_only_sbar": power.summary["final_average_sum_rate_bps_hz"],
    }
    sens = []
    for name, changes in sensitivity_runs():
        r = load(name)
        rs = r.summary
        qual = qualitative(r.scenario, r.q, rs["m"])
        sens.append({
            "name": name, "p_max_w": r.scenario.p_max_w, "slots": r.scenario.slots, "m": rs["m"],
            "initial_sbar": rs["initial_average_sum_rate_bps_hz"], "final_sbar": rs["final_average_sum_rate_bps_hz"],
            "hover_sum_rate": rs["hover_sum_rate_bps_hz"], "hover_sum_rate_p_max": rs["hover_sum_rate_at_p_max_bps_hz"],
            "links_off": int(np.sum(r.p[:, rs["m"]] < 1e-3 * r.scenario.p_max_w)),
            "uav1_waits_at_altitude": qual["uav1_waits_at_altitude"],
            "descend_almost_together": qual["descend_almost_together"],
            "hover_near_bs_at_h_min": qual["hover_near_bs_at_h_min"],
            "wall_time_s": rs["wall_time_s"],
        })
    units = {
        "si_initial_peak": seed["initial_peak"], "si_final_peak": seed["final_peak"],
        "noise_w": sc.noise_w, "gamma0": sc.gamma0_per_w,
        "snr_100m_db": 10 * math.log10(sc.gamma0_per_w * sc.p_max_w / 100.0**2),
        "code_initial": seed_code_units(sc, pipe.arrays["initial_q"]),
        "code_final": seed_code_units(sc, pipe.q),
    }
    witness = nonconcavity_witness(sc, pipe.q, pipe.p, m)
    numbers_default = default_scheme(pipe, bench, load("seed-k4/joint"), sens)
    runtime = json.loads((RESULTS / "runtime.json").read_text()) if (RESULTS / "runtime.json").is_file() else {}
    numbers = {"seed": seed, "benchmark": benchmark, "ablations": ablations, "sensitivity": sens,
               "units": units, "nonconvexity": witness, "default": numbers_default, "versions": S["versions"], "settings": S["settings"],
               "compute_wall_s_uncached": float(sum(load(n).summary["wall_time_s"] for n in all_names())),
               "runtime": runtime}
    from replication import sweep_numbers

    numbers["sweep"] = sweep_numbers.compute()
    numbers["claims"] = claims_rows(numbers)
    numbers["claims_default"] = default_claims_rows(numbers)
    numbers["text"] = sentences(numbers)
    return jsonable(numbers)


def sentences(n: dict[str, Any]) -> dict[str, str]:
    """Sentences of REPLICATION.md whose truth depends on the results, decided here."""
    s, a, sens = n["seed"], n["ablations"], n["sensitivity"]
    off = [i + 1 for i, pw in enumerate(s["hover_power_w"]) if pw < 1e-3]
    links = ("no link is switched off" if not off else
             f"the sum-rate optimum switches off UAV {', '.join(map(str, off))} "
             f"(hover power below 1 mW): the objective has no fairness term")
    t, pw = a["trajectory_only_sbar"], a["power_only_sbar"]
    bigger = "power control" if pw > t else "trajectory design"
    both = s["final_sbar"] > max(t, pw)
    abl = (f"{bigger[0].upper() + bigger[1:]} contributes more than "
           f"{'trajectory design' if bigger == 'power control' else 'power control'} here"
           + (", and the two together more than either." if both else "; together they gain no more than the better alone."))
    near = sum(r["hover_near_bs_at_h_min"] for r in sens)
    wait = sum(r["uav1_waits_at_altitude"] for r in sens)
    tog = sum(r["descend_almost_together"] for r in sens)
    sens_text = (f"Across the {len(sens)} runs the hover points sit next to their BSs at H_min in {near}, "
                 f"UAV 1 waits at altitude in {wait}, and the UAVs descend almost together in {tog}.")
    verdicts = [r["verdict"] for r in n["claims"]]
    overview = (f"Of the {len(verdicts)} claims checked, {verdicts.count('reproduced')} reproduce, "
                f"{verdicts.count('reproduced qualitatively')} reproduce qualitatively and "
                f"{verdicts.count('not reproduced')} do not.")
    gain = n["benchmark"]["sbar_gain_pipeline_over_benchmark"]
    rate = ("better in rate" if gain > 1e-3 else "equal in rate (within 0.1%)" if gain >= -1e-3 else "lower in rate")
    return {"links_off": links, "ablations": abl, "sensitivity": sens_text, "overview": overview,
            "benchmark_rate": f"{rate}, {100 * gain:+.2f}%"}


def all_names() -> list[str]:
    return ["seed-k4/pipeline", "seed-k4/full-horizon", "seed-k4/joint", "seed-k4/pipeline-bare", "seed-k4/trajectory-only",
            "seed-k4/power-only"] + [n for n, _ in sensitivity_runs()] + [joint_name(n) for n, _ in sensitivity_runs()]


def default_scheme(pipe: Run, bench: Run, joint: Run, sens: list[dict[str, Any]]) -> dict[str, Any]:
    """The default scheme (joint) beside the seed's method (pipeline): seed-k4 and every
    sensitivity run, and what claims 3, 9 and 10 become with it."""
    sc = joint.scenario
    J, S, B = joint.summary, pipe.summary, bench.summary
    m = J["m"]
    s_j = _sum_rate(joint, joint.q, joint.p)
    # the hover slot m: its rate with the scheme's powers and with every link at P_max
    hover_q, hover_p = joint.q[:, :, m:m + 1], joint.p[:, m:m + 1]
    hover_rate = float(model.sum_rate_bps_hz(sc, hover_q, hover_p)[0])
    hover_rate_pmax = float(model.sum_rate_bps_hz(sc, hover_q, np.full_like(hover_p, sc.p_max_w))[0])
    rows = []
    for r in sens:
        jr = load(joint_name(r["name"])).summary
        rows.append({"name": r["name"], "p_max_w": r["p_max_w"], "slots": r["slots"],
                     "seed_sbar": r["final_sbar"], "joint_sbar": jr["final_average_sum_rate_bps_hz"],
                     "gain": jr["final_average_sum_rate_bps_hz"] / r["final_sbar"] - 1.0,
                     "seed_m": r["m"], "joint_m": jr["m"],
                     "seed_wall_s": r["wall_time_s"], "joint_wall_s": jr["wall_time_s"]})
    cand = J["stages"]["candidates"]
    bare = load("seed-k4/pipeline-bare").summary
    schemes = []
    for label, summ in (("seed, bare (no on/off hover starts, no extrapolation, no polish)", bare),
                        ("pipeline (the seed's method as run here)", S), ("full-horizon benchmark", B),
                        ("joint (default)", J)):
        st = summ["stages"]
        flight = st.get("flight_sca", st.get("full_horizon_sca", {}))
        schemes.append({"scheme": label, "sbar": summ["final_average_sum_rate_bps_hz"], "m": summ.get("m"),
                        "flight_iterations": flight.get("iterations"), "wall_time_s": summ["wall_time_s"]})
    return {
        "schemes": schemes,
        "sbar": J["final_average_sum_rate_bps_hz"], "peak": float(s_j.max()), "m": m, "m_L": J["m_L"],
        "seed_sbar": S["final_average_sum_rate_bps_hz"],
        "gain_over_seed": J["final_average_sum_rate_bps_hz"] / S["final_average_sum_rate_bps_hz"] - 1.0,
        "gain_over_benchmark": J["final_average_sum_rate_bps_hz"] / B["final_average_sum_rate_bps_hz"] - 1.0,
        "wall_time_s": J["wall_time_s"], "seed_wall_time_s": S["wall_time_s"],
        "speedup_over_benchmark": B["wall_time_s"] / J["wall_time_s"],
        "hover_rate": hover_rate, "hover_rate_p_max": hover_rate_pmax,
        "links_off_at_hover": int(np.sum(joint.p[:, m] < 1e-3 * sc.p_max_w)),
        "candidates": len(cand["table"]), "chosen_candidate": cand["chosen"],
        "refined": bool(J["stages"].get("refine", {}).get("kept", False)),
        "flight_iterations": J["stages"]["flight_sca"]["iterations"],
        "refine_iterations": J["stages"].get("refine", {}).get("iterations", 0), "half_slots": sc.half_slots,
        "sensitivity": rows, "sensitivity_runs": len(rows),
        "sensitivity_joint_ge_seed": int(sum(r["joint_sbar"] >= r["seed_sbar"] * (1 - 1e-9) for r in rows)),
    }


def default_claims_rows(n: dict[str, Any]) -> list[dict[str, str]]:
    """Claims 3, 9 and 10 re-computed with the default scheme (same rules as the seed-method rows)."""
    d, b = n["default"], n["benchmark"]
    rows = []

    def row(claim, ours, verdict, reason):
        number, text = claim.split(". ", 1)
        rows.append({"number": int(number), "claim": text, "seed": "yes", "ours": ours, "verdict": verdict,
                     "reason": reason})

    hov = d["hover_rate"] > d["hover_rate_p_max"]
    row("3. Power control at the hover points beats full power",
        f"{d['hover_rate']:.3f} vs {d['hover_rate_p_max']:.3f} bit/s/Hz at P_max at the hover slot m = {d['m']}; "
        f"{d['links_off_at_hover']} of {len(n['seed']['hover_power_w'])} links off", "reproduced" if hov else "not reproduced",
        "per-slot power allocation at the joint scheme's hover positions")
    g = d["gain_over_benchmark"]
    row("9. Fly-hover-fly achieves a higher rate than the benchmark strategy",
        f"S-bar {d['sbar']:.4f} vs {b['sbar']:.4f} bit/s/Hz ({100 * g:+.2f}%)",
        "reproduced" if g > 1e-3 else "not reproduced",
        "rule: more than 0.1% higher; the benchmark is the seed's full-horizon SCA from the seed method's start")
    row("10. Fly-hover-fly is computationally more efficient than the benchmark",
        f"{d['wall_time_s']:.1f} s vs {b['wall_time_s']:.1f} s wall (x{d['speedup_over_benchmark']:.1f})",
        "reproduced" if d["speedup_over_benchmark"] > 1.0 else "not reproduced",
        f"rule: less wall time than the benchmark; the default ran {d['candidates']} hover candidates (in worker "
        f"processes), the chosen one {d['flight_iterations']} flight iterations on m = {d['m']} slots and "
        f"{d['refine_iterations']} refinement iterations on {d['half_slots']} slots; the benchmark "
        f"{b['iterations']} iterations on N = {n['seed']['N']} slots")
    return rows


def claims_rows(n: dict[str, Any]) -> list[dict[str, str]]:
    """Each seed claim, its number in the seed, ours, a verdict decided by a stated rule, and why."""
    s, b, qf, qi = n["seed"], n["benchmark"], n["seed"]["qualitative_final"], n["seed"]["qualitative_initial"]
    sens = n["sensitivity"]
    rows = []

    def row(claim, seed_value, ours, verdict, reason):
        rows.append({"claim": claim, "seed": seed_value, "ours": ours, "verdict": verdict, "reason": reason})

    ratio_ok = 2.5 <= s["peak_ratio"] <= 3.5
    row("Peak aggregate rate rises from about 3.5 to above 11, about 3 times (Fig. 3)", "3.5 -> 11 (x3.1)",
        f"{s['initial_peak']:.2f} -> {s['final_peak']:.2f} bit/s/Hz (x{s['peak_ratio']:.2f}); "
        f"S-bar {s['initial_sbar']:.2f} -> {s['final_sbar']:.2f} (x{s['sbar_ratio']:.2f})",
        "reproduced" if ratio_ok else "not reproduced",
        "in SI units the links run at about 30 dB SNR, where rate grows with log(SNR): optimisation adds "
        "bits, it cannot triple them; the seed's factor 3 belongs to the low-SNR regime its unit error creates "
        "(see the unit question)")
    row("Optimisation raises the sum rate over the initial trajectory", "yes",
        f"S-bar +{100 * (s['sbar_ratio'] - 1):.1f}%", "reproduced" if s["sbar_ratio"] > 1 else "not reproduced",
        "SCA from a feasible start never lowers the true objective")
    hov = s["hover_sum_rate"] > s["hover_sum_rate_p_max"]
    row("Power control at the hover points beats full power", "implied (power control)",
        f"{s['hover_sum_rate']:.3f} vs {s['hover_sum_rate_p_max']:.3f} bit/s/Hz at P_max; "
        f"{s['links_off']} of {len(s['hover_power_w'])} links switched off",
        "reproduced" if hov else "not reproduced", "the sum-rate optimum silences the most interfering link")
    row("Hover points lie near their BSs, close to H_min (§V.C)", "yes",
        "distance to BS " + ", ".join(f"{d:.1f}" for d in qf["hover_to_bs_m"]) + " m; altitude above H_min "
        + ", ".join(f"{a:.2f}" for a in qf["hover_altitude_above_h_min_m"]) + " m",
        "reproduced" if qf["hover_near_bs_at_h_min"] else "reproduced qualitatively",
        "rule: within 10% of the start-BS distance and within 1 m of H_min")
    lower = qf["max_altitude_m"] < qi["max_altitude_m"]
    row("Optimised trajectories fly lower than the initial ones (§V.C)", "yes",
        f"max altitude {qi['max_altitude_m']:.1f} -> {qf['max_altitude_m']:.1f} m",
        "reproduced" if lower else "not reproduced", "lower flight shortens the links")
    n_wait = sum(r["uav1_waits_at_altitude"] for r in sens)
    row("UAV 1 arrives early and waits at altitude before descending (§V.C)", "yes",
        f"seed-k4: {qf['uav1_altitude_above_hover_then_m']:.1f} m above its hover altitude on arrival; "
        f"waits in {n_wait} of {len(sens)} sensitivity runs",
        "reproduced" if qf["uav1_waits_at_altitude"] else "not reproduced",
        f"rule: more than {WAIT_ALT_M:g} m above hover altitude when first within {AT_XY_M:g} m of its hover x-y; "
        "UAV 1 has the shortest flight, so its layer is H_min, and climbing only lengthens its link")
    n_tog = sum(r["descend_almost_together"] for r in sens)
    row("The UAVs descend to their hover points almost simultaneously (§V.C)", "yes",
        f"seed-k4: descents end at slots {qf['descent_end_slots']} (spread {qf['descent_end_spread_slots']} of "
        f"m = {s['m']}); together in {n_tog} of {len(sens)} sensitivity runs",
        "reproduced" if qf["descend_almost_together"] else "not reproduced",
        f"rule: spread <= {TOGETHER_FRAC:g} m slots; "
        + ("SCA keeps the staggered descents of its start (a local optimum)" if not qf["descend_almost_together"]
           else "the coordinated descent appears"))
    row("The optimisation avoids collisions (§V.C)", "yes (their published data: 15.9 m < d_min)",
        f"min separation {s['final_min_separation_m']:.3f} m, continuous-time clearance {s['final_clearance_m']:.2f} m",
        "reproduced" if s["final_min_separation_m"] >= 20.0 * (1 - 1e-6) else "not reproduced",
        "the exact linearisation (eq. 17 with the -||q_bar_k - q_bar_j||^2 term) is an inner approximation")
    gain = b["sbar_gain_pipeline_over_benchmark"]
    if gain > 1e-3:
        verdict, why = "reproduced", "the reduction also ends at a better local optimum here"
    elif gain >= -1e-3:
        verdict, why = "not reproduced", ("equal within 0.1%: both are SCA from the same start, and the full-horizon "
                                          "SCA optimises a superset (it may also move the hover points)")
    else:
        verdict, why = "not reproduced", ("the full-horizon SCA ends higher: it optimises a superset of the "
                                          "pipeline's variables (it may also move the hover points)")
    row("Fly-hover-fly achieves a higher rate than the benchmark strategy (abstract)", "yes",
        f"S-bar {s['final_sbar']:.4f} vs {b['sbar']:.4f} bit/s/Hz ({100 * gain:+.2f}%)", verdict, why)
    row("Fly-hover-fly is computationally more efficient than the benchmark (abstract)", "yes",
        f"{s['wall_time_s']:.1f} s vs {b['wall_time_s']:.1f} s wall (x{b['speedup_wall']:.1f}); "
        f"solver {s['solver_time_s']:.1f} s vs {b['solver_time_s']:.1f} s",
        "reproduced" if b["speedup_wall"] > 1.0 else "not reproduced",
        f"the flight phase has m - 1 = {s['m'] - 1} free slots instead of N = {s['N']}")
    row("UAVs reach the steady (maximum) rate sooner after optimisation (§V.C)", "yes",
        f"99% of peak at slot {s['steady_slot_initial']} -> {s['steady_slot_final']}",
        "reproduced" if s["steady_slot_final"] < s["steady_slot_initial"] else "not reproduced",
        f"both arrive at the hover points at slot m = {s['m']}; the optimised rate gets within 1% of its peak "
        f"{s['steady_slot_initial'] - s['steady_slot_final']} slots earlier than the initial one")
    return rows


def claims_markdown(rows: list[dict[str, str]]) -> str:
    out = ["| # | seed claim | seed | ours | verdict | why |", "|---|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        out.append(f"| {i} | {r['claim']} | {r['seed']} | {r['ours']} | **{r['verdict']}** | {r['reason']} |")
    return "\n".join(out)


def main() -> None:
    numbers = compute()
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "numbers.json").write_text(json.dumps(numbers, indent=2, allow_nan=False) + "\n")
    (RESULTS / "claims.md").write_text(claims_markdown(numbers["claims"]) + "\n")
    print("claims:")
    for i, r in enumerate(numbers["claims"], 1):
        print(f"  {i:2d}. [{r['verdict']}] {r['claim']}\n      seed: {r['seed']} | ours: {r['ours']}")
    print(f"  wrote {(RESULTS / 'numbers.json').relative_to(REPO)} and results/claims.md")


if __name__ == "__main__":
    main()
