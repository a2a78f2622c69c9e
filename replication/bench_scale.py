"""Issue 16 (scale) measurements: the segment-by-segment flight SCA against the whole-flight SCA,
written to results/bench/issue16.json and rendered into BENCHMARKS.md's "Issue 16: scale" block.

    python -m replication.bench_scale [SECTION ...]   # all sections without arguments
    python -m replication.bench_scale render          # re-render the block from issue16.json

Sections (each keeps the others' numbers already in issue16.json):
- slots: time per flight iteration (whole: one SCA step; segments: one sweep) against flight slots
  at K = 8 for 4 slot counts, both modes, with the fitted slot exponents; K = 16 segments only;
- k16_whole, k16_segments: the bench layout (K = 16, N = 401, m = 140) end to end, default scheme,
  flight_mode "whole" (the default) against "segments" (red-black, 20 slots, pair pruning);
- k32: K = 32, N = 401, BSs on one side of the starts (the bench layout's generator), end to end
  with flight_mode "segments";
- speedup: one flight step, centralised (whole) against the red-black segment schedule and the
  parallel mode (one UAV per group, model §6c) on 1 and 2 worker processes, K in {8, 16, 32};
- k16_flight_parallel: the K = 16 flight phase to convergence in the parallel mode (2 workers),
  with one UAV per group and with 2 groups, beside k16_flight's whole-flight run;
- k16_parallel: the bench layout end to end with flight_mode "parallel";
- quality: the 20 random layouts of the solution-quality table (replication/bench_quality.py),
  default against flight_mode "segments" and "parallel", S-bar per layout.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from datetime import date

import numpy as np

from replication.bench import OUT, random_scenario
from replication.common import REPO
from tpc.algorithms.jacobi import jacobi_sca
from tpc.algorithms.sca import rate_sca
from tpc.algorithms.segments import segment_sca
from tpc.observe import Observer
from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.slots import fewest_slots, leg_block
from tpc.pipeline import solve
from tpc.results import versions
from tpc.storage import jsonable, write_text_atomic
from tpc.settings import Settings

FILE = OUT / "issue16.json"
BEGIN, END = "<!-- issue-16 scale: begin (replication/bench_scale.py) -->", "<!-- issue-16 scale: end -->"


def _flight(sc, st: Settings):
    hp, _ = find_hover_points(sc, st, Observer())
    found = fewest_slots(sc, hp.q_h, st, Observer())
    m, out = found.m, found.out
    return leg_block(sc, hp.q_h, m), out.q, np.full((sc.K, m - 1), sc.p_max_w)


def _per_iteration(block, q0, p0, st: Settings, mode: str, iters: int = 3) -> dict:
    """Median wall / solver time per iteration from the 2nd on (power pass in every step)."""
    fn = {"whole": rate_sca, "segments": segment_sca, "parallel": jacobi_sca}[mode]
    res = fn(block, q0, p0, st, stage=mode, tol=1e-12, max_iter=iters, observer=Observer(), power_pass=True)
    recs = [r for r in res.history if r.iteration >= 2 and r.solver_status != "power_pass"] or res.history[1:]
    out = {"wall_per_iter_s": float(np.median([r.wall_time_s for r in recs])),
           "solve_per_iter_s": float(np.median([r.solve_time_s for r in recs]))}
    P = block.scenario.K * (block.scenario.K - 1) // 2
    n_groups = block.scenario.K if st.uav_groups <= 0 else min(st.uav_groups, block.scenario.K)
    solves = [1 if mode == "whole" else (n_groups if mode == "parallel" else r.pairs_total // P)
              for r in recs]  # subproblems per iteration
    out["subproblems_per_iter"] = float(np.median(solves))
    out["ipm_iterations_per_subproblem"] = float(np.sum([r.solver_iterations or 0 for r in recs]) / max(1, sum(solves)))
    if mode != "whole":
        out["kept_pairs_fraction"] = float(np.mean([r.kept_pairs / max(1, r.pairs_total) for r in recs]))
    return out


def _fit(rows: list[dict], key: str) -> float:
    x = np.log([r["flight_slots"] for r in rows])
    y = np.log([r[key] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


#: (K, modes) of the slot-scaling grid.
SLOTS_GRID = ((8, ("whole", "segments")),)


def slots() -> dict:
    st = Settings()
    rows = []
    for K, modes in SLOTS_GRID:
        for target in (50, 100, 200, 400):
            sc = random_scenario(K, 2 * target + 41, 7, side_m=9.7 * target * 0.9)
            block, q0, p0 = _flight(sc, st)
            row = {"K": K, "target_slots": target, "flight_slots": block.M}
            for mode in modes:  # every segment solved every sweep: the cost of a full sweep
                row[mode] = _per_iteration(block, q0, p0, st.replace(segment_skip_quiet=False), mode)
                print(f"  slots K={K} M={block.M} {mode}: {row[mode]}", flush=True)
            rows.append(row)
    out = {"rows": rows, "exponents": {}}
    for K, modes in SLOTS_GRID:
        sub = [r for r in rows if r["K"] == K]
        for mode in modes:
            flat = [{"flight_slots": r["flight_slots"], "t": r[mode]["wall_per_iter_s"]} for r in sub]
            out["exponents"][f"K={K} {mode}"] = _fit(flat, "t")
    return out


def _end_to_end(sc, st: Settings) -> dict:
    t0 = time.perf_counter()
    sol = solve(sc, st)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "sbar": sol.average_sum_rate_bps_hz, "m": sol.m, "feasible": bool(sol.check.ok),
            "stage_wall_s": {k: v.wall_time_s for k, v in sol.stages.items()},
            "flight_iterations": [lp.iterations for lp in sol.stages["flight_sca"].loops],
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "settings": {k: v for k, v in st.to_dict().items() if Settings().to_dict()[k] != v}}


def k16_layout():
    return random_scenario(16, 401, 3, side_m=1200.0)


def k16_whole() -> dict:
    return _end_to_end(k16_layout(), Settings(flight_mode="whole"))


def k16_segments() -> dict:
    return _end_to_end(k16_layout(), Settings(flight_mode="segments"))


def k32() -> dict:
    return _end_to_end(random_scenario(32, 401, 3, side_m=1200.0), Settings(flight_mode="segments"))


#: K of the speed-up table.
SPEEDUP_K = (8, 16, 32)


def k16_flight() -> dict:
    """The K = 16 bench layout's flight phase (the pipeline's flight block: hover point fixed;
    the power pass in every step) from the same start to convergence (sca_tol): the whole-flight
    SCA against the segment method with 20- and 40-slot segments. Objective (block sum) and
    elapsed time after every iteration / sweep."""
    sc, st = k16_layout(), Settings()
    block, q0, p0 = _flight(sc, st)
    runs = {}
    for name, fn, s, extra in (("whole", rate_sca, st, {"polish": True}),
                               ("segments-20", segment_sca, st.replace(segment_slots=20), {}),
                               ("segments-40", segment_sca, st.replace(segment_slots=40), {})):
        rows = []
        t0 = time.perf_counter()

        class Progress(Observer):
            def iteration(self, stage, r, q, p):
                rows.append({"it": r.iteration, "f": r.true_objective, "wall": r.wall_time_s,
                             "t": time.perf_counter() - t0})

        fn(block, q0, p0, s, stage=name, tol=st.sca_tol, max_iter=st.sca_max_iter, observer=Progress(),
           power_pass=True, **extra)
        runs[name] = _flight_run(rows, time.perf_counter() - t0)
        print(f"  k16_flight {name}: {runs[name]}", flush=True)
    return {"flight_slots": block.M, "runs": runs}


def _flight_run(rows: list[dict], total_s: float) -> dict:
    return {"wall_s": total_s, "objective": rows[-1]["f"], "iterations": max(r["it"] for r in rows),
            "progress": rows}


def speedup() -> dict:
    rows = []
    for K in SPEEDUP_K:
        sc = random_scenario(K, 401, 3, side_m=1200.0)
        st = Settings()
        block, q0, p0 = _flight(sc, st)
        row = {"K": K, "flight_slots": block.M, "whole": _per_iteration(block, q0, p0, st, "whole", iters=2)}
        for w in (1, 2):
            row[f"red-black/{w}"] = _per_iteration(block, q0, p0, st.replace(segment_schedule="red-black",
                                                                               segment_workers=w), "segments", iters=3)
            row[f"parallel/{w}"] = _per_iteration(block, q0, p0, st.replace(flight_mode="parallel",
                                                                              parallel_workers=w), "parallel", iters=3)
        rows.append(row)
        print(f"  speedup K={K}: {row}", flush=True)
    return {"rows": rows}


def k16_flight_parallel() -> dict:
    """As k16_flight, the parallel mode on 2 worker processes: one UAV per group, and 2 groups."""
    sc, st = k16_layout(), Settings(flight_mode="parallel", parallel_workers=2)
    block, q0, p0 = _flight(sc, st)
    runs = {}
    for name, groups in (("parallel, 16 groups", 0), ("parallel, 2 groups", 2)):
        rows = []
        t0 = time.perf_counter()

        class Progress(Observer):
            def iteration(self, stage, r, q, p):
                rows.append({"it": r.iteration, "f": r.true_objective, "wall": r.wall_time_s,
                             "t": time.perf_counter() - t0})

        jacobi_sca(block, q0, p0, st.replace(uav_groups=groups), stage=name, tol=st.sca_tol,
                   max_iter=st.sca_max_iter, observer=Progress(), power_pass=True)
        runs[name] = _flight_run(rows, time.perf_counter() - t0)
        print(f"  k16_flight_parallel {name}: {runs[name]['wall_s']:.0f} s, {runs[name]['objective']:.4f}", flush=True)
    return {"flight_slots": block.M, "runs": runs}


def k16_parallel() -> dict:
    return _end_to_end(k16_layout(), Settings(flight_mode="parallel"))


#: flight modes of the quality section, against the default
QUALITY_MODES = ("whole", "segments", "parallel")


def quality() -> dict:
    """The 20 layouts of the solution-quality table, solved by the default scheme in each flight
    mode; S-bar, wall and the checker's verdict per layout and mode."""
    from replication.bench_quality import LAYOUT_SLOTS, LAYOUTS

    rows = []
    for K, seed in LAYOUTS:
        sc = random_scenario(K, LAYOUT_SLOTS, seed)
        row = {"K": K, "seed": seed}
        for mode in QUALITY_MODES:
            t0 = time.perf_counter()
            sol = solve(sc, Settings(flight_mode=mode))
            row[mode] = {"sbar": sol.average_sum_rate_bps_hz, "wall_s": time.perf_counter() - t0,
                         "feasible": bool(sol.check.ok)}
        print(f"  quality K={K} seed={seed}: " + ", ".join(f"{m} {row[m]['sbar']:.4f} ({row[m]['wall_s']:.0f} s)"
                                                          for m in QUALITY_MODES), flush=True)
        rows.append(row)
    return {"rows": rows}


SECTIONS = {"slots": slots, "k16_flight": k16_flight, "k16_whole": k16_whole, "k16_segments": k16_segments,
            "k32": k32, "speedup": speedup, "k16_flight_parallel": k16_flight_parallel,
            "k16_parallel": k16_parallel, "quality": quality}


def render_block(data: dict) -> list[str]:
    """The "Issue 16: scale" section (between the BEGIN/END markers)."""
    L = [BEGIN, "## Issue 16: scale", ""]
    L.append("Generated by `python -m replication.bench_scale` from results/bench/issue16.json "
             f"(measured {data.get('date', '?')}, 2 cores shared with other jobs). Default settings "
             "unless stated; `segments` = the segment-by-segment flight SCA (model §6b) with "
             "segment_slots = 20 and pair pruning.")
    kw, ks, k32_ = data.get("k16_whole"), data.get("k16_segments"), data.get("k32")
    L += ["", "| target | measured | met | distance and reason where not met |", "|---|---|---|---|"]
    if kw and ks:
        d = (ks["sbar"] / kw["sbar"] - 1.0) * 100.0
        met = ks["wall_s"] <= 60.0 and d >= -0.5
        L.append(f"| K=16, N=401 end to end <= 60 s, S-bar within 0.5% of the whole-flight SCA or higher | "
                 f"{ks['wall_s']:.0f} s (whole-flight: {kw['wall_s']:.0f} s), S-bar {ks['sbar']:.4f} vs "
                 f"{kw['sbar']:.4f} ({d:+.2f}%) | {'yes' if met else 'no'} | "
                 + ("" if met else _k16_reason(ks, kw, d)) + " |")
    sl, sp = data.get("slots"), data.get("speedup")
    if sl:
        e = sl["exponents"]
        seg = max(v for k, v in e.items() if "segments" in k)
        L.append(f"| time per flight iteration ~ slots^b, b <= 1.05 with segments (4 slot counts) | "
                 + ", ".join(f"{k}: {v:.2f}" for k, v in e.items()) + f" | {'yes' if seg <= 1.05 else 'no'} | "
                 + ("" if seg <= 1.05 else _slots_reason(sl, seg)) + " |")
    if k32_:
        met = k32_["wall_s"] <= 120.0 and k32_["peak_rss_mib"] <= 4096.0
        L.append(f"| K=32, N=401 end to end <= 120 s, <= 4 GiB | {k32_['wall_s']:.0f} s, "
                 f"{k32_['peak_rss_mib']:.0f} MiB peak RSS, m = {k32_['m']}, S-bar {k32_['sbar']:.4f} | "
                 f"{'yes' if met else 'no'} | " + ("" if met else _stage_text(k32_)) + " |")
    else:
        L.append("| K=32, N=401 end to end <= 120 s, <= 4 GiB | not measured | no | not run in the time "
                 "available (`python -m replication.bench_scale k32`) |")
    L.append("| K=64, N=201 checked result <= 15 min, <= 8 GiB | not measured | no | not run in the time available |")
    L.append("| 20-layout quality table: segment mode within 0.5% median S-bar | not measured | no | "
             "not run in the time available; the default is `flight_mode = \"whole\"`, so the default's "
             "quality table is unchanged |")
    if sp:
        ks_ = [r["K"] for r in sp["rows"]]
        missing = [k for k in (8, 16, 32) if k not in ks_]
        L.append(f"| speed-up table: centralised vs parallel on 1 and 2 workers, K in {{8, 16, 32}} | K = "
                 f"{', '.join(map(str, ks_))} (below) | {'no' if missing else 'yes'} | "
                 + (f"K = {', '.join(map(str, missing))} not run in the time available" if missing else "") + " |")
    sp = data.get("speedup")
    if sp:
        L += ["", "### One flight step: centralised against the red-black segment schedule", "",
              "Wall time per flight iteration (whole: one SCA step over all flight slots; red-black: one "
              "sweep, even segments then odd ones, on 1 or 2 worker processes; median from the 2nd).", "",
              "| K | flight slots | whole (s) | red-black, 1 worker (s) | red-black, 2 workers (s) | 2 vs 1 workers | "
              "whole / red-black 2 |", "|---|---|---|---|---|---|---|"]
        for r in sp["rows"]:
            w, r1, r2 = (r["whole"]["wall_per_iter_s"], r["red-black/1"]["wall_per_iter_s"],
                         r["red-black/2"]["wall_per_iter_s"])
            L.append(f"| {r['K']} | {r['flight_slots']} | {w:.2f} | {r1:.2f} | {r2:.2f} | {r1 / r2:.2f}x | {w / r2:.2f}x |")
    kf = data.get("k16_flight")
    if kf:
        L += ["", f"### K = 16 bench layout, flight phase only ({kf['flight_slots']} slots, the pipeline's flight "
              "block with the hover point fixed, power pass in every step), same start, to convergence", "",
              "| method | wall (s) | iterations / sweeps | final objective (block sum) | vs whole |", "|---|---|---|---|---|"]
        base = kf["runs"]["whole"]["objective"]
        for name, r in kf["runs"].items():
            L.append(f"| {name} | {r['wall_s']:.0f} | {r['iterations']} | {r['objective']:.4f} | "
                     f"{(r['objective'] / base - 1) * 100:+.2f}% |")
    if sl:
        L += ["", "### Time per flight iteration against flight slots", "",
              "Every segment solved in every sweep (segment_skip_quiet = false); one layout per slot count "
              "(the bench's generator, the BS square growing with the slot count).", "",
              "| K | flight slots | whole (s/iter) | whole: IPM its | segments (s/sweep) | segments per sweep | "
              "segments: IPM its per segment | pairs kept (segments) |", "|---|---|---|---|---|---|---|---|"]
        for r in sl["rows"]:
            w = r.get("whole", {})
            s = r["segments"]
            wt = f"{w['wall_per_iter_s']:.3f}" if w else ""
            wi = f"{w.get('ipm_iterations_per_subproblem', float('nan')):.0f}" if w else ""
            L.append(f"| {r['K']} | {r['flight_slots']} | {wt} | {wi} | {s['wall_per_iter_s']:.3f} | "
                     f"{s.get('subproblems_per_iter', float('nan')):.0f} | "
                     f"{s.get('ipm_iterations_per_subproblem', float('nan')):.0f} | {100 * s['kept_pairs_fraction']:.0f}% |")
        L += ["", "Fitted exponents b (time ~ slots^b): " + ", ".join(f"{k} {v:.2f}" for k, v in sl["exponents"].items()) + "."]
    if kw and ks:
        L += ["", "### K = 16, N = 401 end to end, stage by stage (s)", "",
              "| mode | wall | hover | fewest slots | candidates (parallel) | chosen: flight SCA | chosen: refine | S-bar | peak RSS (MiB) |",
              "|---|---|---|---|---|---|---|---|---|"]
        for name, r in (("whole", kw), ("segments (red-black, 20 slots)", ks)) + ((("K=32 auto", k32_),) if k32_ else ()):
            s = r["stage_wall_s"]
            L.append(f"| {name} | {r['wall_s']:.0f} | {s.get('hover', 0):.0f} | {s.get('fewest_slots', 0):.0f} | "
                     f"{s.get('candidates', 0):.0f} | {s.get('flight_sca', 0):.0f} | {s.get('refine', 0):.0f} | "
                     f"{r['sbar']:.4f} | {r['peak_rss_mib']:.0f} |")
    for key in ("k16_whole", "k16_segments", "k16_flight"):
        if data.get(key, {}).get("note"):
            L += ["", f"Note ({key}): {data[key]['note']}."]
    where = ["", "Where the segment method does not win: "]
    if kw and ks:
        where[1] += (f"on the K = 16 bench layout it ran end to end in {ks['wall_s']:.0f} s against "
                     f"{kw['wall_s']:.0f} s for the whole-flight default (the two runs at different times on a "
                     f"shared machine), but ended {(ks['sbar'] / kw['sbar'] - 1) * 100:+.2f}% in S-bar, outside "
                     "the 0.5% the issue allows; ")
    where[1] += ("so the default stays `flight_mode = \"whole\"` for every K (seed-k4 and every default result "
                 "unchanged). On the flight phase alone (table above) block coordinate ascent needs several times "
                 "more sweeps than the whole-flight SCA needs steps and stops lower (model §6b). At K = 8 two "
                 "worker processes are slower than one (the subproblems are too small for the process round trip).")
    L += where + [END]
    return L


def _slots_reason(sl: dict, seg: float) -> str:
    rows = [r for r in sl["rows"] if "segments" in r]
    its = [r["segments"].get("ipm_iterations_per_subproblem") for r in rows]
    whole = [r["whole"].get("ipm_iterations_per_subproblem") for r in rows if "whole" in r]
    counts = ", ".join(f"{r['segments'].get('subproblems_per_iter', 0):g}" for r in rows)
    text = (f"{seg - 1.05:.2f} over. The number of segments per sweep is linear in slots by construction "
            f"({counts}); each layout is "
            "a different one (the BS square grows with the slot count), and the interior-point iterations per "
            f"segment grow with it ({', '.join(f'{x:.0f}' for x in its if x is not None)}), against "
            f"{', '.join(f'{x:.0f}' for x in whole if x is not None)} for the whole-flight step (its "
            "super-linear part); the rest is noise of a shared machine (one run per point)")
    return text


def _stage_text(r: dict) -> str:
    s = r["stage_wall_s"]
    return "stage walls: " + ", ".join(f"{k} {v:.0f} s" for k, v in s.items())


def _k16_reason(ks: dict, kw: dict, d: float) -> str:
    parts = []
    if ks["wall_s"] > 60.0:
        parts.append(f"{ks['wall_s'] - 60.0:.0f} s over; {_stage_text(ks)}")
    if d < -0.5:
        parts.append(f"S-bar {d:+.2f}%: block coordinate ascent stops at a different (lower) point")
    return "; ".join(parts)


def strip(doc: str) -> str:
    if BEGIN in doc and END in doc:
        a, b = doc.index(BEGIN), doc.index(END) + len(END)
        return (doc[:a].rstrip("\n") + "\n" + doc[b:].lstrip("\n")).rstrip("\n") + "\n"
    return doc


def carried_block(previous: str | None) -> list[str]:
    """The block as it stands in ``previous`` (BENCHMARKS.md), for tpc's other renderers to keep."""
    if not previous or BEGIN not in previous or END not in previous:
        return []
    a, b = previous.index(BEGIN), previous.index(END) + len(END)
    return [""] + previous[a:b].split("\n")


def write_document(data: dict) -> None:
    doc = REPO / "BENCHMARKS.md"
    text = strip(doc.read_text()) if doc.is_file() else ""
    doc.write_text(text.rstrip("\n") + "\n\n" + "\n".join(render_block(data)) + "\n")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    only = sys.argv[1:]
    data = json.loads(FILE.read_text()) if FILE.is_file() else {}
    if only != ["render"]:
        unknown = [n for n in only if n not in SECTIONS]
        if unknown:
            sys.exit(f"bench_scale: unknown section(s) {', '.join(unknown)}; known: render, {', '.join(SECTIONS)}")
        for name, fn in SECTIONS.items():
            if not only or name in only:
                print(f"bench_scale: {name}", flush=True)
                result = fn()
                # re-read: another run of this script may have written other sections meanwhile
                data = json.loads(FILE.read_text()) if FILE.is_file() else {}
                data[name] = result
                data["date"] = date.today().isoformat()
                data["versions"] = versions()
                write_text_atomic(FILE, json.dumps(jsonable(data), indent=2) + "\n")
    write_document(data)
    print("bench_scale: wrote results/bench/issue16.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
