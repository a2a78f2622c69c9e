"""Issue 24 at swarm scale: the objective stage's loops as group steps (the parallel flight mode,
model §10 "Where the stage's steps run") against whole-block steps, from the same sum-rate start,
written to results/bench/objectives-swarm.json and rendered into BENCHMARKS.md's
"Issue 24: objectives at K = 16" block.

    python -m replication.bench_objectives_swarm [SECTION ...]   # all sections without arguments
    python -m replication.bench_objectives_swarm render          # re-render the block from the JSON

Section ``k16``: two K = 16 layouts (replication/bench_scale_default.py's two families, N =
:data:`SLOTS`, seed 3): the default scheme's sum-rate answer once, then the objective stage under
``weighted`` (weights drawn from the layout's seed) from it in each way of :data:`WAYS`: the
default (every loop by whole-block steps), with ``objective_group_steps`` (the parallel mode's
group steps, which ``flight_mode = "auto"`` picks from ``parallel_min_k`` UAVs, where
:func:`tpc.schemes.objective_stage.group_steps_apply` allows them), and with the group steps
handing over to whole-block steps (``parallel_switch``); the order alternates per layout. Value,
smallest average rate, S-bar, the checker's verdict, each loop's steps and wall. Proportional
fairness is not in it: from these sum-rate answers its runs begin with a max-min phase by
whole-block steps (model §10), which on the bench layout ran for more than 15 minutes in both
ways alike (seen once on 2026-12-21, not stored).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from replication import blocks
from replication.bench import OUT, random_scenario
from replication.bench_scale_default import one_side_scenario

JSON = OUT / "objectives-swarm.json"
BEGIN = "<!-- issue-24 objectives at K = 16: begin (replication/bench_objectives_swarm.py) -->"
END = "<!-- issue-24 objectives at K = 16: end -->"

#: K, slots, seed and square side of the layouts (the half horizon has 51 slots).
K, SLOTS, SEED, SIDE_M = 16, 101, 3, 1200.0
#: The stage's ways: every loop by whole-block steps, the default, and group steps handing over
#: to whole-block steps once a Jacobi iteration changes the objective by at most 1e-3.
WAYS = {"default (whole-block steps)": {}, "objective_group_steps": {"objective_group_steps": True},
        "objective_group_steps, then whole (parallel_switch 1e-3)": {"objective_group_steps": True,
                                                                     "parallel_switch": 1e-3}}


def _layouts():
    return {"bench": random_scenario(K, SLOTS, SEED, side_m=SIDE_M), "one-side": one_side_scenario(K, SLOTS, SEED, SIDE_M)}


def _objectives():
    from tpc.model.objective import Objective

    w = np.random.default_rng(SEED).uniform(0.5, 2.0, K)
    return {"weighted": Objective("weighted", weights=tuple(float(x) for x in w))}


def _stage(sc, settings, objective, start) -> dict:
    from tpc.model.observe import Observer
    from tpc.schemes.objective_stage import solve_objective

    t0 = time.perf_counter()
    sol = solve_objective(sc, settings, Observer(), objective, start)
    wall = time.perf_counter() - t0
    rep = sol.objective_report
    loops = [{"stage": lp.stage, "steps": lp.iterations, "grouped": any(bool(r.groups) for r in lp.history),
              "wall_s": float(sum(r.wall_time_s or 0.0 for r in lp.history))} for lp in sol.stages["objective"].loops]
    return {"value": float(rep.value), "min_rate": float(rep.average_rates_bps_hz.min()),
            "sbar": float(sol.average_sum_rate_bps_hz), "feasible": bool(sol.check.ok), "wall_s": wall, "loops": loops}


def k16() -> dict:
    from tpc.model.settings import Settings
    from tpc.schemes.pipeline import solve

    rows = {}
    for i, (family, sc) in enumerate(_layouts().items()):
        t0 = time.perf_counter()
        start = solve(sc, Settings())
        row = {"start_wall_s": time.perf_counter() - t0, "start_sbar": float(start.average_sum_rate_bps_hz),
               "load_before": [round(v, 2) for v in os.getloadavg()], "objectives": {}}
        ways = list(WAYS) if i % 2 == 0 else list(WAYS)[::-1]  # the order alternates per layout
        for name, obj in _objectives().items():
            row["objectives"][name] = {way: _stage(sc, Settings(**WAYS[way]), obj, start) for way in ways}
            print(f"  {family} {name}: " + "; ".join(f"{w} {r['value']:.4f} in {r['wall_s']:.0f} s"
                                                     for w, r in row["objectives"][name].items()), flush=True)
        row["load_after"] = [round(v, 2) for v in os.getloadavg()]
        rows[family] = row
    return {"rows": rows}


SECTIONS = {"k16": k16}


def _loops_text(r: dict) -> str:
    return ", ".join(f"{lp['stage'].removeprefix('objective') or 'main'}{' (groups)' if lp['grouped'] else ''} "
                     f"{lp['steps']} steps {lp['wall_s']:.0f} s" for lp in r["loops"])


def render_block(data: dict) -> list[str]:
    """The "Issue 24: objectives at K = 16" block (between the BEGIN/END markers)."""
    L = [BEGIN, "## Issue 24: objectives at K = 16 (group steps against whole-block steps)", "",
         f"Measured {data.get('date', '?')} by `python -m replication.bench_objectives_swarm` "
         f"(results/bench/objectives-swarm.json); code {(data.get('code') or {}).get('k16', '?')}; load average "
         f"{data.get('load', '?')} at the end. Two K = {K}, N = {SLOTS} layouts (`bench`: BSs uniform in a square "
         "at the starts' corner; `one-side`: the BSs in a band on one side of the starts; seed 3). The objective "
         "stage under `weighted` from the default's sum-rate answer, in each way from the same start: the default "
         "(every loop by whole-block steps), with `objective_group_steps` (the parallel mode's group steps, model "
         "§10), and with them handing over to whole-block steps at a change of 1e-3 (`parallel_switch`). "
         "Exact values (the checker's rates).", "",
         "| layout | objective | way | value | smallest average rate | S-bar | stage wall (s) | loops | checker |",
         "|---|---|---|---|---|---|---|---|---|"]
    rows = (data.get("k16") or {}).get("rows", {})
    summary = []
    for family, row in rows.items():
        for name, ways in row["objectives"].items():
            for way, r in ways.items():
                L.append(f"| {family} | {name} | {way} | {r['value']:.4f} | {r['min_rate']:.4f} | {r['sbar']:.4f} | "
                         f"{r['wall_s']:.0f} | {_loops_text(r)} | {'pass' if r['feasible'] else 'FAIL'} |")
            w = ways.get("default (whole-block steps)")
            for way, d in ways.items():
                if w and d is not w:
                    summary.append(f"{family} {name}, {way}: value {d['value'] - w['value']:+.4f} "
                                   f"({100 * (d['value'] / w['value'] - 1):+.2f}%), stage wall {d['wall_s'] / w['wall_s']:.2f}x")
    if rows:
        L += ["", "Against the default (value difference in bit/s/Hz): " + "; ".join(summary)
              + ". The sum-rate start: "
              + "; ".join(f"{f} S-bar {r['start_sbar']:.4f} in {r['start_wall_s']:.0f} s" for f, r in rows.items())
              + "."]
    else:
        L += ["", "Not measured yet (`python -m replication.bench_objectives_swarm`)."]
    return L + [END]


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
carried_block, write_document = BLOCK.carried, BLOCK.write_document


def main() -> None:
    blocks.run_sections("bench_objectives_swarm", JSON, SECTIONS, write_document, sys.argv[1:])
    print("bench_objectives_swarm: wrote results/bench/objectives-swarm.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
