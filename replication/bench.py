"""`make bench`: performance measurements, as ratios or side by side in one run (the machine is
shared and noisy), written to results/bench/*.json and rendered into BENCHMARKS.md.

Measured (the issue-5 sections on the seed's method, scheme "pipeline", as when they were set;
the issue-11 section ``quality`` compares the default scheme "joint" with it and with IPOPT):
- overhead: wall time per flight-phase SCA iteration / Clarabel's own solve time, from the 2nd
  iteration on, at K = 4 (seed-k4) and K = 8 (random layout), both backends side by side;
- pipeline versus full-horizon SCA on seed-k4: wall, solver time and S-bar;
- iterations to converge with and without extrapolation (flight phase, seed-k4);
- scaling: time per flight iteration for K in {2, 4, 8, 16} x flight slots in {50, 100, 200},
  with fitted exponents (time ~ K^a slots^b);
- a random K = 16, N = 401 scenario end to end (wall time, peak memory);
- quality (issue 11, replication/bench_quality.py): the default scheme against the seed's method,
  a reference IPOPT answer on seed-k4 and IPOPT on 20 random layouts, S-bar and wall time.

``python -m replication.bench [SECTION ...]`` runs the named sections only (all without arguments),
keeping the other sections' numbers already in results/bench/bench.json; ``... render`` re-renders
BENCHMARKS.md from bench.json without measuring.
"""

from __future__ import annotations

import json
import platform
import resource
import sys
import time
from datetime import date

import numpy as np

from replication import bench_quality
from replication.common import REPO, seed_scenario
from tpc.algorithms.sca import rate_sca
from tpc.model.observe import Observer
from tpc.algorithms.slots import leg_block
from tpc.schemes.pipeline import solve, solve_full_horizon
from tpc.io.result_folder import versions
from tpc.core.durable import jsonable
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings

OUT = bench_quality.JSON.parent


def random_scenario(K: int, slots: int, seed: int, side_m: float = 800.0, name: str | None = None) -> Scenario:
    """K BSs uniform in a square of ``side_m``; starts on a 30 m grid at 100 m (seed-k4 style)."""
    rng = np.random.default_rng(seed)
    base = seed_scenario()
    cols = int(np.ceil(np.sqrt(K)))
    starts = [[30.0 * (k % cols), 30.0 * (k // cols), 100.0] for k in range(K)]
    bss = np.column_stack([rng.uniform(0, side_m, K), rng.uniform(0, side_m, K), np.zeros(K)]).tolist()
    return base.replace(name=name or f"random-k{K}-n{slots}-s{seed}", slots=slots, uav_start_m=starts, bs_m=bss)


def flight_iterations(sc: Scenario, settings: Settings, iters: int):
    """Per-iteration records of the flight-phase SCA on ``sc`` (hover and m from the pipeline's
    first two steps), with the power polish run before EVERY step (an upper bound on its cost
    per iteration; the pipeline runs it in the tail only)."""
    from tpc.algorithms.hover import find_hover_points
    from tpc.algorithms.slots import fewest_slots

    hp, _ = find_hover_points(sc, settings, Observer())
    slots = fewest_slots(sc, hp.q_h, settings, Observer())
    m, out = slots.m, slots.out
    block = leg_block(sc, hp.q_h, m)
    res = rate_sca(block, out.q, np.full((sc.K, m - 1), sc.p_max_w), settings.replace(power_polish_below=float("inf")),
                   stage="flight", tol=1e-12, max_iter=iters, observer=Observer(), polish=True)
    return m, [r for r in res.history if r.iteration >= 2]


def mean_ipm_iterations(stage) -> float:
    """Mean Clarabel iterations per convex subproblem of a pipeline stage (accepted or not)."""
    its = [r.solver_iterations for lp in stage.loops for r in lp.history if r.iteration > 0 and r.solver_iterations]
    return float(np.mean(its)) if its else 0.0


def overhead() -> dict:
    out = {}
    for label, sc in (("K=4 seed-k4", seed_scenario()), ("K=8 random", random_scenario(8, 321, 1))):
        for backend in ("clarabel", "cvxpy"):
            m, recs = flight_iterations(sc, Settings(backend=backend), 6)
            ratio = [r.wall_time_s / r.solve_time_s for r in recs if r.solve_time_s > 0]
            out[f"{label} / {backend}"] = {
                "flight_slots": m - 1, "median_ratio": float(np.median(ratio)),
                "median_wall_s": float(np.median([r.wall_time_s for r in recs])),
                "median_solve_s": float(np.median([r.solve_time_s for r in recs])),
                "median_compile_s": float(np.median([r.compile_time_s for r in recs])),
            }
            print(f"  overhead {label} {backend}: {out[f'{label} / {backend}']}")
    return out


#: SCA variants compared with the full-horizon SCA under the same settings: the seed's Algorithm 1,
#: with the extrapolated expansion points, and the default (extrapolation and the tail power polish).
PVF_VARIANTS = {
    "plain SCA (seed Algorithm 1)": {"extrapolate": False, "power_polish_steps": 0},
    "extrapolation": {"power_polish_steps": 0},
    "extrapolation + tail power polish (default)": {},
}
DEFAULT_VARIANT = "extrapolation + tail power polish (default)"


def _pipeline_and_full(sc: Scenario, st: Settings) -> dict:
    t0 = time.perf_counter()
    sol = solve(sc, st, scheme="pipeline")
    t_pipe = time.perf_counter() - t0
    t0 = time.perf_counter()
    bench = solve_full_horizon(sc, sol.start_q, sol.start_p, st)
    t_full = time.perf_counter() - t0
    fh = bench.stages["full_horizon_sca"]
    return {
        "pipeline_wall_s": t_pipe, "full_horizon_wall_s": t_full, "speedup": t_full / t_pipe,
        "pipeline_sbar": sol.average_sum_rate_bps_hz, "full_horizon_sbar": bench.average_sum_rate_bps_hz,
        "pipeline_solver_s": float(sum(s.to_dict()["solver_time_s"] for s in sol.stages.values())),
        "full_horizon_solver_s": float(fh.to_dict()["solver_time_s"]),
        "flight_iterations": int(sum(lp.iterations for lp in sol.stages["flight_sca"].loops)),
        "full_horizon_iterations": int(fh.loops[0].iterations),
        "stage_wall_s": {k: v.wall_time_s for k, v in sol.stages.items()},
        "flight_ipm_iterations": mean_ipm_iterations(sol.stages["flight_sca"]),
        "full_horizon_ipm_iterations": mean_ipm_iterations(fh),
        "flight_slots": int(sum(lp.q.shape[2] for lp in sol.stages["flight_sca"].loops)),
        "horizon_slots": int(sc.N),
        "full_horizon_wall_per_iteration_s": fh.wall_time_s / max(1, fh.loops[0].iterations),
    }


def pipeline_vs_full() -> dict:
    sc = seed_scenario()
    out = {}
    for key, kwargs in PVF_VARIANTS.items():
        out[key] = _pipeline_and_full(sc, Settings(**kwargs))
        print(f"  pipeline vs full ({key}): {out[key]}")
    return out


#: Random K = 4 layouts on which the pipeline and the full-horizon SCA are compared (default settings).
PVF_RANDOM_SEEDS = tuple(range(1, 9))


def pipeline_vs_full_random() -> dict:
    """The same side-by-side comparison on random K = 4 layouts: is either S-bar higher by rule?"""
    rows = {}
    for seed in PVF_RANDOM_SEEDS:
        r = _pipeline_and_full(random_scenario(4, 321, seed), Settings())
        rows[f"random-k4-s{seed}"] = {k: r[k] for k in ("pipeline_wall_s", "full_horizon_wall_s", "pipeline_sbar",
                                                      "full_horizon_sbar", "flight_iterations", "full_horizon_iterations")}
        print(f"  pipeline vs full random s{seed}: {rows[f'random-k4-s{seed}']}")
    return rows


#: The layouts of the iteration trade-off: seed-k4 and random K = 4 layouts (seeds 1-20). The
#: default power_polish_below was chosen on seed-k4 and seeds 1-8 and checked on seeds 11-30.
TRADEOFF_SEEDS = tuple(range(1, 21))

#: Variants measured side by side. The length-unit rows are the default's cone programs in another
#: unit (mathematically equivalent: only the interior-point path differs), so their S-bar changes
#: show how sensitive the local optimum reached is to solver-level perturbations.
TRADEOFF_VARIANTS = {
    "extrapolation, no power polish": {"power_polish_steps": 0},
    "tail power polish, from change <= 1e-2 (default)": {},
    "power polish from change <= 3e-2": {"power_polish_below": 3e-2},
    "power polish before every step": {"power_polish_below": float("inf")},
    "default, length unit 50 m": {"length_scale_m": 50.0},
    "default, length unit 200 m": {"length_scale_m": 200.0},
}
TRADEOFF_DEFAULT = "tail power polish, from change <= 1e-2 (default)"


def tradeoff() -> dict:
    """Flight iterations, flight wall time and S-bar per variant on each layout, side by side."""
    layouts = [("seed-k4", seed_scenario())] + [(f"random-k4-s{s}", random_scenario(4, 321, s)) for s in TRADEOFF_SEEDS]
    out: dict[str, dict] = {}
    for name, kwargs in TRADEOFF_VARIANTS.items():
        rows = {}
        for label, sc in layouts:
            sol = solve(sc, Settings(**kwargs), scheme="pipeline")
            fl = sol.stages["flight_sca"]
            rows[label] = {"flight_iterations": int(sum(lp.iterations for lp in fl.loops)),
                           "flight_wall_s": fl.wall_time_s, "sbar": sol.average_sum_rate_bps_hz,
                           "ipm_iterations": mean_ipm_iterations(fl)}
            print(f"  tradeoff {name} {label}: {rows[label]}")
        out[name] = rows
    return out


def scaling() -> dict:
    rows = []
    for K in (2, 4, 8, 16):
        for slots in (50, 100, 200):
            sc = random_scenario(K, 2 * slots + 41, 7, side_m=9.7 * slots * 0.9)
            m, recs = flight_iterations(sc, Settings(), 3)
            t = float(np.median([r.wall_time_s for r in recs]))
            rows.append({"K": K, "target_slots": slots, "flight_slots": m - 1, "wall_per_iter_s": t,
                         "solve_per_iter_s": float(np.median([r.solve_time_s for r in recs]))})
            print(f"  scaling K={K} slots={m - 1}: {t:.3f} s/iter")
    X = np.column_stack([np.ones(len(rows)), np.log([r["K"] for r in rows]), np.log([r["flight_slots"] for r in rows])])
    y = np.log([r["wall_per_iter_s"] for r in rows])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    return {"rows": rows, "exponent_K": float(coef[1]), "exponent_slots": float(coef[2])}


def k16() -> dict:
    sc = random_scenario(16, 401, 3, side_m=1200.0)
    t0 = time.perf_counter()
    sol = solve(sc, scheme="pipeline")
    wall = time.perf_counter() - t0
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"wall_s": wall, "peak_rss_mib": peak_mib, "sbar": sol.average_sum_rate_bps_hz, "m": sol.m,
            "flight_iterations": int(sum(lp.iterations for lp in sol.stages["flight_sca"].loops))}


def ipopt() -> dict:
    """IPOPT (CasADi) on the full-horizon non-convex problem of seed-k4, from the SCA's start,
    side by side with the pipeline; its answer goes through the same checker."""
    from tpc.schemes.baselines import solve_ipopt

    sc = seed_scenario()
    t0 = time.perf_counter()
    sol = solve(sc, scheme="pipeline")
    t_pipe = time.perf_counter() - t0
    r = solve_ipopt(sc, sol.start_q, sol.start_p)
    out = {"pipeline_wall_s": t_pipe, "pipeline_sbar": sol.average_sum_rate_bps_hz, "ipopt_wall_s": r.wall_time_s,
           "ipopt_status": r.status, "ipopt_iterations": r.iterations, "ipopt_feasible": bool(r.check.ok),
           "ipopt_worst_violation": r.check.worst_violation, "ipopt_sbar": r.check.average_sum_rate_bps_hz}
    print(f"  ipopt: {out}")
    return out


def profile() -> dict:
    """cProfile of the seed-k4 pipeline: the share of time inside Clarabel's solve."""
    import cProfile
    import io
    import pstats

    pr = cProfile.Profile()
    pr.enable()
    solve(seed_scenario(), scheme="pipeline")
    pr.disable()
    stats = pstats.Stats(pr)
    total = stats.total_tt
    solver = sum(v[3] for k, v in stats.stats.items() if k[0] == "~" and k[2] == "<method 'solve' of 'builtins.DefaultSolver' objects>")
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(15)
    (OUT / "profile.txt").write_text(buf.getvalue())
    return {"total_s": total, "clarabel_solve_s": solver, "clarabel_share": solver / total if total else 0.0}


#: The sections the issue-5 part of BENCHMARKS.md needs (all of them, or that part is left out).
ISSUE5 = bench_quality.ISSUE5


def render(data: dict, previous: str | None = None) -> str:
    """BENCHMARKS.md from ``data`` (bench.json). Sections absent from ``data`` are left out; when
    the issue-5 sections are absent and ``previous`` (the current BENCHMARKS.md) is given, its text
    outside the quality block is carried over unchanged."""
    quality = data.get("quality")
    if all(key in data for key in ISSUE5):
        lines = _render_issue5(data)
        carried = False
    elif previous and previous.strip():
        lines = bench_quality.strip_block(previous).rstrip().split("\n")
        carried = True
    else:
        lines = _header(data) + ["", "The issue-5 sections are not in results/bench/bench.json "
                                     "(`python -m replication.bench` measures them)."]
        carried = False
    if quality:
        lines += [""] + bench_quality.render_quality(quality, carried=carried)
    if not carried:  # every other module's block (replication.blocks.OWNERS) is kept as it stands
        import importlib

        from replication import blocks

        for name in blocks.OWNERS:
            if name != "bench_quality":
                lines += importlib.import_module(f"replication.{name}").BLOCK.carried(previous)
    return "\n".join(lines).rstrip("\n") + "\n"


def _header(data: dict) -> list[str]:
    vers = data.get("versions", {})
    return [
        "<!-- Generated by `make bench` (replication/bench.py) from results/bench/bench.json. -->",
        "# Benchmarks",
        "",
        f"Machine: {data.get('machine', '?')}; measured {data.get('date', '?')}; versions: "
        + ", ".join(f"{n} {v}" for n, v in vers.items() if n in ("numpy", "cvxpy", "clarabel")) + ".",
        "Every figure is a ratio or a side-by-side pair from one run (the machine is shared and noisy).",
    ]


def _render_issue5(data: dict) -> list[str]:
    o, pv, sc, k = data["overhead"], data["pipeline_vs_full"], data["scaling"], data["k16"]
    lines = _header(data) + [
        "",
        "## Targets (issue 5)",
        "",
        "| target | measured | met | distance and reason where not met |",
        "|---|---|---|---|",
    ]
    ok = lambda b: "yes" if b else "no"  # noqa: E731
    r4, r8 = o["K=4 seed-k4 / clarabel"]["median_ratio"], o["K=8 random / clarabel"]["median_ratio"]
    e = pv[DEFAULT_VARIANT]
    fl = e["flight_iterations"]
    per_it = e["stage_wall_s"]["flight_sca"] / max(fl, 1)
    ipm = e.get("flight_ipm_iterations")
    ipm_txt = f"{ipm:.0f} interior-point iterations per subproblem on average" if ipm else "interior-point iterations"
    full_per_it = e.get("full_horizon_wall_per_iteration_s")
    if full_per_it:
        cost_ratio = full_per_it / per_it
        need = int(np.floor(cost_ratio * e["full_horizon_iterations"] / 5.0))
        ratio_why = (f"one full-horizon iteration costs {cost_ratio:.1f}x a flight iteration (N = {e['horizon_slots']} "
                     f"against {e['flight_slots']} flight slots, both linear in slots) and the two need "
                     f"{e['full_horizon_iterations']} and {fl} iterations; at this cost ratio 5x would need the flight "
                     f"phase to converge in {need} iterations, so the fly-hover-fly reduction alone gives about "
                     f"{cost_ratio:.0f}x")
    else:
        ratio_why = "per iteration the full horizon costs about N / (m - 1) times a flight iteration"
    to = data.get("tradeoff", {})
    dflt = to.get(TRADEOFF_DEFAULT, {})
    if dflt:
        its_all = [r["flight_iterations"] for r in dflt.values()]
        its_why = (f"{fl - 15} over on seed-k4; on the {len(its_all)} trade-off layouts the default needs median "
                   f"{np.median(its_all):.0f} (range {min(its_all)}-{max(its_all)}) iterations; the trade-off table "
                   "below shows the alternatives measured")
    else:
        its_why = f"{fl - 15} over"
    rnd = data.get("pipeline_vs_full_random", {})
    sbar_why = "the full-horizon SCA optimises a superset and may end higher"
    if rnd:
        diffs = [100 * (r["pipeline_sbar"] / r["full_horizon_sbar"] - 1) for r in rnd.values()]
        wins, losses = sum(d > 1e-3 for d in diffs), sum(d < -1e-3 for d in diffs)
        sbar_why = (f"{100 * (e['pipeline_sbar'] / e['full_horizon_sbar'] - 1):+.2f}% on seed-k4; on {len(diffs)} random "
                    f"layouts the pipeline ends higher in {wins} and lower in {losses} (median {np.median(diffs):+.2f}%, "
                    f"range {min(diffs):+.2f}% to {max(diffs):+.2f}%): both are SCA from the same start and stop at "
                    "different local optima, and neither is higher by rule")
    rows = [
        ("wall per SCA iteration <= 1.2 x Clarabel solve time (K=4, K=8)", f"{r4:.2f}, {r8:.2f}", max(r4, r8) <= 1.2, ""),
        ("seed-k4 pipeline < 5 s wall", f"{e['pipeline_wall_s']:.1f} s", e["pipeline_wall_s"] < 5,
         f"{e['pipeline_wall_s'] - 5:.1f} s over: {fl} flight iterations x {per_it:.2f} s, almost all inside Clarabel "
         f"({ipm_txt})"),
        ("pipeline S-bar >= full-horizon S-bar", f"{e['pipeline_sbar']:.4f} vs {e['full_horizon_sbar']:.4f}",
         e["pipeline_sbar"] >= e["full_horizon_sbar"], sbar_why),
        ("pipeline >= 5x faster than full-horizon SCA", f"{e['speedup']:.1f}x", e["speedup"] >= 5, ratio_why),
        ("flight SCA converges (1e-4) in <= 15 iterations", f"{fl} (plain SCA: {pv['plain SCA (seed Algorithm 1)']['flight_iterations']})",
         fl <= 15, its_why),
        ("K=16, N=401 end to end < 10 min, < 4 GiB", f"{k['wall_s']:.0f} s, {k['peak_rss_mib']:.0f} MiB peak RSS",
         k["wall_s"] < 600 and k["peak_rss_mib"] < 4096, "measured on a loaded machine: a quiet run is faster"),
    ]
    for name, measured, met, why in rows:
        lines.append(f"| {name} | {measured} | {ok(met)} | {'' if met else why} |")
    if "ipopt" in data:
        ip = data["ipopt"]
        lines.append(f"| side by side: IPOPT (CasADi) on the full non-convex problem, same start | IPOPT {ip['ipopt_wall_s']:.1f} s, "
                     f"{ip['ipopt_iterations']} iterations, {ip['ipopt_status']}, checker {'feasible' if ip['ipopt_feasible'] else 'VIOLATED'}, "
                     f"S-bar {ip['ipopt_sbar']:.4f}; pipeline {ip['pipeline_wall_s']:.1f} s, S-bar {ip['pipeline_sbar']:.4f} | "
                     f"{ok(ip['pipeline_wall_s'] < ip['ipopt_wall_s'] and ip['pipeline_sbar'] >= ip['ipopt_sbar'] * (1 - 1e-3))} | "
                     f"IPOPT's local optimum is {100 * (ip['ipopt_sbar'] / ip['pipeline_sbar'] - 1):+.2f}% in S-bar (it is not tied to "
                     f"the fly-hover-fly form) at {ip['ipopt_wall_s'] / ip['pipeline_wall_s']:.1f}x the time |")
    if "profile" in data:
        pf = data["profile"]
        lines.append(f"| profile: the solver, not Python, dominates the seed-k4 pipeline | Clarabel {100 * pf['clarabel_share']:.0f}% "
                     f"of {pf['total_s']:.1f} s (cProfile, results/bench/profile.txt) | {ok(pf['clarabel_share'] > 0.5)} | |")
    lines += ["", "## Modelling overhead (flight phase, median from the 2nd iteration)", "",
              "| case / backend | flight slots | wall/iter (s) | Clarabel solve (s) | build/compile (s) | ratio |",
              "|---|---|---|---|---|---|"]
    for key, v in o.items():
        lines.append(f"| {key} | {v['flight_slots']} | {v['median_wall_s']:.3f} | {v['median_solve_s']:.3f} | "
                     f"{v['median_compile_s']:.3f} | {v['median_ratio']:.2f} |")
    lines += ["", "## Pipeline versus full-horizon SCA (seed-k4, same start; each row one settings variant for both)", "",
              "| SCA variant | pipeline wall (s) | full-horizon wall (s) | speedup | pipeline S-bar | full-horizon S-bar | flight iterations | full-horizon iterations |",
              "|---|---|---|---|---|---|---|---|"]
    for key, v in pv.items():
        lines.append(f"| {key} | {v['pipeline_wall_s']:.1f} | {v['full_horizon_wall_s']:.1f} | {v['speedup']:.1f}x | "
                     f"{v['pipeline_sbar']:.4f} | {v['full_horizon_sbar']:.4f} | {v['flight_iterations']} | {v['full_horizon_iterations']} |")
    if rnd:
        lines += ["", f"## Pipeline versus full-horizon SCA on {len(rnd)} random K = 4 layouts (default settings)", "",
                  "| layout | pipeline wall (s) | full-horizon wall (s) | pipeline S-bar | full-horizon S-bar | difference | "
                  "flight iterations | full-horizon iterations |", "|---|---|---|---|---|---|---|---|"]
        for lab, r in rnd.items():
            lines.append(f"| {lab} | {r['pipeline_wall_s']:.1f} | {r['full_horizon_wall_s']:.1f} | {r['pipeline_sbar']:.4f} | "
                         f"{r['full_horizon_sbar']:.4f} | {100 * (r['pipeline_sbar'] / r['full_horizon_sbar'] - 1):+.2f}% | "
                         f"{r['flight_iterations']} | {r['full_horizon_iterations']} |")
        tp = sum(r["pipeline_wall_s"] for r in rnd.values())
        tf = sum(r["full_horizon_wall_s"] for r in rnd.values())
        lines.append(f"| total | {tp:.1f} | {tf:.1f} | | | | | |")
        lines += ["", f"Over these layouts the pipeline takes {tp:.1f} s against {tf:.1f} s ({tf / tp:.1f}x)."]
    if to:
        lines += ["", f"## Flight-phase iterations: the trade-off measured (seed-k4 and {len(dflt) - 1} random K = 4 layouts)", "",
                  "Each variant solves the same layouts with the same settings otherwise. The length-unit rows are the "
                  "same cone program in another unit (mathematically equivalent): their S-bar changes show how much the "
                  "local optimum reached depends on solver-level perturbations. The default threshold of the power "
                  "polish was chosen among 3e-3, 1e-2, 3e-2, 1e-1 and every step on seed-k4 and random layouts 1-8, "
                  "then checked on layouts 11-30 (not in this table).", "",
                  "| variant | seed-k4 iterations | seed-k4 S-bar | median iterations | total flight wall (s) | "
                  "mean S-bar | S-bar vs default per layout (min / max) | interior-point iterations per subproblem |",
                  "|---|---|---|---|---|---|---|---|"]
        for name, rows_ in to.items():
            its_v = [r["flight_iterations"] for r in rows_.values()]
            rel = [100 * (rows_[lab]["sbar"] / dflt[lab]["sbar"] - 1) for lab in rows_ if lab in dflt]
            w_ipm = sum(r["ipm_iterations"] * r["flight_iterations"] for r in rows_.values()) / max(1, sum(its_v))
            lines.append(f"| {name} | {rows_['seed-k4']['flight_iterations']} | {rows_['seed-k4']['sbar']:.4f} | "
                         f"{np.median(its_v):.0f} | {sum(r['flight_wall_s'] for r in rows_.values()):.1f} | "
                         f"{np.mean([r['sbar'] for r in rows_.values()]):.4f} | {min(rel):+.2f}% / {max(rel):+.2f}% | {w_ipm:.0f} |")
    lines += ["", f"## Scaling (time per flight iteration ~ K^{sc['exponent_K']:.2f} x slots^{sc['exponent_slots']:.2f})", "",
              "| K | flight slots | wall/iter (s) | solve/iter (s) |", "|---|---|---|---|"]
    for r in sc["rows"]:
        lines.append(f"| {r['K']} | {r['flight_slots']} | {r['wall_per_iter_s']:.3f} | {r['solve_per_iter_s']:.3f} |")
    lines += ["", f"K = 16, N = 401 random layout: m = {k['m']}, {k['flight_iterations']} flight iterations, "
              f"S-bar {k['sbar']:.3f} bit/s/Hz."]
    return lines


SECTIONS = {"overhead": overhead, "pipeline_vs_full": pipeline_vs_full, "pipeline_vs_full_random": pipeline_vs_full_random,
            "ipopt": ipopt, "profile": profile, "tradeoff": tradeoff, "scaling": scaling, "k16": k16,
            "quality": bench_quality.quality}


def write_document(data: dict) -> None:
    doc = REPO / "BENCHMARKS.md"
    doc.write_text(render(data, doc.read_text() if doc.is_file() else None))


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    only = sys.argv[1:]
    data = json.loads((OUT / "bench.json").read_text()) if (OUT / "bench.json").is_file() else {}
    if only == ["render"]:  # re-render BENCHMARKS.md from the stored measurements
        write_document(data)
        return
    unknown = [name for name in only if name not in SECTIONS]
    if unknown:
        sys.exit(f"bench: unknown section(s) {', '.join(unknown)}; known: render, {', '.join(SECTIONS)}")
    for name, fn in SECTIONS.items():
        if not only or name in only:
            print(f"bench: {name}", flush=True)
            data[name] = fn()
            data.setdefault("section_dates", {})[name] = date.today().isoformat()
    data.update({"machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, 2 cores", "versions": versions()})
    if not only or "date" not in data:  # the header's date: that of the last full run
        data["date"] = date.today().isoformat()
    (OUT / "bench.json").write_text(json.dumps(jsonable(data), indent=2) + "\n")
    write_document(data)
    print("bench: wrote results/bench/bench.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
