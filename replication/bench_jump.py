"""The objective stage's jump under max-min (setting ``objective_jump``, tpc/schemes/objective_jump.py),
measured on held-out layouts, written to results/bench/jump.json and rendered into BENCHMARKS.md's
"Issue 24: the max-min jump" block.

    python -m replication.bench_jump           # measure (about 40 min on 2 idle cores), then render
    python -m replication.bench_jump losses    # only the objectives bench's max-min losses (below)
    python -m replication.bench_jump render    # re-render the block from the JSON

The layouts are the patience bench's (replication/bench_patience.py: K in {2, 3, 4, 6, 8}, 3 each,
N = 81, seeds 25001-25015), used nowhere else, and in particular not the objectives bench's 20
(seeds 24001-24020), which measure the default. Each is solved under max-min as ``tpc solve
--objective max-min`` runs it with the jump off; then, from that answer, the jump of
:func:`tpc.schemes.objective_jump.jump` at each ``delta`` of :data:`DELTAS` (the package's own
function, so the value is the stage's with ``objective_jump = delta``: the better of the two), and,
as a control of the same kind of cost, one more max-min loop from the same answer at
``objective_patience = CONTROL_PATIENCE`` (more steps where the stage stopped, no jump).

Section ``losses`` re-runs, with the jump, only the objectives bench's layouts where its max-min
default ended below IPOPT (:func:`losses`): the jump never lowers the stage's value, so those decide
how the count against IPOPT would change.
"""

from __future__ import annotations

import dataclasses
import sys
import time

from replication import blocks
from replication.bench_objectives import LAYOUT_SLOTS
from replication.bench_patience import GAIN, LAYOUTS

OUT = blocks.DATA
JSON = OUT / "jump.json"
BEGIN = "<!-- issue-24 jump: begin (replication/bench_jump.py) -->"
END = "<!-- issue-24 jump: end -->"
#: The jump's targets measured: (1 + delta) times the stage's max-min value.
DELTAS = (0.005, 0.02, 0.05)
#: The control: one more max-min loop from the stage's answer with this patience.
CONTROL_PATIENCE = 12


def measure() -> dict:
    """Every held-out layout: the stage's value and wall with the jump off, each jump's value and
    wall from that answer, and the control's."""
    from replication.bench import random_scenario
    from tpc.model.checker import check, evaluate_objective, require_feasible
    from tpc.model.objective import Objective
    from tpc.model.observe import Observer
    from tpc.model.settings import Settings
    from tpc.schemes import objective_stage as stage
    from tpc.schemes.objective_jump import jump
    from tpc.schemes.pipeline import objective_starts, solve

    base = Settings(objective_jump=0.0)
    obj = Objective("max-min")
    rows = []
    for K, seed in LAYOUTS:
        sc = random_scenario(K, LAYOUT_SLOTS, seed)
        start = solve(sc)
        extra = objective_starts(sc, base, Observer(), obj, "joint", start)
        t0 = time.perf_counter()
        sol = stage.solve_objective(sc, base, Observer(), obj, start, extra_starts=extra)
        info = sol.stages["objective"].info
        row = {"K": K, "seed": seed, "value": info.value, "kept": f"{info.start}/{info.kept}",
               "wall_s": time.perf_counter() - t0, "jumps": {}}
        blocks_ = stage._blocks(sc, obj, base)
        for delta in DELTAS:
            t0 = time.perf_counter()
            out = jump(sc, dataclasses.replace(base, objective_jump=delta), Observer(), obj, blocks_, sol)
            j = out.stages["objective"].info
            assert out.check.ok and j.value >= info.value
            row["jumps"][f"{delta:g}"] = {"value": j.start_values["jump"], "kept": j.value,
                                          "wall_s": time.perf_counter() - t0}
        block = dict(blocks_)[info.kept]
        sl = slice(1, block.M + 1)
        t0 = time.perf_counter()
        ctl = stage.run_phase(block, sol.q[:, :, sl].copy(), sol.p[:, sl].copy(),
                           dataclasses.replace(base, objective_patience=CONTROL_PATIENCE), "control", Observer())
        q, p = stage.full_horizon(sc, sol.q, info.kept, ctl.q, ctl.p)
        report = check(sc, q, p, tol=base.check_tol)
        require_feasible(report, "control")
        row["control"] = {"value": evaluate_objective(report, obj).value, "wall_s": time.perf_counter() - t0}
        rows.append(row)
        gains = ", ".join(f"{d}: {v['kept'] / info.value - 1:+.3%}" for d, v in row["jumps"].items())
        print(f"  K={K} seed={seed}: {info.value:.6f} ({row['wall_s']:.1f} s); jumps {gains}; control "
              f"{row['control']['value'] / info.value - 1:+.3%}", flush=True)
    return {"deltas": list(DELTAS), "control_patience": CONTROL_PATIENCE, "patience": base.objective_patience,
            "rows": rows}


def losses() -> dict:
    """The objectives bench's layouts (results/bench/objectives.json) where its max-min default ended
    below IPOPT: each solved again as there (the stage with the jump off; its value must be the
    stored one) and jumped from at each delta, against the stored IPOPT value. The stage with the
    jump is never below the stage without it, so on every other layout the default stays at or
    above IPOPT: these layouts decide the count."""
    import json

    from replication import bench_objectives as bo
    from replication.bench import random_scenario
    from tpc.model.objective import Objective
    from tpc.model.observe import Observer
    from tpc.model.settings import Settings
    from tpc.schemes import objective_stage as stage
    from tpc.schemes.objective_jump import jump
    from tpc.schemes.pipeline import objective_starts, solve

    stored = json.loads(bo.JSON.read_text())
    base, obj = Settings(objective_jump=0.0), Objective("max-min")
    runs = [(lay, run) for lay in stored["layouts"] for run in lay["runs"] if run["objective"] == "max-min"]
    rows = []
    for lay, run in runs:
        d, i = bo._compared("max-min", run)
        if bo._ge(d, i):
            continue
        sc = random_scenario(lay["K"], bo.LAYOUT_SLOTS, lay["seed"])
        start = solve(sc)
        extra = objective_starts(sc, base, Observer(), obj, "joint", start)
        sol = stage.solve_objective(sc, base, Observer(), obj, start, extra_starts=extra)
        row = {"K": lay["K"], "seed": lay["seed"], "value": sol.stages["objective"].info.value, "stored": d,
               "ipopt": i, "jumps": {}}
        for delta in DELTAS:
            t0 = time.perf_counter()
            out = jump(sc, dataclasses.replace(base, objective_jump=delta), Observer(), obj, stage._blocks(sc, obj, base),
                       sol)
            row["jumps"][f"{delta:g}"] = {"kept": out.stages["objective"].info.value, "wall_s": time.perf_counter() - t0}
        rows.append(row)
        print(f"  K={lay['K']} seed={lay['seed']}: {row['value']:.6f} (stored {d:.6f}), IPOPT {i:.6f}; jumps "
              + ", ".join(f"{k}: {v['kept']:.6f}" for k, v in row["jumps"].items()), flush=True)
    return {"layouts": len(runs), "wins": sum(1 for lay, run in runs if bo._ge(*bo._compared("max-min", run))),
            "code": stored.get("code", {}).get("layouts", "?"), "rows": rows}


def losses_lines(m: dict, code: str = "?") -> list[str]:
    """The count against IPOPT with the jump at each delta, from the layouts :func:`losses` re-ran
    (at commit ``code``)."""
    from replication.bench_objectives import _ge

    rows, keys = m["rows"], [f"{d:g}" for d in DELTAS if any(f"{d:g}" in r["jumps"] for r in m["rows"])]
    lines = ["", f"The objectives bench's {m['layouts']} max-min layouts (results/bench/objectives.json, measured at "
             f"{m['code'][:12]}): the default at or above IPOPT on {m['wins']}. Where it ended below, each layout solved "
             "again as there (the stage's value against the stored one) and jumped from, against the stored IPOPT "
             "value; on the others the jump can only keep or raise the value, so these decide the count "
             f"(`python -m replication.bench_jump losses`, code {code[:12]}):", "",
             "| K | seed | stage (stored) | IPOPT | " + " | ".join(f"jump {k}" for k in keys) + " |",
             "|---|---|---|---|" + "---|" * len(keys)]
    for r in rows:
        same = "same" if r["value"] == r["stored"] else f"stored {r['stored']:.5f}"
        lines.append(f"| {r['K']} | {r['seed']} | {r['value']:.5f} ({same}) | {r['ipopt']:.5f} | " + " | ".join(
            f"{r['jumps'][k]['kept']:.5f} ({'>=' if _ge(r['jumps'][k]['kept'], r['ipopt']) else '<'} IPOPT, "
            f"{r['jumps'][k]['wall_s']:.0f} s)" for k in keys) + " |")
    counts = [f"delta = {k}: {m['wins'] + sum(1 for r in rows if _ge(r['jumps'][k]['kept'], r['ipopt']))}/{m['layouts']}"
              for k in keys]
    return lines + ["", "With the jump (`objective_jump = delta`, from the stage's answer at `objective_jump = 0`), at or above IPOPT: "
                    + "; ".join(counts) + "."]


def _summary(rows: list[dict], value, wall) -> tuple[float, float, str, list[int]]:
    """Over the layouts: the wall against the stage's, the mean gain, the largest (seed) and the
    layouts gaining more than GAIN, for the value ``value(row)`` at extra wall ``wall(row)``."""
    gains = {r["seed"]: value(r) / r["value"] - 1.0 for r in rows}
    top = max(gains, key=gains.get)
    ratio = sum(r["wall_s"] + wall(r) for r in rows) / sum(r["wall_s"] for r in rows)
    return ratio, sum(gains.values()) / len(gains), f"{gains[top]:+.3%} ({top})", sorted(
        s for s, g in gains.items() if g > GAIN)


def render_block(data: dict) -> list[str]:
    m = data.get("layouts")
    lines = [BEGIN, "## Issue 24: the max-min jump (`objective_jump`), on held-out layouts", ""]
    if not m:
        return lines + ["Not measured yet: `python -m replication.bench_jump`.", END]
    rows = m["rows"]
    lines += [f"Measured {data.get('date', '?')} by `python -m replication.bench_jump` (results/bench/jump.json); "
              f"code {data.get('code', {}).get('layouts', '?')[:12]}; load average {data.get('load', '?')} at the end. "
              f"The patience bench's {len(rows)} layouts (K in {{2, 3, 4, 6, 8}}, N = {LAYOUT_SLOTS}, seeds "
              f"{rows[0]['seed']}-{rows[-1]['seed']}), used nowhere else, each solved under max-min as `tpc solve "
              "--objective max-min` runs it with `objective_jump = 0`; from that answer the jump "
              "(`tpc.schemes.objective_jump.jump`: a soft sum-rate phase with every UAV's target (1 + delta) times the "
              "answer's max-min value, then max-min; the better answer kept, so a gain is never negative) at each "
              f"delta, and as a control one more max-min loop from the same answer at `objective_patience = "
              f"{m['control_patience']}` (the stage's is {m['patience']}). Wall: the stage's plus the added run's, "
              "against the stage's.", "",
              "| run after the stage | wall against the stage's | mean gain | largest gain (seed) | "
              f"layouts gaining > {GAIN:.1%} | jump's own answer below the stage's |", "|---|---|---|---|---|---|"]
    for d in m["deltas"]:
        key = f"{d:g}"
        ratio, mean, top, up = _summary(rows, lambda r: r["jumps"][key]["kept"], lambda r: r["jumps"][key]["wall_s"])
        below = sum(1 for r in rows if r["jumps"][key]["value"] < r["value"])
        lines.append(f"| jump, delta = {key} | {ratio:.2f}x | {mean:+.3%} | {top} | "
                     f"{len(up)}{': ' + ', '.join(map(str, up)) if up else ''} | {below} |")
    ratio, mean, top, up = _summary(rows, lambda r: max(r["value"], r["control"]["value"]),
                                    lambda r: r["control"]["wall_s"])
    lines.append(f"| control: max-min at patience {m['control_patience']} | {ratio:.2f}x | {mean:+.3%} | {top} | "
                 f"{len(up)}{': ' + ', '.join(map(str, up)) if up else ''} | - |")
    keys = [f"{d:g}" for d in m["deltas"]]
    ratio, mean, top, up = _summary(rows, lambda r: max(r["jumps"][k]["kept"] for k in keys),
                                    lambda r: sum(r["jumps"][k]["wall_s"] for k in keys))
    lines.append(f"| every jump above, the best kept | {ratio:.2f}x | {mean:+.3%} | {top} | "
                 f"{len(up)}{': ' + ', '.join(map(str, up)) if up else ''} | - |")
    lines += ["", "Per layout (the stage's value; each run's value relative to it, before keeping the better):", "",
              "| K | seed | stage (start/horizon kept) | stage wall (s) | " + " | ".join(f"jump {k}" for k in keys)
              + " | control |", "|---|---|---|---|" + "---|" * (len(keys) + 1)]
    for r in rows:
        rel = [f"{r['jumps'][k]['value'] / r['value'] - 1:+.3%}" for k in keys]
        lines.append(f"| {r['K']} | {r['seed']} | {r['value']:.5f} ({r['kept']}) | {r['wall_s']:.1f} | "
                     + " | ".join(rel) + f" | {r['control']['value'] / r['value'] - 1:+.3%} |")
    lines += ["", "These layouts choose the setting; BENCHMARKS.md's issue-24 objectives block measures the "
              "default of the code it names against IPOPT on its own 20 layouts."]
    if data.get("losses"):
        lines += losses_lines(data["losses"], data.get("code", {}).get("losses", "?"))
    return lines + [END]


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
strip, carried_block, write_document = BLOCK.strip, BLOCK.carried, BLOCK.write_document


def main() -> None:
    blocks.run_sections("bench_jump", JSON, {"layouts": measure, "losses": losses}, write_document, sys.argv[1:])
    print("bench_jump: wrote results/bench/jump.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
