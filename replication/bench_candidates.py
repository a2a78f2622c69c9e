"""Issue 26, item 2 (cheaper candidates) measurements: what each hover candidate of the default
scheme is worth at each of its stages, and what early pruning (setting ``candidate_prune``)
saves and loses, written to results/bench/candidates.json and rendered into BENCHMARKS.md's
"Issue 26: hover-candidate pruning" block.

    python -m replication.bench_candidates [SECTION ...]   # all sections without arguments
    python -m replication.bench_candidates render          # re-render the block from the JSON

Section ``layouts``: seed-k4, the 20 quality layouts (:data:`replication.bench_quality.LAYOUTS`,
N = 201, seeds 9001-9020) and the 20 objectives layouts (:data:`replication.bench_objectives.LAYOUTS`,
N = 81, seeds 24001-24020), each solved twice in a row by the default scheme: every candidate
finished (``candidate_prune = inf``, the default) and with the rule at :data:`PRUNE_RULE`,
the order alternating from layout to layout. Per candidate of the full run: the hover rate, m, the
S-bar (exact checker) after its first flight loop, after the detour rounds and after the refinement,
and which one is chosen; per layout: both runs' S-bar and wall, and the candidates the rule dropped.
"""

from __future__ import annotations

import hashlib
import math
import sys
import time

import numpy as np

from replication import blocks
from replication.common import REPO, seed_scenario

OUT = blocks.DATA
JSON = OUT / "candidates.json"
BEGIN = "<!-- issue-26 candidates: begin -->"
END = "<!-- issue-26 candidates: end -->"
#: The issue's quality bar: every layout's S-bar with the rule on >= the full run's within this (relative).
REL_LOSS = 1e-4


def _cases(families=("seed-k4", "quality", "objectives")):
    from replication import bench_objectives, bench_quality
    from replication.bench import random_scenario

    if "seed-k4" in families:
        yield "seed-k4", "seed-k4", None, seed_scenario()
    if "quality" in families:
        for K, seed in bench_quality.LAYOUTS:
            yield "quality", K, seed, random_scenario(K, bench_quality.LAYOUT_SLOTS, seed)
    if "objectives" in families:
        for K, seed in bench_objectives.LAYOUTS:
            yield "objectives", K, seed, random_scenario(K, bench_objectives.LAYOUT_SLOTS, seed)


def _cpu_s() -> float:
    """CPU seconds of this process and of its ended children (the candidates' workers are joined
    when their pool closes, at the end of each solve)."""
    import resource

    return sum(resource.getrusage(who).ru_utime + resource.getrusage(who).ru_stime
               for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))


def _run(sc, settings) -> dict:
    from tpc.schemes.pipeline import solve

    cpu0 = _cpu_s()
    t0 = time.perf_counter()
    sol = solve(sc, settings)
    wall = time.perf_counter() - t0
    cpu = _cpu_s() - cpu0
    info = sol.stages["candidates"].info
    return {"sbar": float(sol.average_sum_rate_bps_hz), "ok": bool(sol.check.ok), "wall_s": wall, "cpu_s": cpu,
            "chosen": info.chosen, "digest": hashlib.sha256(sol.q.tobytes() + sol.p.tobytes()).hexdigest()[:16],
            "candidates": [{"candidate": r.candidate, "on": r.on, "hover_sbar": r.hover_sum_rate_bps_hz,
                            "m": r.m, "ok": r.ok, "error": r.error, "flight_sbar": r.flight_sbar_bps_hz,
                            "assembled_sbar": r.assembled_sbar_bps_hz, "sbar": r.sbar_bps_hz,
                            "refined": r.refined, "pruned": r.pruned, "times_s": r.times_s} for r in info.table]}


#: The rule measured: candidate_prune's default until the fairness sweep showed what it drops on the
#: 100 sweep layouts (REPLICATION.md, sweep prune-k4); the default is now inf.
PRUNE_RULE = 0.025


def layouts(save=None, families=("seed-k4", "quality", "objectives")) -> list[dict]:
    """Every case of ``families`` solved both ways (module docstring), one row each."""
    from tpc.model.settings import Settings

    rule = PRUNE_RULE
    rows = []
    for i, (family, K, seed, sc) in enumerate(_cases(families)):
        row = {"family": family, "K": K, "seed": seed, "slots": sc.slots, "rule": rule}
        order = ("full", "pruned") if i % 2 == 0 else ("pruned", "full")
        for name in order:
            row[name] = _run(sc, Settings(candidate_prune=math.inf if name == "full" else rule))
        row["identical"] = row["full"]["digest"] == row["pruned"]["digest"]
        rows.append(row)
        if save is not None:
            save(rows)
        print(f"  {family} K={K} seed={seed}: full {row['full']['sbar']:.6f} ({row['full']['wall_s']:.1f} s, "
              f"chosen {row['full']['chosen']}), pruned {row['pruned']['sbar']:.6f} "
              f"({row['pruned']['wall_s']:.1f} s, finished "
              f"{sum(not c['pruned'] for c in row['pruned']['candidates'])})", flush=True)
    return rows


def objectives(save=None) -> list[dict]:
    """The objectives layouts alone (a run of its own, e.g. beside a ``layouts`` run stopped after
    the quality layouts; :func:`rows` takes each layout once, from ``layouts`` first)."""
    return layouts(save, families=("objectives",))


SECTIONS = {"layouts": layouts, "objectives": objectives}


def rows_of(data: dict) -> list[dict]:
    """The measured rows: section ``layouts``, then the ``objectives`` rows it does not have."""
    rows = list(data.get("layouts") or [])
    have = {(r["family"], r["seed"]) for r in rows}
    return rows + [r for r in data.get("objectives") or [] if (r["family"], r["seed"]) not in have]


# --- rendering: every number from the stored JSON -----------------------------------------------


def _f(v, spec=".4f") -> str:
    return "-" if not isinstance(v, (int, float)) or not np.isfinite(v) else format(v, spec)


def _rel(a, b) -> float:
    return (a - b) / abs(b)


def third_gain(row: dict) -> float | None:
    """Relative gain of candidate 3's final S-bar over the best of candidates 1 and 2 (full run),
    0 when it does not beat them, None when there is no third candidate."""
    c = row["full"]["candidates"]
    if len(c) < 3:
        return None
    first = max((x["sbar"] for x in c[:2] if x["sbar"] is not None), default=None)
    if c[2]["sbar"] is None:
        return 0.0
    if first is None:
        return math.inf
    return max(0.0, _rel(c[2]["sbar"], first))


def needed_margin(row: dict) -> float:
    """The smallest candidate_prune that keeps the full run's chosen candidate: its S-bar after the
    first flight loop below the best one's there, relative (0 when it was the best there)."""
    c = row["full"]["candidates"]
    flights = [x["flight_sbar"] for x in c if x["flight_sbar"] is not None]
    mine = c[row["full"]["chosen"] - 1]["flight_sbar"]
    best = max(flights)
    return max(0.0, (best - mine) / abs(best))


def render_block(data: dict) -> list[str]:
    rows = rows_of(data)
    lines = [BEGIN, "## Issue 26: hover-candidate pruning (`candidate_prune`)", ""]
    if not rows:
        return lines + ["Not measured yet (`python -m replication.bench_candidates`).", "", END]
    rule = rows[0]["rule"]
    codes = ", ".join(f"{name} at {c[:12]}{'-dirty' if c.endswith('-dirty') else ''}"
                      for name, c in data.get("code", {}).items() if name in SECTIONS and data.get(name))
    lines += [f"Measured {data.get('date', '?')} on 2 shared cores by `python -m replication.bench_candidates` "
              f"(results/bench/candidates.json); code: {codes or 'not recorded'}; "
              f"load average {data.get('load', '?')}. Each layout solved twice in a row by the default scheme "
              f"(3 hover candidates on the default workers): every candidate finished (`candidate_prune = inf`) and "
              f"with the rule at `candidate_prune = {rule:g}`, the order alternating. S-bar per candidate of the "
              "full run, exact checker: after its first flight loop (the pruning point), after the detour rounds, "
              "after the refinement; * = chosen, x = dropped by the rule.", "",
              "| layout | K | candidate: on pattern, hover rate, m | first flight loop | after detours | after refinement | "
              "3rd over best of 1-2 | S-bar full / rule | wall full / rule (s) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        full, pr = row["full"], row["pruned"]
        dropped = {c["candidate"] for c in pr["candidates"] if c["pruned"]}
        cells = []
        for key in ("flight_sbar", "assembled_sbar", "sbar"):
            cells.append(" / ".join(f"{_f(c[key])}{'*' if c['candidate'] == full['chosen'] else ''}"
                                    f"{'x' if c['candidate'] in dropped else ''}" for c in full["candidates"]))
        desc = "; ".join(f"{c['candidate']}: {''.join(map(str, c['on']))}, {_f(c['hover_sbar'], '.3f')}, {c['m']}"
                         for c in full["candidates"])
        g = third_gain(row)
        name = row["family"] if row["seed"] is None else f"{row['family']} {row['seed']}"
        lines.append(f"| {name} | {row['K']} | {desc} | {cells[0]} | {cells[1]} | {cells[2]} | "
                     f"{'-' if g is None else f'{100 * g:+.3f}%'} | {full['sbar']:.6f} / {pr['sbar']:.6f} | "
                     f"{full['wall_s']:.1f} / {pr['wall_s']:.1f} |")
    lines.append("")
    lines += [f"{note}" for note in data.get("notes", [])] + ([""] if data.get("notes") else [])
    # the summary, every figure from the rows
    n = len(rows)
    chosen = [row["full"]["chosen"] for row in rows]
    gains = [g for g in (third_gain(r) for r in rows) if g is not None]
    wins3 = [g for r, g in zip(rows, (third_gain(r) for r in rows)) if g and r["full"]["chosen"] == 3]
    need = [needed_margin(r) for r in rows]
    losses = [_rel(r["pruned"]["sbar"], r["full"]["sbar"]) for r in rows]
    worst = min(losses)
    finished = sum(sum(not c["pruned"] for c in r["pruned"]["candidates"]) for r in rows)
    total = sum(len(r["pruned"]["candidates"]) for r in rows)
    shared = sum(sum(c["pruned"].startswith("same flight") for c in r["pruned"]["candidates"]) for r in rows)
    kept_choice = sum(r["pruned"]["chosen"] == r["full"]["chosen"] for r in rows)
    identical = sum(bool(r["identical"]) for r in rows)
    ok = sum(r["full"]["ok"] and r["pruned"]["ok"] for r in rows)

    def work(run: dict) -> float:
        return sum(sum(c.get("times_s", {}).values()) for c in run["candidates"])

    def works(sel):
        if not any(sel(r) for r in rows):
            return "not measured"
        f = sum(work(r["full"]) for r in rows if sel(r))
        p = sum(work(r["pruned"]) for r in rows if sel(r))
        return f"{p:.1f} s / {f:.1f} s = {p / max(f, 1e-9):.2f}"

    def walls(sel):
        if not any(sel(r) for r in rows):
            return "not measured"
        f = sum(r["full"]["wall_s"] for r in rows if sel(r))
        p = sum(r["pruned"]["wall_s"] for r in rows if sel(r))
        return f"{p:.1f} s / {f:.1f} s = {p / max(f, 1e-9):.2f}"

    lines += [f"Chosen candidate in the full runs: 1 on {chosen.count(1)}, 2 on {chosen.count(2)}, 3 on "
              f"{chosen.count(3)} of {n}. The third candidate's final S-bar beat the best of the first two on "
              f"{sum(g > 0 for g in gains)} of {len(gains)} layouts with three candidates, by "
              + (f"median {100 * float(np.median(wins3)):.4f}%, at most {100 * max(wins3):.4f}%"
                 if wins3 else "nothing") + " (relative).",
              "",
              f"The margin each layout needs (how far below the best first-loop S-bar the chosen candidate's "
              f"was): 0 on {sum(v == 0 for v in need)} of {n}, at most {100 * max(need):.3f}% "
              f"({rows[int(np.argmax(need))]['family']} {rows[int(np.argmax(need))]['seed'] or ''}). "
              f"With `candidate_prune = {rule:g}`: {finished} of {total} candidates finished"
              f"{f' ({shared} shared with an identical flight)' if shared else ''}; the full run's choice kept on "
              f"{kept_choice} of {n}; S-bar with the rule against the full run: worst {worst:+.1e} relative "
              f"({'within' if worst >= -REL_LOSS else 'NOT within'} the issue's {REL_LOSS:g} relative on every "
              f"layout), the same trajectory on {identical} of {n}; both checked feasible on {ok} of {n}.",
              "",
              f"Wall with the rule / without, same run: seed-k4 {walls(lambda r: r['family'] == 'seed-k4')}; "
              f"quality layouts (N = 201) {walls(lambda r: r['family'] == 'quality')}; objectives layouts (N = 81) "
              f"{walls(lambda r: r['family'] == 'objectives')}; the {sum(r['family'] != 'seed-k4' for r in rows)} layouts "
              f"{walls(lambda r: r['family'] != 'seed-k4')}. Rows where both runs finished the same candidates differ "
              "only by the machine's load (shared, noisy): the saving is in the rows where the rule dropped one "
              f"({sum(any(c['pruned'] for c in r['pruned']['candidates']) for r in rows)} of {n}: "
              f"{walls(lambda r: any(c['pruned'] for c in r['pruned']['candidates']))}). On a machine this loaded "
              f"(load average {data.get('load', '?')} on 2 cores) fewer runnable processes also get less CPU, so the "
              "candidates' own work tells more: the sum of every candidate's stage seconds in its worker, with the "
              f"rule / without: seed-k4 {works(lambda r: r['family'] == 'seed-k4')}; the "
              f"{sum(r['family'] != 'seed-k4' for r in rows)} layouts {works(lambda r: r['family'] != 'seed-k4')}.",
              "", END]
    return lines


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
strip, carried_block, write_document = BLOCK.strip, BLOCK.carried, BLOCK.write_document


def main() -> None:
    def call(name, fn, save):
        return fn(lambda rows: save(name, rows))

    blocks.run_sections("bench_candidates", JSON, SECTIONS, write_document, sys.argv[1:], call)
    print("bench_candidates: wrote results/bench/candidates.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
