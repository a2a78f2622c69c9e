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
  with flight_mode "parallel", in a child process with a time budget;
- k64: K = 64, N = 201 (BS square 600 m), the same way;
- speedup: one flight step, centralised (whole) against the red-black segment schedule and the
  parallel mode (one UAV per group, model §6c) on 1 and 2 worker processes, K in {8, 16, 32};
- k16_flight_parallel: the K = 16 flight phase to convergence in the parallel mode (2 workers),
  with one UAV per group and with 2 groups, beside k16_flight's whole-flight run;
- k16_parallel: the bench layout end to end with flight_mode "parallel";
- k16_swarm: the same with the large-swarm settings (SWARM_SETTINGS: parallel mode, one hover
  candidate, groups on 2 workers);
- quality: the 20 random layouts of the solution-quality table (replication/bench_quality.py),
  default against flight_mode "segments" and "parallel", S-bar per layout;
- candidates: those layouts and the K = 16 bench layout with hover_candidates = 3 (the default)
  against 1, and which candidate won;
- detours: the same layouts with the large-swarm settings, detour_rounds default against 0;
- k32_groups: the K = 32 flight phase in the parallel mode with 32, 8 and 4 groups;
- group_steps: the K = 16 and K = 32 flight phases in the parallel mode by group step (surrogate
  with accurate or fast solves, linearised; model §6c);
- group_step_quality: the quality layouts and the K = 16 bench layout with the large-swarm
  settings, parallel_group_step "surrogate" against "linearised".
"""

from __future__ import annotations

import json
import resource
import sys
import time
from datetime import date

import numpy as np

from replication import blocks
from replication.bench import OUT, random_scenario
from replication.common import REPO
from tpc.algorithms.jacobi import jacobi_sca, uav_groups
from tpc.algorithms.sca import rate_sca
from tpc.algorithms.segments import segment_sca
from tpc.model.observe import Observer
from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.slots import fewest_slots, leg_block
from tpc.schemes.pipeline import solve
from tpc.io.result_folder import versions
from tpc.core.durable import jsonable, write_text_atomic
from tpc.model.settings import PRESETS, Settings

FILE = JSON = OUT / "issue16.json"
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
    n_groups = len(uav_groups(block.scenario, st.uav_groups))
    solves = [1 if mode == "whole" else (n_groups if mode == "parallel" else r.pairs_total // P)
              for r in recs]  # subproblems per iteration
    out["subproblems_per_iter"] = float(np.median(solves))
    out["ipm_iterations_per_subproblem"] = float(np.sum([r.solver_iterations or 0 for r in recs]) / max(1, sum(solves)))
    if mode == "segments":
        out["kept_pairs_fraction"] = float(np.mean([r.kept_pairs / max(1, r.pairs_total) for r in recs]))
    return out


def _fit(rows: list[dict], key: str) -> float:
    x = np.log([r["flight_slots"] for r in rows])
    y = np.log([r[key] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


#: (K, modes) of the slot-scaling grid.
SLOTS_GRID = ((8, ("whole", "segments")),)
#: Target flight slots of the grid. It starts at 100: at ~50 flight slots a 20-slot segmentation
#: with its half-segment shifts leaves segments of 15 and 5 slots (mean segment length, in the
#: table), cheaper per slot than full ones, so the smallest point measured the granularity of the
#: cut rather than the growth with slots (2026-12-15; the earlier grid was 50, 100, 200, 400).
SLOTS_TARGETS = (100, 200, 400, 800)
#: Iterations per point; the median is over iterations 2.. (one layout per point).
SLOTS_ITERS = 6


def slots() -> dict:
    st = Settings()
    rows = []
    for K, modes in SLOTS_GRID:
        for target in SLOTS_TARGETS:
            sc = random_scenario(K, 2 * target + 41, 7, side_m=9.7 * target * 0.9)
            block, q0, p0 = _flight(sc, st)
            row = {"K": K, "target_slots": target, "flight_slots": block.M}
            for mode in modes:  # every segment solved every sweep: the cost of a full sweep
                row[mode] = _per_iteration(block, q0, p0, st.replace(segment_skip_quiet=False), mode,
                                           iters=SLOTS_ITERS)
                print(f"  slots K={K} M={block.M} {mode}: {row[mode]}", flush=True)
            rows.append(row)
    out = {"rows": rows, "exponents": {}, "iters": SLOTS_ITERS}
    for K, modes in SLOTS_GRID:
        sub = [r for r in rows if r["K"] == K]
        for mode in modes:
            flat = [{"flight_slots": r["flight_slots"], "t": r[mode]["wall_per_iter_s"]} for r in sub]
            out["exponents"][f"K={K} {mode}"] = _fit(flat, "t")
    return out


def _peak_rss_mib() -> float:
    """The largest resident set of this process or of any finished child (the hover-candidate
    workers), MiB. This process's own is VmHWM, not ru_maxrss: ru_maxrss survives exec, so a solve
    process started from a large benchmark process reported the parent's peak (k16_parallel read
    737 MiB that way, 134 MiB from a fresh process, 2026-12-15)."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        with open("/proc/self/status") as f:
            own = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    except (OSError, StopIteration, ValueError):
        pass
    return max(own, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0


def _end_to_end(sc, st: Settings) -> dict:
    """One end-to-end solve in a fresh (spawned) process, so that its peak RSS is its own: the
    operating system keeps a finished child's peak in RUSAGE_CHILDREN for good, and sections run
    one after another in this process would otherwise report each other's peaks."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as ex:
        return ex.submit(_end_to_end_here, sc, st).result()


def _end_to_end_here(sc, st: Settings) -> dict:
    t0 = time.perf_counter()
    sol = solve(sc, st)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "sbar": sol.average_sum_rate_bps_hz, "m": sol.m, "feasible": bool(sol.check.ok),
            "stage_wall_s": {k: v.wall_time_s for k, v in sol.stages.items()},
            "flight_iterations": [lp.iterations for lp in sol.stages["flight_sca"].loops],
            "peak_rss_mib": _peak_rss_mib(),
            "settings": {k: v for k, v in st.to_dict().items() if Settings().to_dict()[k] != v}}


def k16_layout():
    return random_scenario(16, 401, 3, side_m=1200.0)


#: The K = 16 rows' hover candidates: 3, the default below K = 16 (at K >= 16 the default is 1
#: since issue 26, tpc.model.settings.hover_candidates_for), so that these rows measure what they did.
K16_CANDIDATES = 3


def k16_whole() -> dict:
    return _end_to_end(k16_layout(), Settings(flight_mode="whole", hover_candidates=K16_CANDIDATES))


def k16_segments() -> dict:
    return _end_to_end(k16_layout(), Settings(flight_mode="segments", hover_candidates=K16_CANDIDATES))


#: Wall-clock budget of the K = 32 and K = 64 runs (s): past it a run is stopped and recorded as such.
K32_BUDGET_S = 2400.0
K64_BUDGET_S = 2700.0
#: The large-swarm settings (README, "Performance"; the preset ``swarm``, tpc.model.settings.PRESETS): the
#: parallel mode with one hover candidate, its groups on 2 worker processes. On the candidates table
#: one candidate cost at most 0.11% of S-bar; 3 candidates on 2 cores run their groups one after the other.
SWARM_SETTINGS = PRESETS["swarm"]


def k32_run() -> dict:
    """K = 32 end to end with the large-swarm settings (the parallel mode: the cheapest step at this K, speed-up table)."""
    return _end_to_end(random_scenario(32, 401, 3, side_m=1200.0), Settings(**SWARM_SETTINGS))


def k64_run() -> dict:
    """K = 64, N = 201 end to end with the large-swarm settings. The BS square is half the K = 32 one
    (600 m), as the horizon is half: the flights must fit in ceil(N / 2) slots."""
    return _end_to_end(random_scenario(64, 201, 3, side_m=600.0), Settings(**SWARM_SETTINGS))


def _budgeted(run: str, budget_s: float, settings: dict) -> dict:
    """``run`` (a function of this module) in a child process in its own session, stopped after
    ``budget_s``; then only that is recorded (``timed_out_s``, with the run's non-default ``settings``)."""
    import os
    import signal
    import subprocess

    cmd = [sys.executable, "-c", "import json, replication.bench_scale as b; "
           f"print(json.dumps(b.jsonable(b.{run}())))"]
    # its own session, so that a stop also reaches the hover-candidate workers it starts
    child = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, _ = child.communicate(timeout=budget_s)
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
        return {"timed_out_s": budget_s, "settings": settings}
    if child.returncode != 0:
        raise RuntimeError(f"bench_scale {run}: the run failed (exit {child.returncode})")
    return json.loads(out.strip().splitlines()[-1])


def k32() -> dict:
    """:func:`k32_run` within ``K32_BUDGET_S``."""
    return _budgeted("k32_run", K32_BUDGET_S, SWARM_SETTINGS)


def k64() -> dict:
    """:func:`k64_run` within ``K64_BUDGET_S``."""
    return _budgeted("k64_run", K64_BUDGET_S, SWARM_SETTINGS)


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
        runs[name] = _flight_run(fn, block, q0, p0, s, name, **extra)
        print(f"  k16_flight {name}: {runs[name]['wall_s']:.0f} s, {runs[name]['objective']:.4f}", flush=True)
    return {"flight_slots": block.M, "runs": runs}


def _flight_run(fn, block, q0, p0, st: Settings, name: str, **extra) -> dict:
    """One flight loop from (q0, p0) to convergence (sca_tol), power pass in every step: wall,
    final objective, iterations, and the objective and elapsed time after every iteration."""
    rows = []
    t0 = time.perf_counter()

    class Progress(Observer):
        def iteration(self, stage, r, q, p):
            rows.append({"it": r.iteration, "f": r.true_objective, "wall": r.wall_time_s,
                         "t": time.perf_counter() - t0})

    fn(block, q0, p0, st, stage=name, tol=st.sca_tol, max_iter=st.sca_max_iter, observer=Progress(),
       power_pass=True, **extra)
    total_s = time.perf_counter() - t0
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
    """As k16_flight, the parallel mode on 2 worker processes: one UAV per group, 2 groups, and one
    UAV per group with whole-flight steps once an iteration gains at most 1e-2 (parallel_switch);
    and the whole-flight SCA again in the same run, for the walls side by side."""
    sc, st = k16_layout(), Settings(flight_mode="parallel", parallel_workers=2)
    block, q0, p0 = _flight(sc, st)
    runs = {"whole (same run)": _flight_run(rate_sca, block, q0, p0, st.replace(flight_mode="whole"), "whole",
                                            polish=True)}
    for name, groups, switch in (("parallel, 16 groups", 0, 0.0), ("parallel, 2 groups", 2, 0.0),
                                 ("parallel, 16 groups, parallel_switch 1e-2", 0, 1e-2)):
        runs[name] = _flight_run(jacobi_sca, block, q0, p0, st.replace(uav_groups=groups, parallel_switch=switch), name)
        print(f"  k16_flight_parallel {name}: {runs[name]['wall_s']:.0f} s, {runs[name]['objective']:.4f}", flush=True)
    return {"flight_slots": block.M, "runs": runs}


#: Group counts of the k32_groups section (0: one UAV per group).
K32_GROUPS = (0, 8, 4)


def k32_groups() -> dict:
    """The K = 32 layout's flight phase (as k16_flight: hover point fixed, power pass in every
    step, same start, to convergence) in the parallel mode on 2 worker processes, one UAV per
    group against fewer, larger groups (K32_GROUPS)."""
    sc = random_scenario(32, 401, 3, side_m=1200.0)
    st = Settings(flight_mode="parallel", parallel_workers=2)
    block, q0, p0 = _flight(sc, st)
    runs = {}
    for groups in K32_GROUPS:
        name = f"{len(uav_groups(sc, groups))} groups"
        runs[name] = _flight_run(jacobi_sca, block, q0, p0, st.replace(uav_groups=groups), name)
        print(f"  k32_groups {name}: {runs[name]['wall_s']:.0f} s, {runs[name]['objective']:.4f}", flush=True)
    return {"flight_slots": block.M, "runs": runs}


#: The group-step variants of the group_steps section: (name, parallel_group_step, parallel_fast_solve).
GROUP_STEP_RUNS = (("surrogate, accurate solves", "surrogate", False), ("surrogate", "surrogate", True),
                   ("linearised", "linearised", True))


def group_steps() -> dict:
    """The flight phase (as k16_flight) of the K = 16 bench layout and the K = 32 layout in the
    parallel mode on 2 worker processes, one UAV per group, by group step (model §6c): the
    surrogate step with Clarabel's default attempt first (parallel_fast_solve = false) and with
    the fast attempt first, and the linearised step (K = 32: the last two)."""
    out = {}
    for K, sc in ((16, k16_layout()), (32, random_scenario(32, 401, 3, side_m=1200.0))):
        st = Settings(flight_mode="parallel", parallel_workers=2)
        block, q0, p0 = _flight(sc, st)
        runs = {}
        for name, kind, fast in GROUP_STEP_RUNS[(1 if K == 32 else 0):]:
            runs[name] = _flight_run(jacobi_sca, block, q0, p0, st.replace(parallel_group_step=kind,
                                                                             parallel_fast_solve=fast), name)
            print(f"  group_steps K={K} {name}: {runs[name]['wall_s']:.0f} s, {runs[name]['objective']:.4f}", flush=True)
        out[str(K)] = {"flight_slots": block.M, "runs": runs}
    return out


def group_step_quality() -> dict:
    """What the linearised group step costs in S-bar: the large-swarm settings with
    parallel_group_step = "surrogate" against "linearised", on the 20 quality layouts and the
    K = 16 bench layout."""
    return _paired(Settings(**SWARM_SETTINGS, parallel_group_step="surrogate"),
                   Settings(**SWARM_SETTINGS, parallel_group_step="linearised"),
                   ("surrogate", "linearised"), _flight_loops, "group_step_quality")


def k16_parallel() -> dict:
    return _end_to_end(k16_layout(), Settings(flight_mode="parallel", hover_candidates=K16_CANDIDATES))


def k16_swarm() -> dict:
    return _end_to_end(k16_layout(), Settings(**SWARM_SETTINGS))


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


def _candidate_rows(sol) -> list[dict]:
    info = sol.stages["candidates"].info
    return [{"candidate": r.candidate, "hover_sum_rate": r.hover_sum_rate_bps_hz, "sbar": r.sbar_bps_hz,
             "chosen": r.candidate == info.chosen} for r in info.table]


def _paired(base: Settings, variant: Settings, keys: tuple[str, str], extra, tag: str) -> dict:
    """The 20 quality layouts and the K = 16 bench layout, each solved with ``base`` and with
    ``variant`` (under ``keys``): S-bar, wall, the checker's verdict and ``extra(sol)``."""
    from replication.bench_quality import LAYOUT_SLOTS, LAYOUTS

    rows = []
    for K, seed in list(LAYOUTS) + [(16, None)]:
        sc = k16_layout() if seed is None else random_scenario(K, LAYOUT_SLOTS, seed)
        row = {"K": K, "seed": seed, "name": sc.name}
        for name, st in zip(keys, (base, variant)):
            t0 = time.perf_counter()
            sol = solve(sc, st)
            row[name] = {"sbar": sol.average_sum_rate_bps_hz, "wall_s": time.perf_counter() - t0,
                         "feasible": bool(sol.check.ok), **extra(sol)}
        print(f"  {tag} {sc.name}: " + ", ".join(f"{k}: {row[k]['sbar']:.4f} ({row[k]['wall_s']:.0f} s)" for k in keys),
              flush=True)
        rows.append(row)
    return {"rows": rows}


def candidates() -> dict:
    """What the hover candidates are worth: hover_candidates = 3 (the default below K = 16) against
    hover_candidates = 1, and the 3-candidate run's candidate table (which candidate won)."""
    return _paired(Settings(hover_candidates=3), Settings(hover_candidates=1), ("3", "1"),
                   lambda sol: {"table": _candidate_rows(sol)}, "candidates")


def _flight_loops(sol) -> dict:
    return {"flight_iterations": [lp.iterations for lp in sol.stages["flight_sca"].loops]}


def detours() -> dict:
    """What the silent-link detour rounds are worth under the large-swarm settings: default
    detour_rounds against 0, and the flight loops each run took (a loop per detour restart)."""
    return _paired(Settings(**SWARM_SETTINGS), Settings(**SWARM_SETTINGS, detour_rounds=0), ("on", "off"),
                   _flight_loops, "detours")


def _paired_summary(c: dict, base: str, variant: str) -> dict:
    """The S-bar and wall of ``variant`` against ``base`` over the rows."""
    rows = c["rows"]
    d = [_pct(r[variant]["sbar"], r[base]["sbar"]) for r in rows]
    return {"n": len(rows), "median": float(np.median(d)), "min": float(np.min(d)), "max": float(np.max(d)),
            "below": int(sum(x < -0.5 for x in d)),
            "wall_ratio_total": float(sum(r[variant]["wall_s"] for r in rows) / sum(r[base]["wall_s"] for r in rows)),
            "feasible": int(sum(r[variant]["feasible"] and r[base]["feasible"] for r in rows))}


def _candidates_summary(c: dict) -> dict:
    """:func:`_paired_summary` of one candidate against three, and how often the first won."""
    won = [next(t["candidate"] for t in r["3"]["table"] if t["chosen"]) for r in c["rows"]]
    return {**_paired_summary(c, "3", "1"), "first_won": int(sum(w == 1 for w in won))}


SECTIONS = {"slots": slots, "k16_flight": k16_flight, "k16_whole": k16_whole, "k16_segments": k16_segments,
            "k32": k32, "k64": k64, "speedup": speedup, "k16_flight_parallel": k16_flight_parallel,
            "k16_parallel": k16_parallel, "quality": quality,
            "candidates": candidates, "k16_swarm": k16_swarm, "detours": detours,
            "k32_groups": k32_groups, "group_steps": group_steps, "group_step_quality": group_step_quality}


def _pct(a: float, b: float) -> float:
    return (a / b - 1.0) * 100.0


def _quality_summary(q: dict) -> dict:
    """Per mode: the median, worst and best relative S-bar difference against "whole" (%), and
    the count of layouts where every mode's answer passed the checker."""
    out = {}
    for mode in QUALITY_MODES[1:]:
        ps = _paired_summary(q, "whole", mode)
        w = [r[mode]["wall_s"] / r["whole"]["wall_s"] for r in q["rows"]]
        out[mode] = {k: ps[k] for k in ("median", "min", "max", "wall_ratio_total", "below")}
        out[mode]["wall_ratio_median"] = float(np.median(w))
    out["feasible"] = int(sum(all(r[m]["feasible"] for m in QUALITY_MODES) for r in q["rows"]))
    return out


def render_block(data: dict) -> list[str]:
    """The "Issue 16: scale" section (between the BEGIN/END markers)."""
    L = [BEGIN, "## Issue 16: scale", ""]
    L.append("Generated by `python -m replication.bench_scale` from results/bench/issue16.json "
             f"(measured {data.get('date', '?')}, 2 cores shared with other jobs). Default settings "
             "unless stated; `segments` = the segment-by-segment flight SCA (model §6b) with "
             "segment_slots = 20 and pair pruning; `parallel` = the Jacobi step across UAVs (model §6c), "
             "one UAV per group.")
    kw, ks, kp, k32_ = data.get("k16_whole"), data.get("k16_segments"), data.get("k16_parallel"), data.get("k32")
    kx = data.get("k16_swarm")
    L += ["", "| target | measured | met | distance and reason where not met |", "|---|---|---|---|"]
    if kw and (ks or kp or kx):
        parts, reasons, met = [], [], False
        for name, r in (("segments", ks), ("parallel", kp), ("large-swarm settings", kx)):
            if not r:
                continue
            d = _pct(r["sbar"], kw["sbar"])
            ok = r["wall_s"] <= 60.0 and d >= -0.5
            met = met or ok
            parts.append(f"{name}: {r['wall_s']:.0f} s, S-bar {r['sbar']:.4f} ({d:+.2f}%)")
            if not ok:
                reasons.append(f"{name}: {_k16_reason(r, kw, d, name)}")
        L.append(f"| K=16, N=401 end to end <= 60 s, S-bar within 0.5% of the whole-flight SCA or higher | "
                 f"whole-flight: {kw['wall_s']:.0f} s, S-bar {kw['sbar']:.4f}; " + "; ".join(parts)
                 + f" | {'yes' if met else 'no'} | " + ("" if met else "; ".join(reasons)) + " |")
    sl, sp = data.get("slots"), data.get("speedup")
    if sl:
        e = sl["exponents"]
        seg = max(v for k, v in e.items() if "segments" in k)
        L.append(f"| time per flight iteration ~ slots^b, b <= 1.05 with segments (4 slot counts) | "
                 + ", ".join(f"{k}: {v:.2f}" for k, v in e.items()) + f" | {'yes' if seg <= 1.05 else 'no'} | "
                 + ("" if seg <= 1.05 else _slots_reason(sl, seg)) + " |")
    L.append(_big_row("K=32, N=401 end to end <= 120 s, <= 4 GiB", k32_, 120.0, 4096.0, "k32"))
    k64_ = data.get("k64")
    if k64_:
        L.append(_big_row("K=64, N=201 checked result <= 15 min, <= 8 GiB", k64_, 900.0, 8192.0, "k64"))
    else:
        k64 = ""
        if sp:
            big = max(sp["rows"], key=lambda r: r["K"])
            if "parallel/2" in big:
                k64 = (f"; at K = {big['K']} one parallel iteration on 2 workers took "
                       f"{big['parallel/2']['wall_per_iter_s']:.0f} s and one whole-flight step "
                       f"{big['whole']['wall_per_iter_s']:.0f} s (speed-up table)")
        L.append("| K=64, N=201 checked result <= 15 min, <= 8 GiB | not measured | no | not run in the time "
                 "available (`python -m replication.bench_scale k64`)" + k64 + " |")
    q = data.get("quality")
    if q:
        qs = _quality_summary(q)
        met = all(qs[m]["median"] >= -0.5 for m in QUALITY_MODES[1:])
        L.append("| 20-layout quality table: segment and parallel modes within 0.5% median S-bar of the default | "
                 + "; ".join(f"{m}: median {qs[m]['median']:+.2f}% (range {qs[m]['min']:+.2f}% to "
                             f"{qs[m]['max']:+.2f}%)" for m in QUALITY_MODES[1:])
                 + f"; all answers checked feasible on {qs['feasible']} of {len(q['rows'])} | {'yes' if met else 'no'} | "
                 + ("" if met else "; ".join(f"{m}: {-0.5 - qs[m]['median']:.2f} points below the bound"
                                             for m in QUALITY_MODES[1:] if qs[m]["median"] < -0.5)) + " |")
    else:
        L.append("| 20-layout quality table: segment and parallel modes within 0.5% median S-bar | not measured | "
                 "no | not run in the time available (`python -m replication.bench_scale quality`) |")
    if sp:
        ks_ = [r["K"] for r in sp["rows"]]
        missing = [k for k in (8, 16, 32) if k not in ks_ or "parallel/2" not in sp["rows"][ks_.index(k)]]
        L.append(f"| speed-up table: centralised vs parallel on 1 and 2 workers, K in {{8, 16, 32}} | K = "
                 f"{', '.join(map(str, ks_))} (below) | {'no' if missing else 'yes'} | "
                 + (f"K = {', '.join(map(str, missing))} not run in the time available" if missing else "") + " |")
    if sp:
        has_par = all("parallel/2" in r for r in sp["rows"])
        L += ["", "### One flight step: centralised against the red-black segment schedule and the parallel mode", "",
              "Wall time per flight iteration (whole: one SCA step over all flight slots; red-black: one "
              "sweep, even segments then odd ones; parallel: one Jacobi step, one UAV per group; on 1 or 2 "
              "worker processes; median from the 2nd iteration).", ""]
        head = "| K | flight slots | whole (s) | red-black, 1 worker (s) | red-black, 2 workers (s) |"
        sep = "|---|---|---|---|---|"
        if has_par:
            head += " parallel, 1 worker (s) | parallel, 2 workers (s) | parallel: 2 vs 1 workers | whole / parallel 2 |"
            sep += "---|---|---|---|"
        else:
            head += " 2 vs 1 workers | whole / red-black 2 |"
            sep += "---|---|"
        L += [head, sep]
        for r in sp["rows"]:
            w, r1, r2 = (r["whole"]["wall_per_iter_s"], r["red-black/1"]["wall_per_iter_s"],
                         r["red-black/2"]["wall_per_iter_s"])
            line = f"| {r['K']} | {r['flight_slots']} | {w:.2f} | {r1:.2f} | {r2:.2f} |"
            if has_par:
                p1, p2 = r["parallel/1"]["wall_per_iter_s"], r["parallel/2"]["wall_per_iter_s"]
                line += f" {p1:.2f} | {p2:.2f} | {p1 / p2:.2f}x | {w / p2:.2f}x |"
            else:
                line += f" {r1 / r2:.2f}x | {w / r2:.2f}x |"
            L.append(line)
    kf, kfp = data.get("k16_flight"), data.get("k16_flight_parallel")
    if kf:
        runs = dict(kf["runs"], **(kfp["runs"] if kfp else {}))
        L += ["", f"### K = 16 bench layout, flight phase only ({kf['flight_slots']} slots, the pipeline's flight "
              "block with the hover point fixed, power pass in every step), same start, to convergence", "",
              "Parallel runs on 2 worker processes. The segment rows and the first whole row are one run "
              "(k16_flight), the parallel rows another (k16_flight_parallel); walls compare within a run "
              "(last column: the run's whole-flight wall over the row's).", "",
              "| method | wall (s) | iterations / sweeps | final objective (block sum) | vs whole | whole wall / wall (same run) |",
              "|---|---|---|---|---|---|"]
        base = runs["whole"]["objective"]
        same = (kfp or {}).get("runs", {}).get("whole (same run)")
        for name, r in runs.items():
            ref = same if (kfp and name in kfp["runs"]) else kf["runs"]["whole"]
            ratio = f"{ref['wall_s'] / r['wall_s']:.2f}x" if ref else ""
            L.append(f"| {name} | {r['wall_s']:.0f} | {r['iterations']} | {r['objective']:.4f} | "
                     f"{_pct(r['objective'], base):+.2f}% | {ratio} |")
    kg = data.get("k32_groups")
    if kg:
        L += ["", f"### K = 32 layout, flight phase only ({kg['flight_slots']} slots, as above), by group count", "",
              "The parallel mode on 2 worker processes, one run.", "",
              "| groups | wall (s) | iterations | final objective (block sum) | vs one UAV per group | wall vs one UAV per group |",
              "|---|---|---|---|---|---|"]
        first = next(iter(kg["runs"].values()))
        for name, r in kg["runs"].items():
            L.append(f"| {name} | {r['wall_s']:.0f} | {r['iterations']} | {r['objective']:.4f} | "
                     f"{_pct(r['objective'], first['objective']):+.2f}% | {r['wall_s'] / first['wall_s']:.2f}x |")
    gs = data.get("group_steps")
    if gs:
        L += ["", "### Flight phase only, by group step (model §6c)", "",
              "As the flight-phase table above (hover point fixed, power pass in every step, same start, to "
              "convergence), the parallel mode on 2 worker processes, one UAV per group; one run per layout. "
              "`accurate solves`: every group step solved by Clarabel's default attempt first "
              "(parallel_fast_solve = false); the others try the fast attempt first (no iterative refinement, "
              "tolerance 1e-5, step fraction 0.95).", "",
              "| K | flight slots | group step | wall (s) | iterations | final objective (block sum) | vs surrogate | wall vs surrogate |",
              "|---|---|---|---|---|---|---|---|"]
        for K, g in gs.items():
            ref = g["runs"]["surrogate"]
            for name, r in g["runs"].items():
                L.append(f"| {K} | {g['flight_slots']} | {name} | {r['wall_s']:.0f} | {r['iterations']} | "
                         f"{r['objective']:.4f} | {_pct(r['objective'], ref['objective']):+.2f}% | "
                         f"{r['wall_s'] / ref['wall_s']:.2f}x |")
    gq = data.get("group_step_quality")
    if gq:
        gqs = _paired_summary(gq, "surrogate", "linearised")
        L += ["", "### What the linearised group step costs in S-bar", "",
              "The large-swarm settings (" + ", ".join(f"{k} = {v}" for k, v in SWARM_SETTINGS.items())
              + ") with parallel_group_step = \"surrogate\" against \"linearised\"; the 20 layouts above and "
              "the K = 16 bench layout.", "",
              "| K | seed | S-bar, surrogate | S-bar, linearised | vs surrogate | wall surrogate / linearised (s) |",
              "|---|---|---|---|---|---|"]
        for r in gq["rows"]:
            L.append(f"| {r['K']} | {r['seed'] if r['seed'] is not None else 'bench'} | {r['surrogate']['sbar']:.4f} | "
                     f"{r['linearised']['sbar']:.4f} | {_pct(r['linearised']['sbar'], r['surrogate']['sbar']):+.2f}% | "
                     f"{r['surrogate']['wall_s']:.1f} / {r['linearised']['wall_s']:.1f} |")
        L += ["", f"Linearised: median {gqs['median']:+.2f}% in S-bar (worst {gqs['min']:+.2f}%, best "
              f"{gqs['max']:+.2f}%, {gqs['below']} of {gqs['n']} more than 0.5% below), total wall "
              f"{gqs['wall_ratio_total']:.2f}x; both checked feasible on {gqs['feasible']} of {gqs['n']}."]
    if sl:
        L += ["", "### Time per flight iteration against flight slots", "",
              "Every segment solved in every sweep (segment_skip_quiet = false); one layout per slot count "
              "(the bench's generator, the BS square growing with the slot count); the median over "
              f"iterations 2..{sl.get('iters', 3)} of one run per point.", "",
              "| K | flight slots | whole (s/iter) | whole: IPM its | segments (s/sweep) | segments per sweep | "
              "mean segment length (slots) | segments: IPM its per segment | pairs kept (segments) |",
              "|---|---|---|---|---|---|---|---|---|"]
        for r in sl["rows"]:
            w = r.get("whole", {})
            s = r["segments"]
            wt = f"{w['wall_per_iter_s']:.3f}" if w else ""
            wi = f"{w.get('ipm_iterations_per_subproblem', float('nan')):.0f}" if w else ""
            L.append(f"| {r['K']} | {r['flight_slots']} | {wt} | {wi} | {s['wall_per_iter_s']:.3f} | "
                     f"{s.get('subproblems_per_iter', float('nan')):.1f} | "
                     f"{r['flight_slots'] / s['subproblems_per_iter']:.1f} | "
                     f"{s.get('ipm_iterations_per_subproblem', float('nan')):.0f} | {100 * s['kept_pairs_fraction']:.0f}% |")
        L += ["", "Fitted exponents b (time ~ slots^b): " + ", ".join(f"{k} {v:.2f}" for k, v in sl["exponents"].items()) + "."]
    e2e = [(n, r) for n, r in (("whole", kw), ("segments (red-black, 20 slots)", ks), ("parallel", kp),
                               ("large-swarm settings", kx),
                               (f"K=32 {(k32_ or {}).get('settings', {}).get('flight_mode', '')}", k32_),
                               (f"K=64 {(k64_ or {}).get('settings', {}).get('flight_mode', '')}", k64_))
           if r and "wall_s" in r]
    if e2e:
        L += ["", "### End to end, stage by stage (s): K = 16, N = 401 bench layout (and K = 32 and 64 where run)", "",
              "| mode | wall | hover | fewest slots | candidates (parallel) | chosen: flight SCA | chosen: refine | S-bar | peak RSS (MiB) |",
              "|---|---|---|---|---|---|---|---|---|"]
        for name, r in e2e:
            s = r["stage_wall_s"]
            L.append(f"| {name} | {r['wall_s']:.0f} | {s.get('hover', 0):.0f} | {s.get('fewest_slots', 0):.0f} | "
                     f"{s.get('candidates', 0):.0f} | {s.get('flight_sca', 0):.0f} | {s.get('refine', 0):.0f} | "
                     f"{r['sbar']:.4f} | {r['peak_rss_mib']:.0f} |")
    if q:
        qs = _quality_summary(q)
        L += ["", "### The 20 layouts of the solution-quality table, by flight mode", "",
              "Scheme joint with default settings but flight_mode; S-bar (bit/s/Hz) and the difference against "
              "`whole` (the default).", "",
              "| K | seed | whole | segments | vs whole | parallel | vs whole | wall whole / segments / parallel (s) |",
              "|---|---|---|---|---|---|---|---|"]
        for r in q["rows"]:
            L.append(f"| {r['K']} | {r['seed']} | {r['whole']['sbar']:.4f} | {r['segments']['sbar']:.4f} | "
                     f"{_pct(r['segments']['sbar'], r['whole']['sbar']):+.2f}% | {r['parallel']['sbar']:.4f} | "
                     f"{_pct(r['parallel']['sbar'], r['whole']['sbar']):+.2f}% | {r['whole']['wall_s']:.1f} / "
                     f"{r['segments']['wall_s']:.1f} / {r['parallel']['wall_s']:.1f} |")
        L += ["", "Medians: " + "; ".join(
            f"{m} {qs[m]['median']:+.2f}% in S-bar ({qs[m]['below']} of {len(q['rows'])} layouts more than 0.5% below), "
            f"total wall {qs[m]['wall_ratio_total']:.2f}x the default's" for m in QUALITY_MODES[1:]) + "."]
    cd = data.get("candidates")
    if cd:
        cs = _candidates_summary(cd)
        L += ["", "### What the hover candidates are worth", "",
              "Scheme joint, default settings (hover_candidates = 3, the candidates in parallel worker "
              "processes) against hover_candidates = 1; the 20 layouts above and the K = 16 bench layout.", "",
              "| K | seed | candidate chosen of 3 | S-bar, 3 candidates | S-bar, 1 candidate | vs 3 | wall 3 / 1 (s) |",
              "|---|---|---|---|---|---|---|"]
        for r in cd["rows"]:
            won = next(t["candidate"] for t in r["3"]["table"] if t["chosen"])
            L.append(f"| {r['K']} | {r['seed'] if r['seed'] is not None else 'bench'} | {won} of {len(r['3']['table'])} | "
                     f"{r['3']['sbar']:.4f} | {r['1']['sbar']:.4f} | {_pct(r['1']['sbar'], r['3']['sbar']):+.2f}% | "
                     f"{r['3']['wall_s']:.1f} / {r['1']['wall_s']:.1f} |")
        L += ["", f"The first candidate won on {cs['first_won']} of {cs['n']} layouts; one candidate: median "
              f"{cs['median']:+.2f}% in S-bar (worst {cs['min']:+.2f}%, {cs['below']} of {cs['n']} more than 0.5% "
              f"below), total wall {cs['wall_ratio_total']:.2f}x the default's; both checked feasible on "
              f"{cs['feasible']} of {cs['n']}."]
    dt = data.get("detours")
    if dt:
        ds = _paired_summary(dt, "on", "off")
        L += ["", "### What the silent-link detour rounds are worth", "",
              "The large-swarm settings (" + ", ".join(f"{k} = {v}" for k, v in SWARM_SETTINGS.items())
              + f") with detour_rounds = {Settings().detour_rounds} (the default) against 0; a flight loop per "
              "detour restart.", "",
              "| K | seed | S-bar, detours | S-bar, none | vs detours | flight loops (iterations) | wall detours / none (s) |",
              "|---|---|---|---|---|---|---|"]
        for r in dt["rows"]:
            L.append(f"| {r['K']} | {r['seed'] if r['seed'] is not None else 'bench'} | {r['on']['sbar']:.4f} | "
                     f"{r['off']['sbar']:.4f} | {_pct(r['off']['sbar'], r['on']['sbar']):+.2f}% | "
                     f"{', '.join(str(i) for i in r['on']['flight_iterations'])} | "
                     f"{r['on']['wall_s']:.1f} / {r['off']['wall_s']:.1f} |")
        L += ["", f"Without detours: median {ds['median']:+.2f}% in S-bar (worst {ds['min']:+.2f}%, best "
              f"{ds['max']:+.2f}%, {ds['below']} of {ds['n']} more than 0.5% below), total wall "
              f"{ds['wall_ratio_total']:.2f}x; both checked feasible on {ds['feasible']} of {ds['n']}."]
    for key in ("k16_whole", "k16_segments", "k16_flight"):
        if data.get(key, {}).get("note"):
            L += ["", f"Note ({key}): {data[key]['note']}."]
    L += ["", _where(data), END]
    return L


def _where(data: dict) -> str:
    """Where the new modes win and where they do not, and so what the default is, from the numbers above."""
    kw, ks, kp = data.get("k16_whole"), data.get("k16_segments"), data.get("k16_parallel")
    text = "Where the new modes win and where they do not: "
    for name, r in (("segments", ks), ("parallel", kp)):
        if kw and r:
            text += (f"end to end on the K = 16 bench layout `{name}` took {r['wall_s']:.0f} s against "
                     f"{kw['wall_s']:.0f} s for the whole-flight default and ended {_pct(r['sbar'], kw['sbar']):+.2f}% "
                     "in S-bar; ")
    q = data.get("quality")
    if q:
        qs = _quality_summary(q)
        text += ("on the 20 small layouts (K <= 8) " + ", ".join(
            f"`{m}` took {qs[m]['wall_ratio_total']:.2f}x the default's total wall at a median {qs[m]['median']:+.2f}% "
            "in S-bar" for m in QUALITY_MODES[1:]) + "; ")
    wins = [name for name, r in (("segments", ks), ("parallel", kp))
            if kw and r and r["wall_s"] < kw["wall_s"] and _pct(r["sbar"], kw["sbar"]) >= -0.5]
    st = Settings()
    if st.flight_mode == "auto":
        default = (f"the default is `flight_mode = \"auto\"`: the parallel mode from K >= {st.parallel_min_k} "
                   f"(`parallel_min_k`), the whole-flight SCA below it (seed-k4 and the 20 small layouts unchanged)")
    else:
        default = f"the default is `flight_mode = \"{st.flight_mode}\"` for every K"
    if wins:
        text += (f"{' and '.join(f'`{w}`' for w in wins)} was faster end to end at K = 16 and within 0.5% in S-bar; "
                 f"{default}. ")
        if q and st.flight_mode == "auto" and st.parallel_min_k > max(r["K"] for r in q["rows"]):
            qs = _quality_summary(q)
            text += (f"Below K = {st.parallel_min_k} the whole-flight SCA stays, so that seed-k4 and the replication "
                     f"do not move, although on the small layouts `parallel` also took {qs['parallel']['wall_ratio_total']:.2f}x "
                     f"the wall at a median {qs['parallel']['median']:+.2f}% (worst {qs['parallel']['min']:+.2f}%). ")
    else:
        text += f"neither mode was both faster end to end at K = 16 and within 0.5% in S-bar; {default}. "
    text += ("Block coordinate ascent over segments needs several times more sweeps than the whole-flight SCA "
             "needs steps and stops lower (model §6b); the Jacobi step is cheaper per iteration (its one-UAV "
             "programs cost less in total than the whole step, speed-up table) but needs more iterations "
             "(flight-phase table), and inside the joint scheme's hover-candidate workers its groups run one after "
             "the other.")
    cd = data.get("candidates")
    if cd:
        cs = _candidates_summary(cd)
        text += (f" One hover candidate instead of three ended a median {cs['median']:+.2f}% in S-bar (worst "
                 f"{cs['min']:+.2f}%) in {cs['wall_ratio_total']:.2f}x the total wall (candidates table); hence the "
                 "large-swarm settings " + ", ".join(f"`{k} = {v}`" for k, v in SWARM_SETTINGS.items()))
        kx, kw = data.get("k16_swarm"), data.get("k16_whole")
        if kx and kw:
            text += (f", which on the K = 16 bench layout took {kx['wall_s']:.0f} s against {kw['wall_s']:.0f} s "
                     f"and ended {_pct(kx['sbar'], kw['sbar']):+.2f}% in S-bar")
        dt = data.get("detours")
        if dt:
            ds = _paired_summary(dt, "on", "off")
            text += (f"; they keep the silent-link detours, without which {ds['below']} of {ds['n']} layouts ended more "
                     f"than 0.5% lower (worst {ds['min']:+.2f}%) for {ds['wall_ratio_total']:.2f}x the wall (detour table)")
        text += "; hover_candidates and detour_rounds keep their defaults."
    return text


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


def _big_row(target: str, r: dict | None, wall_s: float, rss_mib: float, section: str) -> str:
    """The targets-table row of a budgeted end-to-end run (k32, k64)."""
    if not r:
        return (f"| {target} | not measured | no | not run in the time available "
                f"(`python -m replication.bench_scale {section}`) |")
    mode = ", ".join(f"{k} = {v}" for k, v in r.get("settings", {}).items()) or "default settings"
    if "timed_out_s" in r:
        return (f"| {target} | {mode}: not finished within {r['timed_out_s']:.0f} s (stopped) | no | at least "
                f"{r['timed_out_s'] / wall_s:.0f}x the time |")
    met = r["wall_s"] <= wall_s and r["peak_rss_mib"] <= rss_mib and r["feasible"]
    return (f"| {target} | {mode}: {r['wall_s']:.0f} s, {r['peak_rss_mib']:.0f} MiB peak RSS, m = {r['m']}, "
            f"S-bar {r['sbar']:.4f}, {'checked feasible' if r['feasible'] else 'NOT feasible'} | "
            f"{'yes' if met else 'no'} | " + ("" if met else f"{r['wall_s'] / wall_s:.1f}x the time; " + _stage_text(r))
            + " |")


def _stage_text(r: dict) -> str:
    s = r["stage_wall_s"]
    return "stage walls: " + ", ".join(f"{k} {v:.0f} s" for k, v in s.items())


def _k16_reason(ks: dict, kw: dict, d: float, name: str = "segments") -> str:
    parts = []
    if ks["wall_s"] > 60.0:
        parts.append(f"{ks['wall_s'] - 60.0:.0f} s over; {_stage_text(ks)}")
    if d < -0.5:
        loop = "block coordinate ascent" if name == "segments" else "the Jacobi loop"
        parts.append(f"S-bar {d:+.2f}%: {loop} stops at a different (lower) point")
    return "; ".join(parts)


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
strip, carried_block, write_document = BLOCK.strip, BLOCK.carried, BLOCK.write_document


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
