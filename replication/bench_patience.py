"""How many calm steps the objective stage's loops should wait (setting ``objective_patience``),
measured on held-out layouts, written to results/bench/patience.json and rendered into
BENCHMARKS.md's "Issue 24: the objective stage's patience" block.

    python -m replication.bench_patience           # measure (about 15 min on 2 idle cores), then render
    python -m replication.bench_patience render    # re-render the block from the JSON

The layouts (``LAYOUTS``: K in {2, 3, 4, 6, 8}, 3 each, N = 81, seeds 25001-25015) are used
nowhere else, and in particular are not the objectives bench's 20 (seeds 24001-24020), which
measure the default chosen here. Each is solved under max-min as ``tpc solve --objective
max-min`` runs it (the joint sum-rate answer and TDMA's split as starts, every horizon), with
``objective_patience = PATIENCE_MAX``, and each loop's history of true objective values is stored.

Patience only lengthens a loop's path (model §10; tested), so the history of a run at
``PATIENCE_MAX`` holds the run at every smaller patience as a prefix: :func:`stop_index` finds where
the loop skeleton's rule (:func:`tpc.algorithms.loop.iterate`) ends it. Per patience the block
gives the stage's value (the best run's value where its loop would stop, before the loop's final
power pass) against the default's, and the loops' wall (each loop's wall prorated by its steps).
"""

from __future__ import annotations

import sys
import time

from replication import blocks
from replication.bench_objectives import LAYOUT_KS, LAYOUT_SLOTS
from replication.common import REPO

OUT = blocks.DATA
JSON = OUT / "patience.json"
BEGIN = "<!-- issue-24 patience: begin -->"
END = "<!-- issue-24 patience: end -->"
#: K and N as in the objectives bench (replication/bench_objectives.py), 3 layouts per K, other seeds.
LAYOUTS = tuple((K, 25001 + 3 * i + j) for i, K in enumerate(LAYOUT_KS) for j in range(3))
PATIENCE_MAX = 12
#: The patiences the block shows.
SHOWN = (1, 2, 3, 4, 5, 6, 8, 10, 12)
#: A gain counted as one (relative).
GAIN = 1e-3


def stop_index(history: list[float], patience: int, tol: float) -> int:
    """Where a loop whose accepted true objectives were ``history`` (the start first) ends with
    ``patience``: the index of the first iterate after ``patience`` steps in a row whose relative
    change was at most ``tol`` (the rule of :func:`tpc.algorithms.loop.iterate`); the last index
    when the history ends before."""
    calm = 0
    for i in range(1, len(history)):
        change = abs(history[i] - history[i - 1]) / max(abs(history[i - 1]), 1e-12)
        calm = calm + 1 if change <= tol else 0
        if calm >= patience:
            return i
    return len(history) - 1


def at_patience(row: dict, patience: int, tol: float) -> tuple[float, float, int]:
    """A layout's stage with ``patience``: the best run's value where its loop stops, the loops'
    wall prorated by their steps (s), and their steps."""
    best, wall, steps = -float("inf"), 0.0, 0
    for lp in row["loops"]:
        i = stop_index(lp["history"], patience, tol)
        best = max(best, lp["history"][i])
        wall += lp["wall_s"] * i / max(len(lp["history"]) - 1, 1)
        steps += i
    return best, wall, steps


def measure() -> dict:
    """Every held-out layout under max-min at ``PATIENCE_MAX``: each loop's history and wall."""
    from replication.bench import random_scenario
    from tpc.model.objective import Objective
    from tpc.model.observe import Observer
    from tpc.model.settings import Settings
    from tpc.schemes.objective_stage import solve_objective
    from tpc.schemes.pipeline import objective_starts, solve

    settings = Settings(objective_patience=PATIENCE_MAX)
    rows = []
    for K, seed in LAYOUTS:
        sc = random_scenario(K, LAYOUT_SLOTS, seed)
        obj = Objective("max-min")
        start = solve(sc)
        extra = objective_starts(sc, Settings(), Observer(), obj, "joint", start)
        t0 = time.perf_counter()
        sol = solve_objective(sc, settings, Observer(), obj, start, extra_starts=extra)
        stage = sol.stages["objective"]
        rows.append({"K": K, "seed": seed, "value": stage.info.value, "wall_s": time.perf_counter() - t0,
                     "loops": [{"stage": lp.stage, "outcome": lp.outcome.value, "history": lp.objective_history(),
                                "wall_s": lp.timing()["wall_time_s"]} for lp in stage.loops]})
        print(f"  K={K} seed={seed}: {stage.info.value:.6f} ({rows[-1]['wall_s']:.1f} s)", flush=True)
    return {"patience_max": PATIENCE_MAX, "sca_tol": settings.sca_tol,
            "default": Settings().objective_patience, "rows": rows}


def render_block(data: dict) -> list[str]:
    m = data.get("layouts")
    lines = [BEGIN, "## Issue 24: the objective stage's patience (`objective_patience`), on held-out layouts", ""]
    if not m:
        return lines + ["Not measured yet: `python -m replication.bench_patience`.", END]
    tol, default, rows = m["sca_tol"], m["default"], m["rows"]
    lines += [f"Measured {data.get('date', '?')} by `python -m replication.bench_patience` (results/bench/patience.json); "
              f"code {data.get('code', {}).get('layouts', '?')[:12]}; load average {data.get('load', '?')} at the end. "
              f"{len(rows)} layouts used nowhere else (K in {{2, 3, 4, 6, 8}}, N = {LAYOUT_SLOTS}, seeds "
              f"{LAYOUTS[0][1]}-{LAYOUTS[-1][1]}), each solved once under max-min at `objective_patience = "
              f"{m['patience_max']}`; every smaller patience is a prefix of those loops (model §10), cut where the "
              f"loop rule would stop it (sca_tol = {tol:g}). Value: the best run's where its loop stops, before the "
              "loop's final power pass; wall: each loop's wall prorated by its steps. Against the default of the "
              f"code measured (`objective_patience = {default}`).", "",
              "| patience | loops' wall against the default | steps | mean gain | largest gain (seed) | "
              f"layouts gaining > {GAIN:.1%} |", "|---|---|---|---|---|---|"]
    base = {r["seed"]: at_patience(r, default, tol) for r in rows}
    wall0 = sum(b[1] for b in base.values())
    for n in [p for p in SHOWN if p <= m["patience_max"]]:
        cut = {r["seed"]: at_patience(r, n, tol) for r in rows}
        gains = {s: cut[s][0] / base[s][0] - 1.0 for s in cut}
        top = max(gains, key=gains.get)
        up = sorted(s for s, g in gains.items() if g > GAIN)
        lines.append(f"| {n}{' (default)' if n == default else ''} | {sum(c[1] for c in cut.values()) / wall0:.2f}x | "
                     f"{sum(c[2] for c in cut.values())} | {sum(gains.values()) / len(gains):+.3%} | "
                     f"{gains[top]:+.3%} ({top}) | {len(up)}{': ' + ', '.join(map(str, up)) if up else ''} |")
    lines += ["", "A loop can creep through steps within sca_tol for a while and then speed up again, so a "
              "longer patience keeps gaining on a few layouts at a time. BENCHMARKS.md's issue-24 objectives "
              "block measures the default of the code it names against IPOPT on its own 20 layouts.", ""]
    lines += run_lines(rows, default, tol)
    return lines + [END]


#: The stage's max-min runs by loop name: (start, horizon).
RUNS = {"objective": ("the sum-rate answer", "half"), "objective/whole": ("the sum-rate answer", "whole"),
        "objective/tdma": ("TDMA's split", "half"), "objective/tdma/whole": ("TDMA's split", "whole")}


def run_lines(rows: list[dict], patience: int, tol: float) -> list[str]:
    """Which of the stage's runs (each start on each horizon) wins at ``patience``, what share of
    the loops' wall each takes, and what the stage would lose without it (or without both runs of a
    start or of a horizon), from the stored loops cut as :func:`at_patience` cuts them."""
    per = []  # per layout: {run: (value, prorated wall)}
    for r in rows:
        out = {}
        for lp in r["loops"]:
            if lp["stage"] in RUNS:
                i = stop_index(lp["history"], patience, tol)
                out[lp["stage"]] = (lp["history"][i], lp["wall_s"] * i / max(len(lp["history"]) - 1, 1))
        if set(out) == set(RUNS):
            per.append((r["seed"], out))
    if not per:
        return []
    wall = sum(w for _, out in per for _, w in out.values())
    drops = [(f"{RUNS[n][0]}, {RUNS[n][1]} horizon", (n,)) for n in RUNS]
    drops += [(f"both runs from {start}", tuple(n for n in RUNS if RUNS[n][0] == start))
              for start in dict.fromkeys(v[0] for v in RUNS.values())]
    drops += [(f"both {h}-horizon runs", tuple(n for n in RUNS if RUNS[n][1] == h)) for h in ("half", "whole")]
    lines = [f"Which of the stage's runs wins at the default patience ({patience}), on the {len(per)} layouts: each "
             "start on each horizon, the best kept (ties: the first in the table's order). Dropping a run loses what "
             "it alone found; its wall is its share of the loops'.", "",
             f"| runs dropped | best on (layouts) | share of the loops' wall | mean loss | worst loss (seed) | "
             f"layouts losing > {GAIN:.1%} |", "|---|---|---|---|---|---|"]
    never, cheap = [], []
    for label, names in drops:
        wins = sum(1 for _, out in per if max(out, key=lambda n: out[n][0]) in names) if len(names) == 1 else None
        share = sum(out[n][1] for _, out in per for n in names) / max(wall, 1e-12)
        loss = {seed: max(v for n, (v, _) in out.items() if n not in names) / max(v for v, _ in out.values()) - 1.0
                for seed, out in per}
        worst = min(loss, key=loss.get)
        bad = sum(1 for g in loss.values() if g < -GAIN)
        mean = sum(loss.values()) / len(loss)
        never += [label] if wins == 0 else []
        cheap += [f"{label} ({mean:+.3%} mean at {share:.0%} of the wall)"] if bad == 0 and len(names) > 1 else []
        lines.append(f"| {label} | {'-' if wins is None else wins} | {share:.0%} | {mean:+.3%} | "
                     f"{loss[worst]:+.3%} ({worst}) | {bad} |")
    summary = [f"no layout has its best from the run{'s' if len(never) > 1 else ''} {'; '.join(never)}" if never
               else "each run is the best on some layout",
               ("no layout loses more than " f"{GAIN:.1%} without " + "; without ".join(cheap)) if cheap else
               "every pair of runs is worth more than that somewhere"]
    return lines + ["", f"On these {len(per)} held-out layouts {summary[0]}; {summary[1]}. They are the only layouts "
                    "whose runs' histories are stored, so no run is dropped on this evidence alone (the objectives "
                    "bench's 20 layouts are the test set)."]


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
strip, carried_block, write_document = BLOCK.strip, BLOCK.carried, BLOCK.write_document


def main() -> None:
    blocks.run_sections("bench_patience", JSON, {"layouts": measure}, write_document, sys.argv[1:])
    print("bench_patience: wrote results/bench/patience.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
