"""The run tables: every number REPLICATION.md quotes, computed from the cached results, and the
claims tables (the seed's method, and the default scheme by the same rules) with verdicts decided
by the rules below, not by hand.

Writes ``results/numbers.json`` and ``results/claims.md`` and prints the claims table. Nothing
machine-dependent goes into the numbers (no wall or solver times, no platform or interpreter
string); `make timings` (``replication/timings.py``) measures those and writes TIMINGS.md.
Floats are rounded to ``SIGNIFICANT`` digits, so that noise far below any quoted digit cannot
change the tracked ``replication/numbers.json``.
"""

from __future__ import annotations

import json
import math
import tomllib
from typing import Any

import numpy as np

from replication import captions, errata, measures as M
from replication.run_seed import ASYMMETRIC_STARTS, BARE, FAIR_OBJECTIVES, LONG_SLOTS, asymmetric_starts
from replication.common import REPO, RESULTS, Run, load
from replication.run_sensitivity import joint_name, runs as sensitivity_runs
from replication.sweep_numbers import TIE
from tpc.model import rates as model
from tpc.algorithms.initial import layer_altitudes_m
from tpc.core.durable import jsonable

#: Significant digits kept of every float in numbers.json.
SIGNIFICANT = 10
#: The seed's N >> M read as: at least this many hover slots per flight slot.
N_GG_M_FACTOR = 10
#: A full-horizon answer is symmetric (Lemma 1) when its transmitting UAVs' largest |q[n] - q[N+1-n]| is at most this (m).
SYMMETRY_TOL_M = 0.01
#: Every threshold a verdict rests on is re-applied at these multiples of its value: the verdict is
#: "stable" when it is the same at all of them, else "fragile" (said in the row).
PERTURB = (0.5, 2.0)
#: A reference answer from another solver, copied into the repository with its provenance
#: (replication/anchors/README.md); read for the best-known value only, checked by the exact checker.
ANCHOR = REPO / "replication" / "anchors" / "seed-k4-ipopt-best.npz"

#: Values the seed report prints (§V.C), quoted in the claims table and REPLICATION.md.
SEED_REPORT = {"initial_peak": 3.5, "final_peak": 11.0, "factor": 3.0}

REPRODUCED, QUALITATIVE, NOT = "reproduced", "reproduced qualitatively", "not reproduced"
#: The robustness label of a rule without a threshold of its own (its row says why).
NO_THRESHOLD = "no threshold"
#: The default scheme is the package's method, not the seed's: its table says whether a claim holds for it.
FOR_DEFAULT = {REPRODUCED: "holds for the default", QUALITATIVE: "holds qualitatively for the default",
               NOT: "does not hold for the default"}
TIMED, NOT_CHECKABLE = "timed: see TIMINGS.md", "not checkable"


def rounded(value: Any) -> Any:
    """``value`` with every float rounded to SIGNIFICANT significant digits."""
    if isinstance(value, dict):
        return {k: rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [rounded(v) for v in value]
    if isinstance(value, float) and math.isfinite(value):
        return float(f"{value:.{SIGNIFICANT}g}")
    return value


def uavs(ks: list[int]) -> str:
    """'UAV 2' / 'UAVs 1, 3 and 4' / 'no UAV'."""
    if not ks:
        return "no UAV"
    if len(ks) == 1:
        return f"UAV {ks[0]}"
    return "UAVs " + ", ".join(map(str, ks[:-1])) + f" and {ks[-1]}"


def _loops(summary: dict, stage: str) -> list[dict]:
    return summary["stages"].get(stage, {}).get("loops", [])


def scheme_numbers(run: Run) -> dict[str, Any]:
    """Everything the claims measure on one fly-hover-fly run (pipeline or joint) of seed-k4."""
    sc, S = run.scenario, run.summary
    m = S["m"]
    iq, ip = run.arrays["initial_q"], run.arrays["initial_p"]
    sq, sp = run.arrays["start_q"], run.arrays["start_p"]
    s_init, s_start, s_fin = M.slot_rates(sc, iq, ip), M.slot_rates(sc, sq, sp), M.slot_rates(sc, run.q, run.p)
    hover_q, hover_p = run.q[:, :, m:m + 1], run.p[:, m:m + 1]
    flight = S["stages"]["flight_sca"]
    layered_res = model.residuals(sc, iq, None, free_slots=slice(1, sc.slots + 1))
    q_fin = M.qualitative(sc, run.q, run.p, m)
    # the seed's text read literally (every UAV first ascends; tpc.algorithms.initial.LAYER_READINGS):
    # the same construction from the same hover points, layers d_min higher
    q_h = iq[:, :, m]
    aq, ap = M.ascend_initial(sc, iq, m)
    s_asc = M.slot_rates(sc, aq, ap)
    asc_res = model.residuals(sc, aq, None, free_slots=slice(1, sc.slots + 1))
    q_asc = M.qualitative(sc, aq, ap, m, run.p)
    return {
        "m_L": S["m_L"], "m": m, "N": sc.slots, "slot_s": sc.slot_s, "h_min_m": sc.h_min_m, "p_max_w": sc.p_max_w,
        "d_min_m": sc.d_min_m,
        "hover_slots": sc.slots + 2 - 2 * m, "flight_slots": 2 * (m - 1),
        "hover_share_of_objective": float((sc.slots + 2 - 2 * m) * s_fin[m - 1] / s_fin.sum()),
        "hover_sum_rate": S["hover_sum_rate_bps_hz"], "hover_sum_rate_p_max": S["hover_sum_rate_at_p_max_bps_hz"],
        "hover_rate_final": float(model.sum_rate_bps_hz(sc, hover_q, hover_p)[0]),
        "hover_rate_final_p_max": float(model.sum_rate_bps_hz(sc, hover_q, np.full_like(hover_p, sc.p_max_w))[0]),
        "hover_points_m": run.q[:, :, m].T.tolist(), "hover_power_w": run.p[:, m].tolist(),
        "links_off": int(np.sum(run.p[:, m] < M.SILENT_FRAC * sc.p_max_w)),
        "initial_sbar": float(s_init.mean()), "initial_peak": float(s_init.max()),
        "sca_start_sbar": float(s_start.mean()),
        "final_sbar": float(s_fin.mean()), "final_peak": float(s_fin.max()),
        "peak_ratio": float(s_fin.max() / s_init.max()), "sbar_ratio": float(s_fin.mean() / s_init.mean()),
        "gain_over_start": float(s_fin.mean() / s_start.mean() - 1.0),
        "steady_initial": M.steady_slots(s_init), "steady_final": M.steady_slots(s_fin),
        "init_source": S["stages"].get("init", {}).get("source", "per candidate"),
        "layered_feasible": bool(np.min(model.min_separation_m(iq[:, :, 1:-1])) >= sc.d_min_m * (1 - 1e-6)),
        "layered_min_separation_m": float(np.min(model.min_separation_m(iq[:, :, 1:-1]))),
        "layered_worst_motion_residual": float(max(layered_res.altitude, layered_res.speed_level,
                                                   layered_res.speed_vertical)),
        "final_min_separation_m": S["check"]["min_separation_m"],
        "final_clearance_m": S["check"]["continuous_clearance_m"],
        "flight_iterations": flight["iterations"], "flight_outcome": flight["outcome"],
        "flight_subproblem_slots": m - 1 if not flight.get("hover_slot_free") else m,
        "hover_iterations": S["stages"]["hover"]["iterations"],
        "fpp_iterations": sum(lp["iterations"] for lp in _loops(S, "fewest_slots")),
        "qualitative_initial": M.qualitative(sc, iq, ip, m, run.p),
        "layered_descents_all": M.descents(sc, iq, m, list(range(1, sc.K + 1))),
        "qualitative_start": M.qualitative(sc, sq, sp, m, run.p),
        "qualitative_final": q_fin,
        "lower_than_layered": M.lower_flight(q_fin, M.qualitative(sc, iq, ip, m, run.p), q_fin["transmitting"]),
        "lower_than_start": M.lower_flight(q_fin, M.qualitative(sc, sq, sp, m, run.p), q_fin["transmitting"]),
        "form": M.fly_hover_fly_form(sc, run.q, run.p),
        "together_perturbed": M.together_perturbed(sc, run.q, run.p, m),
        "near_perturbed": M.near_perturbed(sc, run.q, run.p, m),
        "ascend": {
            "layers_m": _list(layer_altitudes_m(sc, q_h, "ascend")),
            "layers_h_min_m": _list(layer_altitudes_m(sc, q_h, "h_min")),
            "initial_sbar": float(s_asc.mean()), "initial_peak": float(s_asc.max()),
            "peak_ratio": float(s_fin.max() / s_asc.max()), "sbar_ratio": float(s_fin.mean() / s_asc.mean()),
            "min_separation_m": float(np.min(model.min_separation_m(aq[:, :, 1:-1]))),
            "worst_motion_residual": float(max(asc_res.altitude, asc_res.speed_level, asc_res.speed_vertical)),
            "qualitative": q_asc,
            "lower_than_layered": M.lower_flight(q_fin, q_asc, q_fin["transmitting"]),
            "descents_all": M.descents(sc, aq, m, list(range(1, sc.K + 1))),
        },
    }


def _z(x: float, digits: int) -> str:
    """``x`` with ``digits`` decimals, never "-0"."""
    return f"{round(x, digits) + 0.0:.{digits}f}"


def _list(a) -> list | None:
    return None if a is None else [float(v) for v in a]


def sensitivity(pipe: Run) -> dict[str, Any]:
    """Every sensitivity run of both schemes, which of them are one computation (same cache key),
    and which share a flight phase (measures.same_flight_phase)."""
    rows = []
    runs = {}
    for name, _ in sensitivity_runs():
        for scheme, folder in (("seed", name), ("default", joint_name(name))):
            r = load(folder)
            runs[folder] = r
            rs = r.summary
            qual = M.qualitative(r.scenario, r.q, r.p, rs["m"])
            s = M.slot_rates(r.scenario, r.q, r.p)
            m = rs["m"]
            rows.append({
                "name": name, "scheme": scheme, "folder": folder, "p_max_w": r.scenario.p_max_w,
                "slots": r.scenario.slots, "m": m,
                "initial_sbar": rs["initial_average_sum_rate_bps_hz"], "final_sbar": rs["final_average_sum_rate_bps_hz"],
                "hover_rate": float(s[m - 1]),
                "hover_rate_p_max": float(model.sum_rate_bps_hz(r.scenario, r.q[:, :, m:m + 1],
                                                                np.full((r.scenario.K, 1), r.scenario.p_max_w))[0]),
                "links_off": int(np.sum(r.p[:, m] < M.SILENT_FRAC * r.scenario.p_max_w)),
                "silent": qual["silent"],
                "uav1_waits_at_altitude": qual["uav1_waits_at_altitude"],
                "descend_almost_together": qual["descend_almost_together"],
                "hover_near_bs_at_h_min": qual["hover_near_bs_at_h_min"],
                "hover_slots": r.scenario.slots + 2 - 2 * m, "flight_slots": 2 * (m - 1),
                "n_gg_m": bool(r.scenario.slots + 2 - 2 * m >= N_GG_M_FACTOR * 2 * (m - 1)),
                "hover_share_of_objective": float((r.scenario.slots + 2 - 2 * m) * s[m - 1] / s.sum()),
                "key": r.meta["key"],
            })
    # distinct computations and flight phases, per scheme, in table order (the first of a group represents it)
    for scheme in ("seed", "default"):
        mine = [r for r in rows if r["scheme"] == scheme]
        for i, r in enumerate(mine):
            same = next((o for o in mine[:i] if o["key"] == r["key"]), None)
            r["copy_of"] = None if same is None else same["name"]
            phase = next((o for o in mine[:i] if o["copy_of"] is None
                          and M.same_flight_phase(runs[o["folder"]], runs[r["folder"]])), None)
            r["flight_phase_of"] = None if phase is None else phase["name"]
            r["distinct"] = same is None
            r["distinct_flight"] = phase is None
    seed_rows = [r for r in rows if r["scheme"] == "seed"]
    joint_rows = [r for r in rows if r["scheme"] == "default"]
    pairs = []
    for a, b in zip(seed_rows, joint_rows):
        pairs.append({"name": a["name"], "p_max_w": a["p_max_w"], "slots": a["slots"], "seed_sbar": a["final_sbar"],
                      "joint_sbar": b["final_sbar"], "gain": b["final_sbar"] / a["final_sbar"] - 1.0,
                      "seed_m": a["m"], "joint_m": b["m"], "distinct": a["distinct"] and b["distinct"]})

    def count(rs: list[dict], key: str, over: str) -> dict[str, int]:
        sel = [r for r in rs if r[over]]
        return {"yes": int(sum(bool(r[key]) for r in sel)), "of": len(sel)}

    summary = {}
    for scheme, rs in (("seed", seed_rows), ("default", joint_rows)):
        summary[scheme] = {
            "runs": len(rs), "distinct": int(sum(r["distinct"] for r in rs)),
            "distinct_flight": int(sum(r["distinct_flight"] for r in rs)),
            "waits": count(rs, "uav1_waits_at_altitude", "distinct_flight"),
            "together": count(rs, "descend_almost_together", "distinct_flight"),
            "near": count(rs, "hover_near_bs_at_h_min", "distinct_flight"),
            "n_gg_m": count(rs, "n_gg_m", "distinct"),
            "max_hover_share": float(max(r["hover_share_of_objective"] for r in rs)),
            "max_hover_to_flight": float(max(r["hover_slots"] / max(r["flight_slots"], 1) for r in rs)),
        }
    for r in rows:
        del r["key"], r["folder"]  # grouping only: a cache key changes with every solver edit
    distinct_pairs = [p for p in pairs if p["distinct"]]
    summary["joint_ge_seed"] = {"yes": int(sum(p["joint_sbar"] >= p["seed_sbar"] * (1 - 1e-9) for p in distinct_pairs)),
                                "of": len(distinct_pairs)}
    return {"rows": seed_rows, "joint_rows": joint_rows, "pairs": pairs, "summary": summary}


def compute() -> dict[str, Any]:
    pipe, bench, joint = load("seed-k4/pipeline"), load("seed-k4/full-horizon"), load("seed-k4/joint")
    traj, power, bare = load("seed-k4/trajectory-only"), load("seed-k4/power-only"), load("seed-k4/pipeline-bare")
    sc = pipe.scenario
    seed = scheme_numbers(pipe)
    m = seed["m"]
    default = scheme_numbers(joint)
    B = bench.summary
    bstage = B["stages"]["full_horizon_sca"]
    benchmark = {
        "sbar": B["final_average_sum_rate_bps_hz"], "peak": B["final_peak_sum_rate_bps_hz"],
        "iterations": bstage["iterations"], "outcome": bstage["outcome"],
        "sbar_gain_pipeline_over_benchmark": seed["final_sbar"] / B["final_average_sum_rate_bps_hz"] - 1.0,
        "form": M.fly_hover_fly_form(sc, bench.q, bench.p),
        "final_clearance_m": B["check"]["continuous_clearance_m"],
        "advantage_over_pipeline": M.advantage(sc, pipe.q, pipe.p, bench.q, bench.p, m),
    }
    J = joint.summary
    cand = J["stages"]["candidates"]
    default.update({
        "gain_over_seed": default["final_sbar"] / seed["final_sbar"] - 1.0,
        "gain_over_benchmark": default["final_sbar"] / benchmark["sbar"] - 1.0,
        "advantage_over_benchmark": M.advantage(sc, bench.q, bench.p, joint.q, joint.p, default["m"]),
        "candidates": len(cand["table"]), "chosen_candidate": cand["chosen"],
        "refined": bool(J["stages"].get("refine", {}).get("kept", False)),
        "flight_loops": [{"stage": lp["stage"], "iterations": lp["iterations"]} for lp in _loops(J, "flight_sca")],
        "flight_iterations_all": sum(lp["iterations"] for lp in _loops(J, "flight_sca")),
        "refine_iterations": J["stages"].get("refine", {}).get("iterations", 0), "half_slots": sc.half_slots,
    })
    bare_n = scheme_numbers(bare)
    bare_n.update({"gain_over_benchmark": bare_n["final_sbar"] / benchmark["sbar"] - 1.0,
                   "advantage_over_benchmark": M.advantage(sc, bare.q, bare.p, bench.q, bench.p, bare_n["m"]),
                   "is_seed_scheme": seed_scheme_equals_bare(sc)})
    schemes = []
    for label, summ in (("seed, bare (no on/off hover starts, no extrapolation, no polish)", bare.summary),
                        ("pipeline (the seed's method as run here)", pipe.summary), ("full-horizon benchmark", B),
                        ("joint (default)", J)):
        st = summ["stages"]
        loops = st.get("flight_sca", st.get("full_horizon_sca", {})).get("loops", [])
        schemes.append({"scheme": label, "sbar": summ["final_average_sum_rate_bps_hz"], "m": summ.get("m"),
                        "flight_iterations": sum(lp["iterations"] for lp in loops)})
    default["schemes"] = schemes
    ablations = {"trajectory_only_sbar": traj.summary["final_average_sum_rate_bps_hz"],
                 "power_only_sbar": power.summary["final_average_sum_rate_bps_hz"]}
    units = {
        "si_initial_peak": seed["initial_peak"], "si_final_peak": seed["final_peak"],
        "si_final_peak_bit_per_s": seed["final_peak"] * sc.bandwidth_hz, "bandwidth_mhz": sc.bandwidth_hz / 1e6,
        "noise_w": sc.noise_w, "gamma0": sc.gamma0_per_w,
        "snr_100m_db": 10 * math.log10(sc.gamma0_per_w * sc.p_max_w / 100.0**2),
        "code_initial": M.seed_code_units(sc, pipe.arrays["initial_q"]),
        "code_final": M.seed_code_units(sc, pipe.q),
    }
    units["code_peak_ratio"] = units["code_final"]["peak"] / units["code_initial"]["peak"]
    names = all_names()
    keys = [load(nm).meta["key"] for nm in names]
    pins = dict(line.split("==", 1) for line in (REPO / "requirements.lock").read_text().split()
                if "==" in line)
    versions = {k: v for k, v in pipe.summary["versions"].items() if k not in ("python", "platform")}
    numbers: dict[str, Any] = {
        "fairness": fairness(sc, default["final_sbar"]),
        "seed_report": SEED_REPORT, "seed": seed, "bare": bare_n, "benchmark": benchmark, "ablations": ablations,
        "default": default, "symmetry": symmetry(pipe, bench), "long_horizon": long_horizon(load(f"seed-k4/pipeline-n{LONG_SLOTS}")), "bounds": bounds(sc, [pipe, bench, joint, bare, traj, power]),
        "sensitivity": sensitivity(pipe), "units": units,
        "nonconvexity": M.nonconcavity_witness(sc, pipe.q, pipe.p, m),
        "surrogate": M.surrogate_tightness(sc, pipe.q, pipe.p, pipe.arrays["start_q"], pipe.arrays["start_p"]),
        "relaxed_12": M.relaxed_12(sc, pipe.q[:, :, m], seed["m_L"]),
        "versions": versions, "versions_pinned": {k: pins.get(k) == v for k, v in versions.items() if k != "tpc"},
        "python_requires": tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["requires-python"],
        "settings": pipe.summary["settings"],
        "runs": {"named": len(names), "distinct": len(set(keys))},
        "rules": {"silent_frac": M.SILENT_FRAC, "at_xy_m": M.AT_XY_M, "wait_alt_m": M.WAIT_ALT_M,
                  "together_frac": M.TOGETHER_FRAC, "close_d_min": M.CLOSE_D_MIN, "same_flight_m": M.SAME_FLIGHT_M,
                  "hover_move_m": M.HOVER_MOVE_M, "hover_rate_rtol": M.HOVER_RATE_RTOL, "n_gg_m_factor": N_GG_M_FACTOR,
                  "tie": TIE, "climb_m": M.CLIMB_M, "near_frac": M.NEAR_FRAC, "near_alt_m": M.NEAR_ALT_M, "symmetry_tol_m": SYMMETRY_TOL_M, "perturb": list(PERTURB)},
    }
    from replication import sweep_numbers

    numbers["sweep"] = sweep_numbers.compute()
    numbers["captions"] = captions.compute()
    numbers["doc"] = captions.facts(numbers)
    numbers = jsonable(numbers)
    numbers["errata"] = errata.rows(numbers)
    numbers["claims"] = claims_rows(numbers, "seed")
    numbers["claims_default"] = claims_rows(numbers, "default")
    numbers["claims_bare"] = claims_rows(numbers, "bare")
    numbers["claims_by_scheme"] = by_scheme(numbers)
    numbers["text"] = sentences(numbers)
    return rounded(jsonable(numbers))


def seed_scheme_equals_bare(sc) -> dict[str, Any]:
    """Is ``--scheme seed`` (tpc.schemes.pipeline.SEED_EXACT on the default settings) the bare run's
    computation? Its settings differ from BARE only in ``flight_mode``, which ``auto`` resolves to
    ``whole`` below ``parallel_min_k`` UAVs."""
    from tpc.schemes.pipeline import SEED_EXACT
    from tpc.model.settings import Settings

    a, b = Settings().replace(**SEED_EXACT).to_dict(), BARE.to_dict()
    diff = sorted(k for k in a if a[k] != b[k])
    same = diff == [] or (diff == ["flight_mode"] and a["flight_mode"] == "whole" and b["flight_mode"] == "auto"
                          and sc.K < BARE.parallel_min_k)
    return {"differs_in": diff, "same_computation": bool(same)}


def long_horizon(run: Run) -> dict[str, Any]:
    """Claim 14 at a long horizon (the pipeline at N = LONG_SLOTS): hover and flight slots, whether
    N >> M holds there (N_GG_M_FACTOR), the hover slots' share of the objective, S-bar."""
    sc, m = run.scenario, run.summary["m"]
    s = M.slot_rates(sc, run.q, run.p)
    hover, flight = sc.slots + 2 - 2 * m, 2 * (m - 1)
    return {"N": sc.slots, "m": m, "hover_slots": hover, "flight_slots": flight,
            "hover_per_flight_slot": hover / max(flight, 1), "n_gg_m": bool(hover >= N_GG_M_FACTOR * flight),
            "hover_share_of_objective": float(hover * s[m - 1] / s.sum()),
            "sbar": run.summary["final_average_sum_rate_bps_hz"]}


def symmetry(pipe: Run, bench: Run) -> dict[str, Any]:
    """Claim 12's evidence: the full-horizon SCA (no structure imposed) from the pipeline's
    symmetric start and from the asymmetric starts of run_seed.ASYMMETRIC_STARTS; per start its
    asymmetry and S-bar, per answer its fly-hover-fly form (measures.fly_hover_fly_form), also
    with HOVER_MOVE_M at every multiple in PERTURB."""
    sc = pipe.scenario
    made = asymmetric_starts(pipe, load("seed-k4/trajectory-only"))
    rows = []
    for name, what in [("symmetric", "the pipeline's SCA start (the benchmark's; symmetric)")] + [
            (k, v) for k, v in ASYMMETRIC_STARTS.items() if k in made]:
        run = bench if name == "symmetric" else load(f"seed-k4/full-horizon-from-{name}")
        q0, p0 = (pipe.arrays["start_q"], pipe.arrays["start_p"]) if name == "symmetric" else made[name]
        f0 = M.fly_hover_fly_form(sc, q0, p0)
        st = run.summary["stages"]["full_horizon_sca"]
        rows.append({"start": name, "what": what, "start_sbar": f0["sbar"],
                     "start_asymmetry_q_m": f0["asymmetry_q_m"], "start_asymmetry_p_w": f0["asymmetry_p_w"],
                     "sbar": run.summary["final_average_sum_rate_bps_hz"], "iterations": st["iterations"],
                     "outcome": st["outcome"], "form": M.fly_hover_fly_form(sc, run.q, run.p),
                     "max_on_run_perturbed": [M.fly_hover_fly_form(sc, run.q, run.p, f * M.HOVER_MOVE_M)["max_on_run"]
                                              for f in PERTURB]})
    return {"rows": rows}


def bounds(sc, runs: list[Run]) -> dict[str, Any]:
    """What the problem allows on seed-k4: the best S-bar known (the best of this package's sum-rate
    runs, and the reference answer ANCHOR, each checked by the exact checker; for the reference
    also with each slot's powers re-allocated at its positions), the trivial interference-free
    bound (measures.interference_free_bound) and a certified bound when the package can compute
    one (:func:`certified_bound`)."""
    from tpc.algorithms.power import allocate_power
    from tpc.model.checker import check

    best = max(runs, key=lambda r: r.summary["final_average_sum_rate_bps_hz"])
    out: dict[str, Any] = {"package_best_sbar": best.summary["final_average_sum_rate_bps_hz"],
                           "package_best_run": str(best.folder.relative_to(RESULTS)),
                           "interference_free": M.interference_free_bound(sc), "certified": certified_bound(sc, best)}
    if ANCHOR.is_file():
        with np.load(ANCHOR, allow_pickle=False) as z:
            q, p, meta = z["q"], z["p"], json.loads(str(z["meta"]))
        rep = check(sc, q, p)
        p2 = p.copy()
        p2[:, 1:-1] = allocate_power(sc, q[:, :, 1:-1], p[:, 1:-1])
        rep2 = check(sc, q, p2)
        out["anchor"] = {"file": str(ANCHOR.relative_to(REPO)), "feasible": bool(rep.ok), "sbar": rep.average_sum_rate_bps_hz,
                         "feasible_reallocated": bool(rep2.ok), "sbar_reallocated": rep2.average_sum_rate_bps_hz,
                         "solver": "IPOPT", "iterations": int(meta.get("iterations", 0)), "variant": meta.get("variant")}
    cands = [(out["package_best_sbar"], f"`results/{out['package_best_run']}`, this package")]
    if out.get("anchor", {}).get("feasible_reallocated"):
        cands.append((out["anchor"]["sbar_reallocated"], f"`{out['anchor']['file']}` with its powers re-allocated"))
    out["best_known_sbar"], out["best_known_source"] = max(cands)
    b = out["interference_free"]["bound_bps_hz"]
    out["gap_to_interference_free"] = 1.0 - out["best_known_sbar"] / b
    return out


#: Box budget of the certified S-bar bound in `make replicate` (deterministic: no time limit; about
#: 20 s on 2 cores; BENCHMARKS.md's issue-30 block runs it longer).
CERTIFY_BOXES = 400_000


def certified_bound(sc, best: Run) -> dict[str, Any]:
    """Certificates of ``best`` (the best sum-rate run) from :mod:`tpc.certify` (model §11): the
    per-slot global optimum of the powers at its positions (tolerance 1e-2 bit/s/Hz per slot) and an
    upper bound on S-bar over every feasible trajectory (relaxation plus branch and bound, at most
    :data:`CERTIFY_BOXES` boxes), with the gap to ``best``."""
    from tpc.certify import certify_powers, sbar_upper_bound

    pw = certify_powers(sc, best.q, best.p).to_dict()
    b = sbar_upper_bound(sc, q=best.q, p=best.p, time_limit_s=None, max_boxes=CERTIFY_BOXES)
    return {"bound_bps_hz": float(b.upper_bps_hz), "gap": float(b.gap), "boxes": CERTIFY_BOXES,
            "relaxed_best_bps_hz": float(b.relaxed_best_bps_hz), "limited_by": b.bnb.limited_by,
            "run": str(best.folder.relative_to(RESULTS)),
            "power_upper_bps_hz": pw["objective_upper_bps_hz"], "power_tol_bps_hz": pw["tol"],
            "power_slots_within_tol": pw["slots_within_tol"], "power_slots": pw["slots"],
            "power_largest_gain_bps_hz": pw["largest_slot_gain_bps_hz"]}


def fairness(sc, sum_sbar: float) -> list[dict[str, Any]]:
    """The price of fairness on seed-k4 (model §10): for the seed's method and the default scheme
    under each objective, S-bar, every UAV's average rate, the smallest, the silent UAVs and the
    S-bar given up against the default's sum-rate answer; rates from the exact checker."""
    from tpc.model.checker import SILENT_RATE_BPS_HZ, check

    rows = []
    for name, label in [("seed-k4/pipeline", "sum (the seed's method)"), ("seed-k4/joint", "sum (default scheme)")] + [
            (f"seed-k4/joint-{k}", f"{k} (default scheme)") for k in FAIR_OBJECTIVES]:
        run = load(name)
        rep = check(sc, run.q, run.p)
        avg = rep.rates_bps_hz.mean(axis=1)
        rows.append({"objective": label, "sbar": rep.average_sum_rate_bps_hz, "rates": [float(v) for v in avg],
                     "min_rate": float(avg.min()), "silent": int(np.sum(avg < SILENT_RATE_BPS_HZ)),
                     "sbar_cost": 1.0 - rep.average_sum_rate_bps_hz / sum_sbar})
    return rows


def all_names() -> list[str]:
    return ["seed-k4/pipeline", "seed-k4/full-horizon", "seed-k4/joint", "seed-k4/pipeline-bare", "seed-k4/trajectory-only",
            "seed-k4/power-only"] + [f"seed-k4/full-horizon-from-{k}" for k in ASYMMETRIC_STARTS] + [
        f"seed-k4/pipeline-n{LONG_SLOTS}"] + [f"seed-k4/joint-{k}" for k in FAIR_OBJECTIVES] + [n for n, _ in sensitivity_runs()] + [joint_name(n) for n, _ in sensitivity_runs()]


def _verdict3(all_ok: bool, some_ok: bool) -> str:
    return REPRODUCED if all_ok else QUALITATIVE if some_ok else NOT


def stability(verdict: str, perturbed: list[tuple[str, str]]) -> tuple[str, str]:
    """("stable" or "fragile", a sentence) for a verdict and the verdicts of its rule with each
    threshold moved (``perturbed``: (what was moved, the verdict then))."""
    other = [(what, v) for what, v in perturbed if v != verdict]
    if not other:
        return "stable", ("stable: the same verdict with " + "; ".join(w for w, _ in perturbed)) if perturbed else ""
    return "fragile", "FRAGILE: " + "; ".join(f"'{v}' with {w}" for w, v in other)


#: Which run each claims table measures: the scheme's key in numbers.json and how the rows name it.
SCHEME_LABEL = {"seed": "pipeline", "bare": "seed", "default": "default"}


def claims_rows(n: dict[str, Any], scheme: str) -> list[dict[str, Any]]:
    """Each claim of the seed, where it is made, what the seed says, ours, a verdict decided by a
    stated rule, and why (from numbers computed above). ``scheme``: "seed" (the seed's method,
    pipeline) or "default" (joint); the claims about the seed's text alone are the same for both
    and are listed for "seed" only (``scheme_dependent`` False)."""
    s = n[scheme]
    b, sw = n["benchmark"], n["sweep"]
    sens = n["sensitivity"]["summary"]["seed" if scheme == "bare" else scheme]
    qf, qi, qs = s["qualitative_final"], s["qualitative_initial"], s["qualitative_start"]
    rl = n["rules"]
    K = len(s["hover_power_w"])
    silent = qf["silent"]
    silent_txt = (f"; {uavs(silent)} transmits in none of the {s['N']} slots (above {100 * rl['silent_frac']:g}% of "
                  f"P_max)" if silent else "")
    rows: list[dict[str, Any]] = []
    dependent = [True]  # False from claim 15 on: the claims about the seed's method and text

    def row(where, claim, seed_value, ours, verdict, reason, perturbed=None, no_threshold=None):
        """``perturbed``: the rule's verdicts with each threshold moved (robustness stable / fragile);
        ``no_threshold``: why the rule has no threshold to move (robustness "no threshold")."""
        if scheme == "default":  # the package's method: the claim holds for it or not
            verdict = FOR_DEFAULT.get(verdict, verdict)
            perturbed = None if perturbed is None else [(w, FOR_DEFAULT.get(v, v)) for w, v in perturbed]
        if no_threshold is not None:
            robust, note = NO_THRESHOLD, f"no threshold to perturb: {no_threshold}"
        else:
            robust, note = stability(verdict, perturbed) if perturbed is not None else (None, "")
        rows.append({"number": len(rows) + 1, "where": where, "claim": claim, "seed": seed_value, "ours": ours,
                     "verdict": verdict, "reason": reason + (f"; {note}" if note else ""), "robustness": robust,
                     "scheme_dependent": dependent[0]})

    fx = [f"{f:g}x" for f in rl["perturb"]]

    # 1, 2 and 5 compare with the seed's initial trajectory: its text's reading (every UAV first ascends)
    a = s["ascend"]
    sr = n["seed_report"]
    half = 0.5  # the peak ratio counts as "about 3 times" within 3 -/+ half

    def v1(h):
        return REPRODUCED if sr["factor"] - h <= a["peak_ratio"] <= sr["factor"] + h else NOT

    row("§V.C, Fig. 3", f"Peak aggregate rate rises from about {sr['initial_peak']:g} to above {sr['final_peak']:g}, "
        f"about {sr['factor']:g} times", f"{sr['initial_peak']:g} -> {sr['final_peak']:g} "
        f"(x{sr['final_peak'] / sr['initial_peak']:.1f})",
        f"{a['initial_peak']:.2f} -> {s['final_peak']:.2f} bit/s/Hz (x{a['peak_ratio']:.2f}); "
        f"S-bar {a['initial_sbar']:.2f} -> {s['final_sbar']:.2f} (x{a['sbar_ratio']:.2f}); from the H_min-layered "
        f"path x{s['peak_ratio']:.2f} and x{s['sbar_ratio']:.2f}",
        v1(half),
        f"rule: peak ratio over the seed's initial route (its text's reading, every UAV first ascends) within "
        f"{sr['factor'] - half:g}-{sr['factor'] + half:g}; at the stated parameters the links run at about "
        f"{n['units']['snr_100m_db']:.0f} dB SNR (see the unit question)",
        [(f"a half-width of {f * half:g}", v1(f * half)) for f in rl["perturb"]])
    # 2
    up_init, up_start = s["sbar_ratio"] > 1 and a["sbar_ratio"] > 1, s["gain_over_start"] > 0
    row("§VI", "Optimisation raises the sum rate over the initial trajectory", "yes",
        f"S-bar {100 * (a['sbar_ratio'] - 1):+.1f}% over the seed's initial route (every UAV first ascends), "
        f"{100 * (s['sbar_ratio'] - 1):+.1f}% over the H_min-layered path, "
        f"{100 * s['gain_over_start']:+.1f}% over the SCA start",
        REPRODUCED if up_init and up_start else NOT,
        f"rule: final S-bar above all three; the layered path is not collision-free (closest pair "
        f"{s['layered_min_separation_m']:.1f} m < d_min), so the SCA starts from "
        + ("the FPP-SCA path" if not s["layered_feasible"] else "the layered path")
        + f" (S-bar {s['sca_start_sbar']:.3f}), and SCA never lowers the true objective from its start",
        no_threshold="strict comparisons of S-bar values")
    # 3
    hov = s["hover_rate_final"] > s["hover_rate_final_p_max"]
    row("§I, §V (power control)", "Power control at the hover points beats full power", "implied",
        f"{s['hover_rate_final']:.3f} vs {s['hover_rate_final_p_max']:.3f} bit/s/Hz with every link at P_max, at "
        f"the hover slot m = {s['m']}; {s['links_off']} of {K} links off there{silent_txt}",
        REPRODUCED if hov else NOT,
        "rule: hover-slot sum rate with the scheme's powers above that at P_max; the objective has no fairness "
        "term, so the sum-rate optimum may silence a link" + (" for the whole mission" if silent else ""),
        no_threshold="a strict comparison of two sum rates")
    # 4
    row("§V.C", "Hover points lie near their BSs, close to H_min", "yes",
        "distance to BS " + ", ".join(f"{d:.1f}" for d in qf["hover_to_bs_m"]) + " m; altitude above H_min "
        + ", ".join(f"{a:.2f}" for a in qf["hover_altitude_above_h_min_m"]) + " m",
        REPRODUCED if qf["hover_near_bs_at_h_min"] else NOT,
        f"rule: within {100 * rl['near_frac']:g}% of the start-BS distance and within {rl['near_alt_m']:g} m of H_min, "
        f"for the UAVs that transmit at the hover ({uavs(qf['transmitting_at_hover'])}); holds in {sens['near']['yes']} "
        f"of {sens['near']['of']} distinct flight phases of the sensitivity runs",
        [(f"{100 * x['frac']:g}% and {x['alt_m']:g} m", REPRODUCED if x["near"] else NOT) for x in s["near_perturbed"]])
    # 5
    lay, st, lay_h = a["lower_than_layered"], s["lower_than_start"], s["lower_than_layered"]
    qa = a["qualitative"]

    def v5(base, low):
        mx_i = max(base["max_altitude_per_uav_m"][u - 1] for u in qf["transmitting"])
        mx_f = max(qf["max_altitude_per_uav_m"][u - 1] for u in qf["transmitting"])
        return _verdict3(low["all_lower"], mx_f < mx_i)

    row("§V.C", "Optimised trajectories fly lower than the initial ones (maximum altitude of the UAVs)", "yes",
        "max altitude per UAV (m), seed's initial route (every UAV first ascends) / H_min-layered path -> SCA start "
        "-> final: "
        + "; ".join(f"{k + 1}: {qa['max_altitude_per_uav_m'][k]:.1f} / {qi['max_altitude_per_uav_m'][k]:.1f} -> "
                    f"{qs['max_altitude_per_uav_m'][k]:.1f} -> {qf['max_altitude_per_uav_m'][k]:.1f}" for k in range(K))
        + (f" ({uavs(silent)} silent)" if silent else ""),
        v5(qa, lay),
        f"rule, over the UAVs that transmit ({uavs(qf['transmitting'])}), against the seed's initial trajectory "
        f"read as its text says (layers from {a['layers_m'][0] if a['layers_m'] else 0:.0f} m, every UAV first "
        f"ascends; tpc.algorithms.initial, reading 'ascend'): reproduced if each flies lower, qualitatively if the "
        f"highest does; lower: {uavs(lay['lower'])}, higher: {uavs(lay['higher'])}. Against the H_min-layered path "
        f"the solver starts its slot search from (reading 'h_min'): '{v5(qi, lay_h)}' (higher: "
        f"{uavs(lay_h['higher'])}); lower than the SCA start: {len(st['lower'])} of {len(st['uavs'])} "
        f"({uavs(st['lower'])})",
        no_threshold="strict comparisons of maximum altitudes (over the UAVs that transmit: the silent rule's "
        "threshold, rules.silent_frac, decides that set)")
    # 6
    up1 = qf["uav1_altitude_above_hover_then_m"]
    row("§V.C", "UAV 1 arrives early and waits at altitude before descending", "yes",
        f"seed-k4: {_z(up1, 1)} m above its hover altitude on arrival; waits in "
        f"{sens['waits']['yes']} of {sens['waits']['of']} distinct flight phases of the sensitivity runs",
        REPRODUCED if qf["uav1_waits_at_altitude"] else NOT,
        f"rule: more than {rl['wait_alt_m']:g} m above its hover altitude when first within {rl['at_xy_m']:g} m of "
        f"its hover x-y; in the seed's initial route (every UAV first ascends) UAV 1 arrives "
        f"{_z(qa['uav1_altitude_above_hover_then_m'], 0)} m above it, in the H_min-layered path "
        f"{_z(qi['uav1_altitude_above_hover_then_m'], 0)} m (it flies at {qi['max_altitude_per_uav_m'][0]:.0f} m, "
        f"H_min = {s['h_min_m']:.0f} m); in the final trajectory at most {qf['max_altitude_per_uav_m'][0]:.1f} m",
        [(f"{rl['wait_alt_m'] * f:g} m", REPRODUCED if up1 > rl["wait_alt_m"] * f else NOT) for f in rl["perturb"]])
    # 7: the rule at its thresholds (climb CLIMB_M, together TOGETHER_FRAC) and at every perturbed pair
    tp = s["together_perturbed"]

    def v7(x):
        return _verdict3(x["together"] and x["all_descend"], x["together"])

    here = next(x for x in tp if x["climb_m"] == rl["climb_m"] and x["together_frac"] == rl["together_frac"])
    st_s = {d["uav"]: d["start"] for d in qs["descents"]}
    en_s = {d["uav"]: d["end"] for d in qs["descents"]}
    ends = {d["uav"]: d["end"] for d in qf["descents"]}
    row("§V.C", "The UAVs start descending to their hover points almost simultaneously", "yes",
        f"descents of the transmitting UAVs that climb more than {rl['climb_m']:g} m ({uavs(here['uavs'])} of "
        f"{uavs(qf['transmitting'])}) start at slots " + ", ".join(map(str, here["starts"]))
        + f" (spread {here['spread']} of m = {s['m']}, bound {rl['together_frac'] * s['m']:.1f}) and end at "
        + ", ".join(str(ends[u]) for u in here["uavs"])
        + f"; together in {sens['together']['yes']} of {sens['together']['of']} distinct flight phases",
        v7(here),
        f"rule: a UAV descends to its hover point when its out leg rises more than {rl['climb_m']:g} m above the "
        f"hover altitude (the 'waits at altitude' height, so that a bump of a few metres is no descent); the start "
        f"slots of those descents lie within {rl['together_frac']:g} x m slots; reproduced if every transmitting UAV "
        f"descends so (the seed: 'these four UAVs'), qualitatively if only those that climb do; in the SCA start they "
        f"start at slots " + ", ".join(str(st_s[u]) for u in st_s)
        + f" (spread {qs['descent_start_spread_slots']}) and end at " + ", ".join(str(en_s[u]) for u in en_s)
        + (f"; {uavs(silent)} never transmits and is left out" if silent else ""),
        [(f"climb {x['climb_m']:g} m and {x['together_frac']:g} x m (spread {x['spread']} of "
          f"{uavs(x['uavs'])})", v7(x)) for x in tp if x is not here])
    # 8
    row("§V.C", "The optimisation avoids collisions", "yes",
        f"min separation {s['final_min_separation_m']:.3f} m, continuous-time clearance {s['final_clearance_m']:.2f} m",
        REPRODUCED if s["final_min_separation_m"] >= s["d_min_m"] * (1 - 1e-6) else NOT,
        f"rule: every slot at least d_min = {s['d_min_m']:g} m; the linearisation (eq. 17 with the -||q_bar_k - q_bar_j||^2 term) "
        "is an inner approximation, so every accepted iterate is collision-free",
        no_threshold="d_min is the scenario's; 1e-6 relative is round-off, not a threshold")
    # 9
    gains = {g["baseline"]: g for g in (sw.get("mc_gains", []) if scheme == "seed" else
                                        sw.get("joint_gains", []) if scheme == "default" else [])}
    win = "pipeline_wins" if scheme == "seed" else "joint_wins"
    fh = gains.get("full-horizon")
    adv = {"seed": b["advantage_over_pipeline"]}.get(scheme) or s["advantage_over_benchmark"]
    g_k4 = b["sbar_gain_pipeline_over_benchmark"] if scheme == "seed" else s["gain_over_benchmark"]
    others = "; ".join(f"{g['baseline']}: better on {g[win]} of {g['pairs']}" for k, g in gains.items()
                       if k != "full-horizon")
    if fh:
        ok9 = fh[win] > fh["pairs"] / 2
        ours9 = (f"full-horizon SCA, {fh['pairs']} random layouts: better on {fh[win]}, ties {fh['ties']}, worse on "
                 f"{fh['baseline_wins']}; seed-k4: S-bar {s['final_sbar']:.4f} vs {b['sbar']:.4f} ({100 * g_k4:+.2f}%). "
                 f"Other readings: {others}")
        pert9 = [(f"a tie of {100 * float(t):g}%", REPRODUCED if w["wins"] > fh["pairs"] / 2 else NOT)
                 for t, w in fh.get("at_tie", {}).items() if float(t) != rl["tie"]]
    else:
        ok9 = g_k4 > rl["tie"]
        ours9 = (f"seed-k4: S-bar {s['final_sbar']:.4f} vs {b['sbar']:.4f} ({100 * g_k4:+.2f}%) "
                 + ("(no sweep table)" if scheme != "bare" else "(the sweeps ran the pipeline, not this scheme)"))
        pert9 = [(f"a tie of {100 * f * rl['tie']:g}%", REPRODUCED if g_k4 > f * rl["tie"] else NOT) for f in rl["perturb"]]
    if scheme != "default":
        why9 = (f"the benchmark advantage on seed-k4, {adv['total']:+.2f} "
                f"(sum of S over the slots), is "
                f"{adv['close']:+.2f} on the {adv['close_slots']} slots where "
                f"two UAVs are within {rl['close_d_min']:g} d_min")
        if scheme == "seed":
            why9 += (f" (slots {adv['close_first_out']}-{adv['close_last_out']} and their "
                     f"mirrors), {adv['not_close_flight']:+.2f} on the other flight slots and {adv['hover']:+.2f} on the "
                     f"hover slots; a per-slot power allocation at the pipeline's own positions would gain "
                     f"{adv['realloc_gain_close']:+.2f} on those close slots: the benchmark gains by which UAVs transmit "
                     f"while they are close, not by where they fly")
    else:
        why9 = (f"the default's advantage on seed-k4, {adv['total']:+.2f} (sum of S over the slots), is "
                f"{adv['close']:+.2f} on the {adv['close_slots']} close slots (a per-slot power allocation at the "
                f"benchmark's positions would gain {adv['realloc_gain_close']:+.2f} there), "
                f"{adv['not_close_flight']:+.2f} on the other flight slots and {adv['hover']:+.2f} on the hover slots")
    row("abstract", "Fly-hover-fly achieves a higher rate than the benchmark strategy", "yes", ours9,
        REPRODUCED if ok9 else NOT,
        "the seed never defines its 'benchmark strategy' (the word appears only in the abstract); read here as the "
        "full-horizon SCA from the same start, the one reading that optimises trajectory and power together over "
        "the whole horizon, as the claim's comparison needs (the layered initial path and orthogonal TDMA run no "
        "optimisation of their own; trajectory-only and power-only run the pipeline's SCA with one of the two "
        f"held fixed); rule: better by more than {100 * rl['tie']:g}% on more than half the "
        f"layouts; {why9}", pert9)
    # 10
    if scheme in ("seed", "bare"):
        work = (f"{SCHEME_LABEL[scheme]}: {s['hover_iterations']} hover subproblems of 1 slot, {s['fpp_iterations']} FPP-SCA "
                f"subproblems and {s['flight_iterations']} flight subproblems of {s['flight_subproblem_slots']} slots; "
                f"benchmark: {b['iterations']} subproblems of N = {s['N']} slots")
    else:
        work = (f"default: {s['hover_iterations']} hover subproblems of 1 slot, then {s['candidates']} candidates; "
                f"the chosen one {s['flight_iterations_all']} flight subproblems of {s['flight_subproblem_slots']} "
                f"slots and {s['refine_iterations']} of {s['half_slots']} slots; benchmark: {b['iterations']} "
                f"subproblems of N = {s['N']} slots")
    row("abstract", "Fly-hover-fly is computationally more efficient than the benchmark", "yes", work, TIMED,
        f"a time is machine-dependent, so the verdict is computed in TIMINGS.md (`make timings`) from at least "
        f"{n['doc']['timing_min_runs']} runs per solve, bare against bare and accelerated against accelerated, by the "
        "rule stated there; no deterministic count stands in for it")
    # 11
    thr = list(s["steady_initial"])
    sooner = [s["steady_final"][t] < s["steady_initial"][t] for t in thr]
    row("§V.C", "UAVs reach the steady (maximum) rate sooner after optimisation", "yes",
        "first slot at " + ", ".join(f"{100 * float(t):g}%" for t in thr) + " of the peak: "
        + ", ".join(f"{s['steady_initial'][t]} -> {s['steady_final'][t]}" for t in thr),
        _verdict3(all(sooner), any(sooner)),
        "rule: reproduced if sooner at every threshold, qualitatively if at some; both arrive at the hover "
        f"points at slot m = {s['m']}, so the claim depends on the threshold",
        [(f"the {100 * float(t):g}% threshold alone", REPRODUCED if so else NOT) for t, so in zip(thr, sooner)])
    # 12: from starts that do not impose the form (the full-horizon SCA), beside the scheme's own answer
    sym = n["symmetry"]["rows"]
    free = [r for r in sym if r["start"] != "symmetric"]
    own = s["form"] if scheme == "default" else None

    def v12(tol, hover_ok, tie=rl["tie"]):
        symmetric = [r["form"]["asymmetry_q_transmitting_m"] <= tol for r in free]
        best_sym = max([r["sbar"] for r in sym if r["form"]["asymmetry_q_transmitting_m"] <= tol] + [s["final_sbar"]])
        best_asym = max([r["sbar"] for r, ok in zip(free, symmetric) if not ok], default=-math.inf)
        if all(ok and h for ok, h in zip(symmetric, hover_ok)):
            return REPRODUCED
        if all(hover_ok) and best_asym <= best_sym * (1 + tie):
            return QUALITATIVE
        return NOT

    hov = [r["form"]["max_on_run"] for r in free]
    imposed = ("the default scheme imposes the form: Lemma 1 by its symmetric half-horizon refinement, the hover by "
               "its fly-hover-fly assembly" if scheme == "default" else
               f"the {SCHEME_LABEL[scheme]} scheme imposes the form by construction (hover slots fixed, return leg "
               "mirrored, Lemma 1)")
    row("abstract, Lemmas 1-2", "The optimal solution follows the fly-hover-fly strategy", "yes (Lemmas 1-2)",
        f"full-horizon SCA (no structure imposed) from {len(free)} asymmetric feasible starts: "
        + "; ".join(f"{r['start']} (asymmetry {r['start_asymmetry_q_m']:.1f} m and {r['start_asymmetry_p_w']:.2f} W, "
                    f"S-bar {r['start_sbar']:.3f}) -> "
                    f"asymmetry {r['form']['asymmetry_q_transmitting_m']:.1f} m over the transmitting UAVs, aggregate "
                    f"rate {100 * r['form']['asymmetry_rate_rel']:.1f}% asymmetric, held {r['form']['hover_run_slots']} "
                    f"slots at the peak: {'yes' if r['form']['max_on_run'] else 'no'}, S-bar {r['sbar']:.4f}"
                    for r in free)
        + f"; from the symmetric start: asymmetry {sym[0]['form']['asymmetry_q_transmitting_m']:.1g} m, S-bar "
        f"{sym[0]['sbar']:.4f} (symmetry inherited, not found)"
        + (f"; the default's own answer: asymmetry {own['asymmetry_q_m']:.2g} m, S-bar {s['final_sbar']:.4f}" if own
           else f"; the {SCHEME_LABEL[scheme]}'s own answer: S-bar {s['final_sbar']:.4f}"),
        v12(rl["symmetry_tol_m"], hov),
        f"{imposed}, so its answer cannot test the claim; found is what the free SCA does from starts that do not "
        f"have the form. Rule: reproduced if every asymmetric start ends symmetric (transmitting UAVs within "
        f"{rl['symmetry_tol_m']:g} m of their mirror slot; a silent UAV's place enters no rate) with a run of slots on "
        f"which every transmitting UAV moves at most {rl['hover_move_m']:g} m per slot at the peak rate (within "
        f"{rl['hover_rate_rtol']:g}); qualitatively if every one ends with such a hover run (Lemma 2's form found) "
        f"and no asymmetric end beats the best symmetric answer by more than {100 * rl['tie']:g}% (Lemma 1's symmetry "
        f"not found, but the best answer known has it); else not reproduced. Counting silent UAVs too, the hover run "
        f"from the symmetric start is {sym[0]['form']['hover_run_slots_all_uavs']} slots (a silent UAV moves "
        f"{sym[0]['form']['silent_path_on_run_m']:.1f} m during it)",
        [(f"symmetry within {rl['symmetry_tol_m'] * f:g} m and hover moves of {rl['hover_move_m'] * f:g} m",
          v12(rl["symmetry_tol_m"] * f, [r["max_on_run_perturbed"][i] for r in free]))
         for i, f in enumerate(rl["perturb"])]
        + [(f"a tie of {100 * rl['tie'] * f:g}%", v12(rl["symmetry_tol_m"], hov, rl["tie"] * f)) for f in rl["perturb"]])
    # 13
    cl, d_min = s["final_clearance_m"], s["d_min_m"]

    row("§II (6.2)", "With T_s at the (6.2) bound, two UAVs cannot collide within a slot", "yes",
        f"closest approach between slots {cl:.2f} m (d_min = {d_min:.0f} m; guaranteed at least "
        f"{math.sqrt(3) / 2 * d_min:.2f} m)",
        _verdict3(cl >= d_min * (1 - 1e-6), cl >= math.sqrt(3) / 2 * d_min * (1 - 1e-9)),
        "'collide' read as coming closer than d_min, the seed's own safety distance (3), in continuous time with "
        "straight flight inside a slot (read as touching, any positive clearance would do, and the claim holds "
        "trivially); rule: reproduced if the continuous-time clearance is at least d_min, qualitatively if at least "
        "(sqrt 3 / 2) d_min (no collision, but closer than d_min inside a slot); (6.2) bounds the relative "
        "displacement in a slot by d_min, which with both ends d_min apart keeps (sqrt 3 / 2) d_min and no more "
        "(`tests/test_lemmas.py::test_slot_bound_keeps_continuous_clearance`, tight example); the rule has no "
        "threshold of its own to perturb (d_min is the scenario's, sqrt 3 / 2 follows from (6.2))",
        no_threshold="d_min is the scenario's and sqrt 3 / 2 follows from (6.2)")
    # 14
    share = s["hover_share_of_objective"]
    runs14 = [r for r in n["sensitivity"]["joint_rows" if scheme == "default" else "rows"] if r["distinct"]]

    def v14(factor):
        return REPRODUCED if all(r["hover_slots"] >= factor * r["flight_slots"] for r in runs14) else NOT

    n_run = sorted({r["slots"] for r in runs14})
    held = sorted({r["slots"] for r in runs14 if r["n_gg_m"]})
    where = (f"holds at every N run ({', '.join(map(str, n_run))})" if len(held) == len(n_run) and all(r["n_gg_m"] for r in runs14)
             else f"does not hold at N <= {max(n_run)} (the N values run: {', '.join(map(str, n_run))}; it holds in "
             f"{sum(r['n_gg_m'] for r in runs14)} of {len(runs14)} distinct runs)")
    where += f" (largest hover share there {100 * sens['max_hover_share']:.0f}%)"
    lh = n["long_horizon"]
    where += (f"; at N = {lh['N']} (the seed's method only) {lh['hover_slots']} hover slots face {lh['flight_slots']} "
              f"flight slots ({lh['hover_per_flight_slot']:.2f} per flight slot: "
              f"{'holds' if lh['n_gg_m'] else 'does not hold'}), carrying {100 * lh['hover_share_of_objective']:.0f}% "
              "of the objective")
    row("§III (9)-(12)", "N >> M, so the hover term dominates and step 1 may omit the flight", "yes (assumed)",
        f"seed-k4: {s['flight_slots']} flight slots against {s['hover_slots']} hover slots; the hover slots carry "
        f"{100 * share:.0f}% of the objective; N >> M {where}",
        v14(rl["n_gg_m_factor"]),
        f"rule: N >> M read as at least {rl['n_gg_m_factor']} hover slots per flight slot, in every distinct sensitivity "
        f"run (the horizons of the seed's scenario; the seed states no N); the long run shows where it would hold "
        f"and is not part of the rule",
        [(f"{rl['n_gg_m_factor'] * f:g} hover slots per flight slot", v14(rl["n_gg_m_factor"] * f)) for f in rl["perturb"]])
    if scheme != "seed":
        return rows
    # 15-18: claims about the seed's method and text, the same for both schemes
    dependent[0] = False
    r12 = n["relaxed_12"]
    row("§III", "Without the collision constraints, (12) at fixed M is a convex QCQP", "yes",
        f"CVXPY: DCP {'yes' if r12['is_dcp'] else 'no'}; Clarabel: {r12['status_at_m_L']} at M = m_L = {s['m_L']}, "
        f"{r12['status_below_m_L']} at m_L - 1",
        REPRODUCED if r12["is_dcp"] and r12["consistent"] else NOT,
        "rule: the relaxed problem is DCP (convex) and its feasibility switches where the closed form says",
        no_threshold="a yes/no property (DCP) and two solver statuses")
    asc = s["ascend"]
    row("§IV (Algorithm 2)", "A feasible initial point for Algorithm 2 is trivial to establish", "yes",
        f"the seed's initial route (every UAV first ascends) meets (1), (2a), (2b) and its end points (worst "
        f"relative residual {asc['worst_motion_residual']:.1e}; the H_min-layered path "
        f"{s['layered_worst_motion_residual']:.1e}); only (3) fails (closest pair {asc['min_separation_m']:.1f} m; "
        f"{s['layered_min_separation_m']:.1f} m), which the slacks of (20) absorb",
        REPRODUCED if max(asc["worst_motion_residual"], s["layered_worst_motion_residual"]) <= 1e-6 else NOT,
        "rule: the seed's own initial route, in both readings, satisfies every constraint of (20) except those the "
        "slacks relax", no_threshold="1e-6 relative is the checker's round-off allowance")
    row("§VI against the abstract", "The centralised algorithm takes 'a huge amount of time' (yet is efficient)", "yes",
        "no time, machine or problem size is given for it; our times: TIMINGS.md", NOT_CHECKABLE,
        "a statement about the authors' runs; the abstract's efficiency claim is claim 10")
    pe = errata.proof_errors(n["errata"])
    row("§VII", "The report gives rigorous proofs of its two lemmas", "yes",
        f"errata {', '.join(map(str, pe))}: errors in the proofs, each shown by a test",
        NOT if pe else REPRODUCED, "rule: not reproduced if the errata table holds an error in a proof",
        no_threshold="a count of errata rows")
    nc = n["nonconvexity"]
    nowhere = "text (section not recorded)"
    row(nowhere, "The problem is NP-hard because it is non-convex", "yes",
        f"non-convex: yes (UAV 1's hover sum rate at the midpoint {nc['f_mid']:.3f} < chord {nc['chord_mid']:.3f})",
        NOT_CHECKABLE,
        "non-convexity is reproduced, but it does not imply NP-hardness (many non-convex problems are easy) and the "
        "report gives no reduction; the hardness claim cannot be checked by running the method")
    sg = n["surrogate"]
    e16 = [i for i, r in enumerate(n["errata"], 1) if "eq. 16" in r["where"] and r["kind"] == "error"]
    sur_ok = sg["gap_at_expansion_rel"] <= 1e-9 and sg["excess_elsewhere_nats"] <= 1e-9
    row("eq. 16", "The concave surrogate is tight at the expansion point (and a lower bound)", "yes",
        f"at the pipeline's answer: largest relative gap {sg['gap_at_expansion_rel']:.1e}; expanded there and "
        f"evaluated at the SCA start: largest excess over the true rate {sg['excess_elsewhere_nats']:.1e} nats "
        f"({sg['points_in_domain']} of {sg['points']} link-slots in its domain)",
        (QUALITATIVE if e16 else REPRODUCED) if sur_ok else NOT,
        "rule, on the corrected surrogate (docs/tpc-model.md §4): equal to the true rates at the expansion point "
        "(relative 1e-9) and nowhere above them at another feasible point (`tests/test_surrogate.py` checks both "
        "on random points); reproduced if so and the printed eq. 16 is right, qualitatively if only the corrected "
        "form is" + (f" (the printed form is not: errata {', '.join(map(str, e16))})" if e16 else ""),
        no_threshold="exact identities, checked to round-off (1e-9)")
    row(nowhere, "The SCA converges to a locally optimal solution", "yes",
        f"every SCA stage stops with a monotone true objective ({s['flight_outcome']}, {s['flight_iterations']} "
        "flight iterations); no second-order condition is checked",
        NOT_CHECKABLE,
        "SCA with a tight global minoriser gives a monotone sequence whose limit points are KKT points under "
        "constraint qualifications (docs/tpc-model.md §4); 'local optimal' needs more than that, and the runs "
        "check neither KKT residuals nor second-order conditions")
    row(nowhere, "The report corrects errors of Shen et al. (2020)", "yes",
        "the package works from the seed's text; Shen et al. is cited (CITATION.cff), not re-derived here",
        NOT_CHECKABLE, "a statement about another paper's text; the errata table covers the seed's own forms")
    row(nowhere, "The UAVs descend together because of interference", "yes",
        "claim 7 measures whether they start descending together; the cause is not measured",
        NOT_CHECKABLE,
        "a causal explanation: checking it needs a counterfactual (the same layout without interference) that the "
        "seed does not define and this package does not run")
    return rows


def by_scheme(n: dict[str, Any]) -> list[dict[str, Any]]:
    """Per claim that depends on the scheme: its verdict measured on `pipeline`, on `seed` (the bare
    run) and on the default, and whether `pipeline` and `seed` agree."""
    out = []
    for a, b, c in zip(n["claims"], n["claims_bare"], n["claims_default"]):
        out.append({"number": a["number"], "claim": a["claim"], "pipeline": a["verdict"], "seed": b["verdict"],
                    "default": c["verdict"], "pipeline_robustness": a["robustness"],
                    "seed_robustness": b["robustness"], "default_robustness": c["robustness"],
                    "same": a["verdict"] == b["verdict"]})
    return out


def sentences(n: dict[str, Any]) -> dict[str, str]:
    """Sentences of REPLICATION.md whose truth depends on the results, decided here."""
    s, a, d = n["seed"], n["ablations"], n["default"]
    off = [i + 1 for i, pw in enumerate(s["hover_power_w"]) if pw < M.SILENT_FRAC * s["p_max_w"]]
    silent = s["qualitative_final"]["silent"]
    links = ("no link is switched off" if not off else
             f"the sum-rate optimum switches off {uavs(off)} at the hover (power below "
             f"{1e3 * M.SILENT_FRAC * s['p_max_w']:g} mW)"
             + (f"; {uavs(silent)} transmits in none of the {s['N']} slots" if silent else "")
             + ": the objective has no fairness term")
    t, pw = a["trajectory_only_sbar"], a["power_only_sbar"]
    bigger = "power control" if pw > t else "trajectory design"
    both = s["final_sbar"] > max(t, pw)
    abl = (f"{bigger[0].upper() + bigger[1:]} contributes more than "
           f"{'trajectory design' if bigger == 'power control' else 'power control'} here"
           + (", and the two together more than either." if both else "; together they gain no more than the better alone."))
    out = {"links_off": links, "ablations": abl}
    bs = n["claims_by_scheme"]
    same = [r["number"] for r in bs if r["same"]]
    diff = [r["number"] for r in bs if not r["same"]]
    eq = n["bare"]["is_seed_scheme"]
    out["by_scheme"] = (
        f"On `pipeline` and on `seed` the claims give the same verdict for claims {_nums(same)}"
        + (f" and different verdicts for claim{'s' if len(diff) > 1 else ''} {_nums(diff)}" if diff else "") + ". "
        + ("The `seed` column is the bare run (`seed-k4/pipeline-bare`), which is the computation of "
           "`tpc solve --scheme seed` on seed-k4: their settings differ only in "
           + (", ".join(f"`{k}`" for k in eq["differs_in"]) or "nothing")
           + ", which `auto` resolves to `whole` below `parallel_min_k` UAVs."
           if eq["same_computation"] else
           "The `seed` column is the bare run (`seed-k4/pipeline-bare`); `--scheme seed` differs from it in "
           + ", ".join(f"`{k}`" for k in eq["differs_in"]) + "."))
    ngg = n["sensitivity"]["summary"]["seed"]["n_gg_m"]
    dist = [r for r in n["sensitivity"]["rows"] if r["distinct"]]
    ns = sorted({r["slots"] for r in dist})
    lh = n["long_horizon"]
    out["n_gg_m"] = (f"holds in {ngg['yes']} of {ngg['of']} distinct runs"
                     + ("" if ngg["yes"] == ngg["of"] else
                        f", so it does not hold at N <= {max(ns)} (the N values run: {', '.join(map(str, ns))})")
                     + f"; at N = {lh['N']} (a run of the seed's method only, `results/seed-k4/pipeline-n{lh['N']}`) "
                     f"{lh['hover_slots']} hover slots face {lh['flight_slots']} flight slots, "
                     f"{lh['hover_per_flight_slot']:.2f} per flight slot, so it "
                     f"{'holds there, barely' if lh['n_gg_m'] and lh['hover_per_flight_slot'] < 2 * n['rules']['n_gg_m_factor'] else 'holds there' if lh['n_gg_m'] else 'does not hold there either'}"
                     f", with the hover slots carrying {100 * lh['hover_share_of_objective']:.0f}% of the objective")
    sy = n["symmetry"]["rows"]
    free = [r for r in sy if r["start"] != "symmetric"]
    out["symmetry"] = (
        f"From the pipeline's symmetric start the full-horizon SCA stays symmetric (asymmetry "
        f"{sy[0]['form']['asymmetry_q_transmitting_m']:.1g} m): symmetry is inherited there, not found. From the "
        f"{len(free)} asymmetric starts it ends "
        + ("symmetric in none" if all(r["form"]["asymmetry_q_transmitting_m"] > n["rules"]["symmetry_tol_m"] for r in free)
           else f"symmetric in {sum(r['form']['asymmetry_q_transmitting_m'] <= n['rules']['symmetry_tol_m'] for r in free)}")
        + f" (asymmetry {min(r['form']['asymmetry_q_transmitting_m'] for r in free):.1f}-"
        f"{max(r['form']['asymmetry_q_transmitting_m'] for r in free):.1f} m), with a hover at the peak rate in "
        f"{sum(r['form']['max_on_run'] for r in free)} of {len(free)}, at S-bar "
        f"{min(r['sbar'] for r in free):.4f}-{max(r['sbar'] for r in free):.4f}, "
        + ("below" if max(r["sbar"] for r in free) < sy[0]["sbar"] else "not below")
        + f" the symmetric answer's {sy[0]['sbar']:.4f}.")
    bd = n["bounds"]
    ifb = bd["interference_free"]
    an = bd.get("anchor")
    out["bounds"] = (
        f"Best known S-bar on seed-k4: {bd['best_known_sbar']:.4f} bit/s/Hz ({bd['best_known_source']}). "
        f"The best of this package's sum-rate runs is {bd['package_best_sbar']:.4f} (`results/{bd['package_best_run']}`)"
        + (f"; the reference answer `{an['file']}` (IPOPT, the {an['variant']} horizon, {an['iterations']} "
           f"iterations; provenance in `replication/anchors/README.md`) passes the exact checker "
           f"{'' if an['feasible'] else 'NOT '}at S-bar {an['sbar']:.4f}, and {an['sbar_reallocated']:.4f} with each "
           f"slot's powers re-allocated at its positions (`tpc.algorithms.power.allocate_power`)" if an else "")
        + f". Upper bound: every link alone at P_max, H_min above its BS, in every slot, "
        f"K log2(1 + gamma_0 P_max / H_min^2) = {ifb['bound_bps_hz']:.2f} bit/s/Hz "
        f"(`measures.interference_free_bound`); the best known is {100 * (1 - bd['gap_to_interference_free']):.1f}% "
        "of it. "
        + (f"Certified (`tpc certify`, model §11; `replication.claims.certified_bound`): the powers of "
           f"`results/{bd['certified']['run']}` are within {bd['certified']['power_tol_bps_hz']:g} bit/s/Hz of the per-slot global optimum at their "
           f"positions in {bd['certified']['power_slots_within_tol']} of {bd['certified']['power_slots']} slots (no powers at "
           f"those positions exceed S-bar {bd['certified']['power_upper_bps_hz']:.4f}); no feasible trajectory exceeds S-bar {bd['certified']['bound_bps_hz']:.4f} bit/s/Hz "
           f"(reach sets per slot, separation and slot coupling dropped, branch and bound to {bd['certified']['boxes']:,} boxes), so "
           f"the optimum is at most {100 * bd['certified']['gap']:.1f}% above the best known. The relaxation alone allows "
           f"{bd['certified']['relaxed_best_bps_hz']:.4f} at best, so this bound cannot close below that."))
    cl = {r["number"]: r for r in n["claims"]}
    lay = s["ascend"]["layers_m"]
    out["readings"] = (
        "Claims 1, 2, 5, 6 and 16 compare with the seed's initial trajectory read as its text says (every UAV "
        "first ascends" + (f": layers {', '.join(f'{v:.0f}' for v in lay)} m" if lay else "") + ", against "
        + (", ".join(f"{v:.0f}" for v in s["ascend"]["layers_h_min_m"]) if s["ascend"]["layers_h_min_m"] else "none")
        + " m for the H_min-layered path), because the claims are about the seed's text and its Fig. 1; the "
        "solver still starts its slot search from the H_min-layered path (`layer_altitudes_m`, reading 'h_min'), "
        "so no solve and no S-bar changed. Before this revision claim 5 was measured against the H_min-layered "
        f"path; its row gives the verdict under both readings, now '{cl[5]['verdict']}'.")
    for scheme, key in (("seed", "claims"), ("default", "claims_default")):
        v = [r["verdict"] for r in n[key]]
        if scheme == "seed":
            head = (f"Of the {len(v)} claims, {v.count(REPRODUCED)} reproduce, {v.count(QUALITATIVE)} reproduce "
                    f"qualitatively, {v.count(NOT)} do not")
        else:
            head = (f"Of the {len(v)} claims that depend on the scheme, {v.count(FOR_DEFAULT[REPRODUCED])} hold for "
                    f"the default, {v.count(FOR_DEFAULT[QUALITATIVE])} hold qualitatively, "
                    f"{v.count(FOR_DEFAULT[NOT])} do not")
        fr = sum(r.get("robustness") == "fragile" for r in n[key])
        out[f"overview_{scheme}"] = (
            head + f", {v.count(TIMED)} is timed in TIMINGS.md"
            + (f" and {v.count(NOT_CHECKABLE)} cannot be checked" if v.count(NOT_CHECKABLE) else "") + "; "
            + (f"{fr} of the verdicts are fragile (they change when a threshold of their rule is halved or doubled; "
               "the row says which)" if fr else "no verdict changes when a threshold of its rule is halved or doubled")
            + ".")
    sm = n["sensitivity"]["summary"]
    for scheme in ("seed", "default"):
        x = sm[scheme]
        out[f"sensitivity_{scheme}"] = (
            f"The {x['runs']} rows are {x['distinct']} distinct computations (a row equal to an earlier one is "
            f"marked) with {x['distinct_flight']} distinct flight phases (same m, positions within "
            f"{M.SAME_FLIGHT_M:g} m on slots 0..m). Over the distinct flight phases the hover points sit next to "
            f"their BSs at H_min in {x['near']['yes']} of {x['near']['of']}, UAV 1 waits at altitude in "
            f"{x['waits']['yes']} and the UAVs start descending almost together in {x['together']['yes']}.")
    gain = n["benchmark"]["sbar_gain_pipeline_over_benchmark"]
    rate = ("better in rate" if gain > TIE else "equal in rate (within 0.1%)" if gain >= -TIE else "lower in rate")
    out["benchmark_rate"] = f"{rate} on seed-k4, {100 * gain:+.2f}%"
    sa = s["ascend"]
    waits = [x for x in sa["qualitative"]["arrivals"] if x["waits"]]
    waits_h = [x["uav"] for x in s["qualitative_initial"]["arrivals"] if x["waits"]]
    ld = sa["descents_all"]
    out["fig1"] = (
        f"Fig. 1 is the layered initial path of the seed's §V.B as its text describes it (every UAV first "
        f"ascends to its own layer, then heads straight to its hover point): it is not collision-free (closest "
        f"pair {sa['min_separation_m']:.1f} m < d_min = {s['d_min_m']:g} m) and is "
        f"not where the SCA starts (the FPP-SCA path, S-bar {s['sca_start_sbar']:.3f}). It already tells the "
        f"story of the seed's Fig. 2: "
        + ("; ".join(f"UAV {x['uav']} reaches its hover x-y {x['above_hover_m']:.0f} m above its hover altitude "
                     f"(slot {x['slot']})" for x in waits) if waits else "no UAV waits at altitude")
        + ", and the descents of " + uavs([x["uav"] for x in ld]) + " start at slots "
        + ", ".join(str(x["start"]) for x in ld)
        + (f" and all end at slot {ld[0]['end']}" if len({x["end"] for x in ld}) == 1 else
           " and end at slots " + ", ".join(str(x["end"]) for x in ld))
        + f". In the H_min-layered path (the solver's) the UAVs waiting at altitude are {uavs(waits_h)}.")
    common = [r["number"] for r in n["claims"] if not r["scheme_dependent"]]
    out["seed_only_claims"] = f"{common[0]}-{common[-1]}" if len(common) > 1 else str(common[0])
    out["not_verifiable"] = ", ".join(str(i) for i, r in enumerate(n["errata"], 1) if r["verifiable"] != "yes")
    u = n["units"]
    out["code_units"] = (
        f"Re-evaluating our trajectories that way (`measures.seed_code_units`) gives, for the layered start, an "
        f"average of {u['code_initial']['average']:.2f} and a peak of {u['code_initial']['peak']:.2f}; for the "
        f"optimised trajectory an average of {u['code_final']['average']:.2f} and a peak of "
        f"{u['code_final']['peak']:.2f} (x{u['code_peak_ratio']:.2f}): in those units optimisation "
        + ("lowers" if u["code_final"]["average"] < u["code_initial"]["average"] else "raises")
        + f" the average and leaves the peak {'unchanged' if abs(u['code_peak_ratio'] - 1) < 5e-3 else 'changed'}. "
        f"No trajectory can exceed {u['code_initial']['ceiling']:.2f} in those units (each link alone at P = 30, "
        f"H_min above its BS). The re-evaluation reproduces neither the seed's {n['seed_report']['initial_peak']:g} "
        f"nor its {n['seed_report']['final_peak']:g} nor its factor {n['seed_report']['factor']:g}.")
    return out


def _nums(ks: list[int]) -> str:
    return ", ".join(map(str, ks)) if ks else "none"


def claims_markdown(rows: list[dict[str, Any]], label: str = "ours") -> str:
    out = [f"| # | where | seed claim | seed | {label} | verdict | rule and why |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['number']} | {r['where']} | {r['claim']} | {r['seed']} | {r['ours']} | **{r['verdict']}** | "
                   f"{r['reason']} |")
    return "\n".join(out)


def main() -> None:
    numbers = compute()
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "numbers.json").write_text(json.dumps(numbers, indent=2, allow_nan=False) + "\n")
    (RESULTS / "claims.md").write_text(claims_markdown(numbers["claims"]) + "\n")
    print("claims:")
    for r in numbers["claims"]:
        print(f"  {r['number']:2d}. [{r['verdict']}] {r['claim']}\n      seed: {r['seed']} | ours: {r['ours']}")
    print(f"  wrote {(RESULTS / 'numbers.json').relative_to(REPO)} and results/claims.md")


if __name__ == "__main__":
    main()
