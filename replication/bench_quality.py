"""`make bench` section ``quality`` (issue 11): solution quality of the default scheme.

- seed-k4: the default scheme (``joint``) and the seed's method (``pipeline``) side by side,
  wall time and S-bar, and the reference IPOPT answer ``../shared/anchors/seed-k4-ipopt-best.npz``
  (relative to the repository) after the per-slot power allocation, with the gap joint -> anchor
  decomposed over windows of 10 slots of the first half of the horizon;
- 20 random layouts (K in {2, 3, 4, 6, 8}, 4 each, N = 201, seeds 9001-9020): default, pipeline
  and IPOPT (CasADi, from the default's SCA start), S-bar and wall time each.

:func:`quality` measures (raw numbers only); :func:`render_quality` turns them into markdown and
computes every verdict and reason from the stored numbers, so ``python -m replication.bench render``
re-renders without re-measuring.
"""

from __future__ import annotations

import time
import traceback
from datetime import date

import numpy as np

from replication import blocks
from replication.common import REPO, seed_scenario

#: The reference IPOPT answer on seed-k4 (not in this repository; the row is skipped when missing).
ANCHOR = REPO.parent / "shared" / "anchors" / "seed-k4-ipopt-best.npz"
SBAR_TARGET = 11.94
WALL_TARGET_S = 5.0
WALL_VS_PIPELINE = 2.0
WINDOW = 10
#: (K, seed) of the random layouts; seeds 9001-9020 are used nowhere else in the repository.
LAYOUT_KS = (2, 3, 4, 6, 8)
LAYOUTS = tuple((K, 9001 + 4 * i + j) for i, K in enumerate(LAYOUT_KS) for j in range(4))
LAYOUT_SLOTS = 201
IPOPT_WINS_ALLOWED = 1
TIME_RATIO_TARGET = 0.1
#: Relative S-bar tolerance of a tie (">=" holds when a >= b * (1 - REL_TIE)).
REL_TIE = 1e-6

BEGIN = "<!-- issue-11 quality: begin -->"
END = "<!-- issue-11 quality: end -->"

#: The file this section is stored in (``quality``, beside the issue-5 sections of replication/bench.py).
JSON = blocks.DATA / "bench.json"

#: The issue-5 sections of that file (replication/bench.py); without them the rest of BENCHMARKS.md
#: is carried over and the quality block says so.
ISSUE5 = ("overhead", "pipeline_vs_full", "scaling", "k16")


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:300]


def _stage_walls(sol) -> dict[str, float]:
    return {k: float(v.wall_time_s) for k, v in sol.stages.items()}


def _candidates(sol) -> dict:
    st = sol.stages.get("candidates")
    if st is None:
        return {}
    det = st.info
    return {"workers": det.workers, "chosen": det.chosen, "count": len(det.table),
            "pruned": sum(1 for r in det.table if r.pruned)}


def _gap_decomposition(sc, q_j, p_j, q_a, p_a) -> dict:
    """Per-slot sum-rate difference anchor - joint, summed over windows of WINDOW slots of 1..ceil(N/2)."""
    from tpc.model.rates import rates_bps_hz

    N, half = sc.N, sc.half_slots
    r_a = rates_bps_hz(sc, q_a[:, :, 1:N + 1], p_a[:, 1:N + 1])  # [K, N]
    r_j = rates_bps_hz(sc, q_j[:, :, 1:N + 1], p_j[:, 1:N + 1])
    diff_k = r_a - r_j
    diff = diff_k.sum(axis=0)  # = model.sum_rate_bps_hz(anchor) - model.sum_rate_bps_hz(joint)
    windows = []
    for s0 in range(0, half, WINDOW):
        s1 = min(s0 + WINDOW, half)
        windows.append({"first_slot": s0 + 1, "last_slot": s1, "gap_sum": float(diff[s0:s1].sum()),
                        "gap_sum_per_uav": diff_k[:, s0:s1].sum(axis=1).tolist()})
    return {"N": N, "half": half, "window": WINDOW, "total_gap_sum": float(diff.sum()),
            "half_gap_sum": float(diff[:half].sum()), "windows": windows,
            "per_slot_gap": diff.tolist()}


def seed_k4() -> dict:
    from tpc.model.checker import check
    from tpc.schemes.joint import allocate_power_solution
    from tpc.schemes.pipeline import solve

    sc = seed_scenario()
    out: dict = {}
    joint = pipe = None
    try:
        joint, t = _timed(solve, sc)
        out["joint"] = {"wall_s": t, "sbar": joint.average_sum_rate_bps_hz, "m": joint.m,
                        "stage_wall_s": _stage_walls(joint), "candidates": _candidates(joint)}
    except Exception as exc:  # noqa: BLE001 - recorded, the section goes on
        out["joint"] = {"error": _error(exc)}
        traceback.print_exc()
    try:
        pipe, t = _timed(solve, sc, scheme="pipeline")
        out["pipeline"] = {"wall_s": t, "sbar": pipe.average_sum_rate_bps_hz, "m": pipe.m,
                           "stage_wall_s": _stage_walls(pipe)}
    except Exception as exc:  # noqa: BLE001
        out["pipeline"] = {"error": _error(exc)}
        traceback.print_exc()
    if not ANCHOR.is_file():
        out["anchor"] = {"missing": str(ANCHOR)}
        return out
    try:
        z = np.load(ANCHOR)
        q_a, p_a = np.asarray(z["q"], float), np.asarray(z["p"], float)
        rep_raw = check(sc, q_a, p_a)
        p2 = allocate_power_solution(sc, q_a, p_a)
        rep = check(sc, q_a, p2)
        out["anchor"] = {"path": "../shared/anchors/seed-k4-ipopt-best.npz", "ok": bool(rep.ok),
                         "worst_violation": float(rep.worst_violation), "sbar": rep.average_sum_rate_bps_hz,
                         "sbar_as_stored": rep_raw.average_sum_rate_bps_hz, "ok_as_stored": bool(rep_raw.ok)}
        if joint is not None:
            out["anchor"]["gap"] = _gap_decomposition(sc, joint.q, joint.p, q_a, p2)
    except Exception as exc:  # noqa: BLE001
        out["anchor"] = {"error": _error(exc)}
        traceback.print_exc()
    return out


def _method(fn) -> dict:
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - recorded per layout and method
        traceback.print_exc()
        return {"error": _error(exc)}


def layouts() -> list[dict]:
    from replication.bench import random_scenario
    from tpc.schemes.baselines import solve_ipopt
    from tpc.schemes.pipeline import solve

    rows = []
    for K, seed in LAYOUTS:
        sc = random_scenario(K, LAYOUT_SLOTS, seed)
        row: dict = {"K": K, "seed": seed, "slots": LAYOUT_SLOTS, "name": sc.name}
        holder = {}

        def joint():
            sol, t = _timed(solve, sc)
            holder["joint"] = sol
            return {"sbar": sol.average_sum_rate_bps_hz, "wall_s": t, "m": sol.m,
                    "candidates": _candidates(sol)}

        def pipeline():
            sol, t = _timed(solve, sc, scheme="pipeline")
            return {"sbar": sol.average_sum_rate_bps_hz, "wall_s": t, "m": sol.m}

        def ipopt():
            if "joint" not in holder:
                return {"error": "no start: the default scheme failed on this layout"}
            j = holder["joint"]
            r, t = _timed(solve_ipopt, sc, j.start_q, j.start_p)
            return {"sbar": r.check.average_sum_rate_bps_hz, "wall_s": t, "own_wall_s": r.wall_time_s,
                    "ok": bool(r.check.ok), "worst_violation": float(r.check.worst_violation),
                    "status": r.status, "iterations": int(r.iterations)}

        row["joint"] = _method(joint)
        row["pipeline"] = _method(pipeline)
        row["ipopt"] = _method(ipopt)
        print(f"  quality K={K} seed={seed}: " + "; ".join(
            f"{m} " + (f"S-bar {row[m]['sbar']:.4f} in {row[m]['wall_s']:.1f} s" if "sbar" in row[m] else row[m]["error"])
            for m in ("joint", "pipeline", "ipopt")), flush=True)
        rows.append(row)
    return rows


def quality() -> dict:
    import os

    from tpc.io.result_folder import git_commit

    out = {"date": date.today().isoformat(), "load_average_before": os.getloadavg(), "code_before": git_commit()}
    out["seed_k4"] = seed_k4()
    print(f"  quality seed-k4: { {k: {kk: vv for kk, vv in v.items() if kk in ('sbar', 'wall_s', 'ok', 'error')} for k, v in out['seed_k4'].items()} }",
          flush=True)
    out["layouts"] = layouts()
    out["load_average_after"] = os.getloadavg()
    out["code_after"] = git_commit()
    return out


# --- rendering: every verdict and reason is computed here from the stored numbers -------------

def _ok(b: bool) -> str:
    return "yes" if b else "no"


def _ge(a: float, b: float) -> bool:
    return a >= b * (1 - REL_TIE) if b > 0 else a >= b


def _fmt(v: dict, key: str, spec: str) -> str:
    return format(v[key], spec) if key in v and v[key] is not None else "error"


def _slots(w: dict) -> str:
    return f"{w['first_slot']}-{w['last_slot']}"


def _seed_k4_rows(s: dict) -> tuple[list[str], list[str]]:
    """(target rows, extra lines) for seed-k4."""
    j, p, a = s.get("joint", {}), s.get("pipeline", {}), s.get("anchor", {})
    rows, extra = [], []
    if "sbar" in j:
        met = j["sbar"] >= SBAR_TARGET
        why = f"{SBAR_TARGET - j['sbar']:.4f} bit/s/Hz short"
        gap = a.get("gap")
        if "sbar" in a and gap:
            wins = sorted(gap["windows"], key=lambda w: -w["gap_sum"])
            top = wins[:2]
            half = gap["half_gap_sum"]
            share = sum(w["gap_sum"] for w in top) / half if half else float("nan")
            def who(w):
                per = w["gap_sum_per_uav"]
                up = [f"UAV {k + 1} {v:+.3f}" for k, v in enumerate(per) if v > 1e-3]
                down = [f"UAV {k + 1} {v:+.3f}" for k, v in enumerate(per) if v < -1e-3]
                return f"{w['gap_sum']:+.3f}: " + ", ".join(up + down)
            why += (f"; the reference IPOPT answer with per-slot powers reaches {a['sbar']:.4f} "
                    f"({a['sbar'] - j['sbar']:+.4f} over the default); of the gap over the first half (slots 1-{gap['half']}, "
                    f"sum of per-slot sum-rate differences {half:+.3f}, {100 * half / gap['total_gap_sum']:.0f}% of the "
                    f"whole horizon's {gap['total_gap_sum']:+.3f}) the two largest {gap['window']}-slot windows, slots "
                    f"{_slots(top[0])} ({who(top[0])}) and {_slots(top[1])} ({who(top[1])}), carry {100 * share:.0f}% of it "
                    "(per-UAV rate sums, reference minus default)")
            if gap["total_gap_sum"] < 0:
                why += " (the default is above the anchor: no gap to decompose)"
        elif "missing" in a:
            why += "; reference answer not found (gap not decomposed)"
        rows.append((f"seed-k4: default S-bar >= {SBAR_TARGET}", f"{j['sbar']:.4f}", met, why))
        st = dict(j.get("stage_wall_s", {}))
        c = j.get("candidates", {})
        inner = sorted(((k, v) for k, v in st.items() if k not in ("hover", "candidates")), key=lambda kv: -kv[1])
        st_txt = (f"hover points {st.get('hover', float('nan')):.1f} s, candidate pool {st.get('candidates', float('nan')):.1f} s "
                  "(chosen candidate: " + ", ".join(f"{k} {v:.1f} s" for k, v in inner) + ")")
        rows.append((f"seed-k4: default end to end <= {WALL_TARGET_S:.0f} s", f"{j['wall_s']:.1f} s",
                     j["wall_s"] <= WALL_TARGET_S,
                     f"{j['wall_s'] - WALL_TARGET_S:.1f} s over; stage walls: {st_txt}; "
                     f"{c.get('count', '?')} hover candidates on {c.get('workers', '?')} worker processes"))
        if "wall_s" in p:
            r = j["wall_s"] / p["wall_s"]
            rows.append((f"seed-k4: default wall <= {WALL_VS_PIPELINE:.0f}x the pipeline's (same run)",
                         f"{r:.2f}x ({j['wall_s']:.1f} s vs {p['wall_s']:.1f} s)", r <= WALL_VS_PIPELINE,
                         f"{r - WALL_VS_PIPELINE:.2f}x over; {c.get('count', '?')} hover candidates each solved end to end "
                         f"on {c.get('workers', '?')} worker processes (candidate pool {st.get('candidates', float('nan')):.1f} s); "
                         f"in the chosen one the flight SCA (a power pass before every step) takes "
                         f"{st.get('flight_sca', float('nan')):.1f} s against the pipeline's "
                         f"{p.get('stage_wall_s', {}).get('flight_sca', float('nan')):.1f} s, and the half-horizon refinement "
                         f"{st.get('refine', 0.0):.1f} s more"))
    else:
        rows.append((f"seed-k4: default S-bar >= {SBAR_TARGET}", f"error: {j.get('error')}", False, "the default scheme failed"))
    extra.append("| seed-k4 | S-bar | wall (s) | note |")
    extra.append("|---|---|---|---|")
    for lab, v, note in (("default (joint)", j, f"m = {j.get('m')}"), ("pipeline (seed's method)", p, f"m = {p.get('m')}")):
        extra.append(f"| {lab} | {_fmt(v, 'sbar', '.4f')} | {_fmt(v, 'wall_s', '.1f')} | {v.get('error', note)} |")
    if "sbar" in a:
        extra.append(f"| reference IPOPT answer, per-slot powers (`{a['path']}`) | {a['sbar']:.4f} | | as stored "
                     f"{a['sbar_as_stored']:.4f}; checker {'feasible' if a['ok'] else 'VIOLATED'} |")
    elif "missing" in a:
        extra.append("| reference IPOPT answer | | | file not found: row skipped |")
    elif "error" in a:
        extra.append(f"| reference IPOPT answer | | | error: {a['error']} |")
    return rows, extra


#: Issue 26: no layout's default wall above this multiple of its pipeline wall (same run).
PIPELINE_WALL_TARGET = 2.0


def _pipeline_wall_rows(L: list[dict]) -> list:
    """Issue 26's per-layout time target: the default's wall against the pipeline's, same run;
    the layouts above it with their ratio and how many hover candidates the default solved."""
    both = [r for r in L if "wall_s" in r["joint"] and "wall_s" in r["pipeline"]]
    if not both:
        return []
    ratio = {id(r): r["joint"]["wall_s"] / r["pipeline"]["wall_s"] for r in both}
    over = sorted((r for r in both if ratio[id(r)] > PIPELINE_WALL_TARGET), key=lambda r: -ratio[id(r)])
    worst = max(both, key=lambda r: ratio[id(r)])
    tj, tp = sum(r["joint"]["wall_s"] for r in both), sum(r["pipeline"]["wall_s"] for r in both)
    def cands(r) -> str:
        c = r["joint"].get("candidates", {})
        if not c.get("count"):
            return ""
        return f" ({c['count']} hover candidates" + (f", {c['pruned']} pruned" if "pruned" in c else "") + ")"

    several = sum(1 for r in over if r["joint"].get("candidates", {}).get("count", 0) > 1)
    why = (f"{len(over)} layouts above: " + ", ".join(f"K={r['K']} seed {r['seed']} {ratio[id(r)]:.1f}x{cands(r)}"
                                                        for r in over)
           + f"; {several} of them have more than one hover candidate: each runs its fewest-slots search and "
           "first flight loop (a power pass before every step), and the ones not pruned after it their "
           "detours and refinement, where the pipeline solves one flight (the issue-26 profile block)")
    return [(f"random layouts (issue 26): no layout's default wall above {PIPELINE_WALL_TARGET:g}x its pipeline wall "
             "(same run)", f"{len(over)} of {len(both)} above; largest {ratio[id(worst)]:.2f}x (K={worst['K']} seed "
             f"{worst['seed']}); in total {tj / tp:.2f}x ({tj:.1f} s vs {tp:.1f} s)", not over, why)]


def _layout_rows(L: list[dict]) -> tuple[list, list[str]]:
    n = len(L)
    ok = lambda v: "sbar" in v  # noqa: E731
    feas = lambda v: ok(v) and v.get("ok", True)  # noqa: E731
    rows = []
    # default >= IPOPT
    d_ge_i, ipopt_wins, infeas, errs, gains = 0, [], [], [], []
    for r in L:
        j, i = r["joint"], r["ipopt"]
        lab = f"K={r['K']} seed {r['seed']}"
        if not ok(j):
            errs.append(f"{lab}: default {j['error']}")
            continue
        if not ok(i):
            errs.append(f"{lab}: IPOPT {i['error']}")
            d_ge_i += 1
            continue
        if not i["ok"]:
            infeas.append(lab)
            d_ge_i += 1
            continue
        gains.append(100 * (j["sbar"] / i["sbar"] - 1))
        if _ge(j["sbar"], i["sbar"]):
            d_ge_i += 1
        else:
            ipopt_wins.append(f"{lab} (IPOPT {i['sbar']:.4f} vs {j['sbar']:.4f}, {100 * (i['sbar'] / j['sbar'] - 1):+.2f}%)")
    need = n - IPOPT_WINS_ALLOWED
    med = f"median gain {np.median(gains):+.2f}% over {len(gains)} layouts with both feasible" if gains else "no layout with both feasible"
    why = [f"{need - d_ge_i} short"]
    if ipopt_wins:
        why.append("IPOPT higher on " + "; ".join(ipopt_wins))
    if errs:
        why.append("errors: " + "; ".join(errs))
    ties = [f"K={r['K']} seed {r['seed']}" for r in L if ok(r["joint"]) and feas(r["ipopt"])
            and abs(r["joint"]["sbar"] / r["ipopt"]["sbar"] - 1) < 1e-5]
    txt = (f"{d_ge_i} of {n}; {med}" + (f"; within 1e-5 relative (tied): {', '.join(ties)}" if ties else "")
           + (f"; IPOPT infeasible (default wins) on {', '.join(infeas)}" if infeas else ""))
    rows.append((f"random layouts: default >= IPOPT on >= {need} of {n}", txt, d_ge_i >= need, "; ".join(why)))
    # default >= pipeline
    d_ge_p, pipe_wins, errs_p = 0, [], []
    for r in L:
        j, p = r["joint"], r["pipeline"]
        lab = f"K={r['K']} seed {r['seed']}"
        if not ok(j):
            errs_p.append(f"{lab}: default {j['error']}")
        elif not ok(p):
            errs_p.append(f"{lab}: pipeline {p['error']}")
            d_ge_p += 1
        elif _ge(j["sbar"], p["sbar"]):
            d_ge_p += 1
        else:
            pipe_wins.append(f"{lab} (pipeline {p['sbar']:.4f} vs default {j['sbar']:.4f}, "
                             f"{100 * (j['sbar'] / p['sbar'] - 1):+.2f}%)")
    gp = [100 * (r["joint"]["sbar"] / r["pipeline"]["sbar"] - 1) for r in L if ok(r["joint"]) and ok(r["pipeline"])]
    why = [f"{n - d_ge_p} short"]
    if pipe_wins:
        why.append("the pipeline is higher on " + "; ".join(pipe_wins))
    if errs_p:
        why.append("errors: " + "; ".join(errs_p))
    ties = [f"K={r['K']} seed {r['seed']}" for r in L if ok(r["joint"]) and ok(r["pipeline"])
            and abs(r["joint"]["sbar"] / r["pipeline"]["sbar"] - 1) < 1e-5]
    rows.append((f"random layouts: default >= seed scheme (pipeline) on {n} of {n}",
                 f"{d_ge_p} of {n}" + (f"; median gain {np.median(gp):+.2f}%, range {min(gp):+.2f}% to {max(gp):+.2f}%" if gp else "")
                 + (f"; within 1e-5 relative (tied): {', '.join(ties)}" if ties else ""), d_ge_p == n, "; ".join(why)))
    # time
    both = [r for r in L if ok(r["joint"]) and "wall_s" in r["ipopt"]]
    if both:
        tj = sum(r["joint"]["wall_s"] for r in both)
        ti = sum(r["ipopt"]["wall_s"] for r in both)
        ratio = tj / ti
        per_k = []
        for K in sorted({r["K"] for r in both}):
            bk = [r for r in both if r["K"] == K]
            per_k.append(f"K={K} {sum(r['joint']['wall_s'] for r in bk) / sum(r['ipopt']['wall_s'] for r in bk):.2f}")
        ratios = [r["joint"]["wall_s"] / r["ipopt"]["wall_s"] for r in both]
        big = [r for r in both if r["K"] >= 6]
        tp = sum(r["pipeline"]["wall_s"] for r in both if "wall_s" in r["pipeline"])
        why = (f"{ratio / TIME_RATIO_TARGET:.1f}x the allowed ratio: the default would need <= {TIME_RATIO_TARGET * ti:.1f} s "
               f"in total; default/IPOPT wall by K: {', '.join(per_k)}; per layout {min(ratios):.2f} to {max(ratios):.2f} "
               f"(layouts at or below {TIME_RATIO_TARGET:g}: {sum(x <= TIME_RATIO_TARGET for x in ratios)})"
               + (f"; the K >= 6 layouts take {sum(r['joint']['wall_s'] for r in big):.1f} s of the default's {tj:.1f} s"
                  if big else "")
               + (f"; even the seed's pipeline takes {tp / ti:.2f} of IPOPT's wall ({tp:.1f} s), and the default "
                  f"{tj / tp:.1f}x the pipeline's" if tp else ""))
        rows.append((f"random layouts: total default wall <= 1/{1 / TIME_RATIO_TARGET:.0f} of total IPOPT wall",
                     f"{ratio:.3f} ({tj:.1f} s vs {ti:.1f} s over {len(both)} layouts)", ratio <= TIME_RATIO_TARGET, why))
    rows += _pipeline_wall_rows(L)
    table = ["| K | seed | S-bar default | S-bar seed scheme | S-bar IPOPT | wall default (s) | wall seed scheme (s) | "
             "wall IPOPT (s) | IPOPT status |", "|---|---|---|---|---|---|---|---|---|"]
    for r in L:
        j, p, i = r["joint"], r["pipeline"], r["ipopt"]
        ist = i.get("error") or f"{i['status']}, {i['iterations']} it." + ("" if i["ok"] else ", checker VIOLATED")
        isb = _fmt(i, "sbar", ".4f") + ("" if i.get("ok", True) else " (infeasible)")
        table.append(f"| {r['K']} | {r['seed']} | {_fmt(j, 'sbar', '.4f')} | {_fmt(p, 'sbar', '.4f')} | {isb} | "
                     f"{_fmt(j, 'wall_s', '.1f')} | {_fmt(p, 'wall_s', '.1f')} | {_fmt(i, 'wall_s', '.1f')} | {ist} |")
    errors = [f"K={r['K']} seed {r['seed']} {m}: {r[m]['error']}" for r in L for m in ("joint", "pipeline")
              if "error" in r[m]]
    if errors:
        table += ["", "Errors: " + "; ".join(errors) + "."]
    return rows, table


def render_quality(q: dict, carried: bool = False) -> list[str]:
    lines = [BEGIN, "", "## Solution quality (issue 11)", ""]
    if carried:
        lines += ["The sections above were carried over from the previous BENCHMARKS.md (results/bench/bench.json "
                  "held only this section); this section is generated from results/bench/bench.json.", ""]
    lines += [f"Measured {q.get('date', '?')}. Default scheme `joint` (`tpc.schemes.pipeline.solve`), the seed's method "
              "`pipeline`, and IPOPT (CasADi, full horizon, from the default's SCA start, `tpc.schemes.baselines.solve_ipopt`); "
              "every answer through the exact checker; walls by `time.perf_counter` around each call, in one run. "
              f"A tie within a relative {REL_TIE:g} counts as >=."
              + (f" Load average (1 min) {q['load_average_before'][0]:.1f} before and {q['load_average_after'][0]:.1f} after "
                 "the section, on 2 cores." if "load_average_after" in q else "")
              + (f" Source tree: {q['code_before']}" + ("" if q.get("code_after") == q["code_before"]
                                                       else f" at the start, {q.get('code_after')} at the end") + "."
                 if q.get("code_before") else "")
              + (f" {q['code_note']}" if q.get("code_note") else ""), "",
              "| target | measured | met | distance and reason where not met |", "|---|---|---|---|"]
    rows, extra = _seed_k4_rows(q.get("seed_k4", {}))
    L = q.get("layouts", [])
    lrows, table = _layout_rows(L) if L else ([], [])
    for name, measured, met, why in rows + lrows:
        lines.append(f"| {name} | {measured} | {_ok(met)} | {'' if met else why} |")
    lines += ["", "### seed-k4", ""] + extra
    gap = q.get("seed_k4", {}).get("anchor", {}).get("gap")
    if gap:
        lines += ["", f"Gap default -> reference answer over the first half, per {gap['window']}-slot window "
                  "(sum over the window of the per-slot sum-rate difference, bit/s/Hz; per UAV in brackets):", ""]
        lines += ["| slots | gap | per UAV |", "|---|---|---|"]
        for w in gap["windows"]:
            lines.append(f"| {_slots(w)} | {w['gap_sum']:+.3f} | {', '.join(f'{x:+.3f}' for x in w['gap_sum_per_uav'])} |")
    if L:
        lines += ["", f"### {len(L)} random layouts (N = {L[0]['slots']}, `random_scenario(K, {L[0]['slots']}, seed)`)", ""]
        lines += table
    lines += ["", END]
    return lines


def strip_block(text: str) -> str:
    """``text`` without its quality block (between BEGIN and END, inclusive)."""
    if BEGIN not in text:
        return text
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1] if END in rest else ""
    return head.rstrip() + "\n" + tail.lstrip("\n")


def _render_stored(data: dict) -> list[str]:
    """The quality block as replication/bench.py renders it from its whole file ``data``."""
    return render_quality(data["quality"], carried=not all(key in data for key in ISSUE5))


BLOCK = blocks.MarkedBlock(BEGIN, END, _render_stored)
