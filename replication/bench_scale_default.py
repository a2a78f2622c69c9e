"""Issue 26, item 5 (the scale targets at DEFAULT settings): the K = 16, 32 and 64 layouts end to
end with ``Settings()`` (no ``--set``, no preset), written to results/bench/issue26-scale.json and
rendered into BENCHMARKS.md's "Issue 26: scale at default settings" block.

    python -m replication.bench_scale_default [SECTION ...]   # without arguments: every size, not the re-runs
    python -m replication.bench_scale_default render          # re-render the block from the JSON

Sections (each keeps the others' numbers already in the JSON; each run in a child process of its
own session with a time budget, :data:`BUDGET_S`):
- k16, k32, k64: two layouts of each size, both solved with the default settings: the bench
  layout of replication/bench_scale.py (``random_scenario``: BSs uniform in a square whose corner
  holds the starts) and a layout of the second family, :func:`one_side_scenario` (the BSs in a
  band on one side of the starts), with the same K, N and square side.

Each row records its wall, its CPU time (this process and its worker processes), S-bar, the checker's verdict, peak RSS, the load average before and
after (``os.getloadavg``: the machine is shared), the usable cores (tpc.run.cores.usable_cores)
and the settings the default resolved to at that K (hover candidates, flight mode, workers),
against the ``swarm`` preset's. The targets (issue 26): <= 60 s at K = 16, <= 120 s at K = 32,
<= 15 min at K = 64, S-bar within 0.3 % of the large-swarm figures or higher; the large-swarm
figures of the bench layouts are read from BENCHMARKS.md's issue-16 block when the row is measured
(and stored with it).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

import numpy as np

from replication import blocks
from replication.bench import OUT, random_scenario
from replication.common import REPO, seed_scenario
from tpc.model.scenario import Scenario

JSON = OUT / "issue26-scale.json"
BEGIN = "<!-- issue-26 scale at default settings: begin (replication/bench_scale_default.py) -->"
END = "<!-- issue-26 scale at default settings: end -->"

#: (K, N, BS square side in metres) of each section: bench_scale's K = 16, 32 and 64 layouts.
SIZES = {"k16": (16, 401, 1200.0), "k32": (32, 401, 1200.0), "k64": (64, 201, 600.0)}
#: The seed of both families' draws (bench_scale's layouts use 3).
SEED = 3
#: Wall-clock targets (s) and the S-bar tolerance against the large-swarm figures (relative).
TARGET_S = {16: 60.0, 32: 120.0, 64: 900.0}
SBAR_TOL = 3e-3
#: Time budget of one run (s): past it the run is stopped and recorded as such.
BUDGET_S = {16: 600.0, 32: 1200.0, 64: 1500.0}
#: Where BENCHMARKS.md's issue-16 block gives the large-swarm S-bar of each bench layout.
_SWARM_PATTERNS = {
    16: r"large-swarm settings: (\d+) s, S-bar (\d+\.\d+)",
    32: r"\| K=32, N=401 end to end[^|]*\| [^|]*?: (\d+) s, [^|]*?S-bar (\d+\.\d+)",
    64: r"\| K=64, N=201 checked result[^|]*\| [^|]*?: (\d+) s, [^|]*?S-bar (\d+\.\d+)",
}


def one_side_scenario(K: int, slots: int, seed: int, side_m: float = 1200.0, name: str | None = None) -> Scenario:
    """The second family: the starts as in :func:`replication.bench.random_scenario` (a 30 m grid
    at 100 m from the origin), the K BSs uniform in a band on one side of them: x in
    [side_m / 2, side_m], y within side_m / 4 of the starts' centre line. Seeded, deterministic;
    every UAV flies the same way, so paths cross and crowd more than in the bench layout."""
    rng = np.random.default_rng([seed, 26])
    base = seed_scenario()
    cols = int(np.ceil(np.sqrt(K)))
    starts = [[30.0 * (k % cols), 30.0 * (k // cols), 100.0] for k in range(K)]
    centre_y = 15.0 * (int(np.ceil(K / cols)) - 1)
    bss = np.column_stack([rng.uniform(side_m / 2, side_m, K),
                           centre_y + rng.uniform(-side_m / 4, side_m / 4, K), np.zeros(K)]).tolist()
    return base.replace(name=name or f"one-side-k{K}-n{slots}-s{seed}", slots=slots, uav_start_m=starts, bs_m=bss)


def layout(family: str, K: int, slots: int, side_m: float) -> Scenario:
    """The layout of ``family`` ("bench" or "one-side") at this size."""
    if family == "bench":
        return random_scenario(K, slots, SEED, side_m=side_m)
    return one_side_scenario(K, slots, SEED, side_m=side_m)


def resolved(K: int, values: dict | None = None) -> dict:
    """What the settings ``values`` (None: the defaults) resolve to at K UAVs on this machine:
    hover candidates, flight mode and the worker counts (tpc.run.cores.usable_cores for 0)."""
    from tpc.run.cores import resolved_workers
    from tpc.model.settings import Settings, hover_candidates_for

    st = Settings(**(values or {}))
    mode = st.flight_mode if st.flight_mode != "auto" else ("parallel" if K >= st.parallel_min_k else "whole")
    return {"hover_candidates": hover_candidates_for(st, K), "flight_mode": mode,
            "parallel_workers": resolved_workers(st.parallel_workers),
            "segment_workers": resolved_workers(st.segment_workers)}


def run_here(family: str, K: int, slots: int, side_m: float) -> dict:
    """One end-to-end solve with the default settings, in this process."""
    from replication.bench_scale import _peak_rss_mib
    from tpc.run.cores import usable_cores
    from tpc.schemes.pipeline import solve
    from tpc.model.settings import Settings

    import resource

    def cpu() -> float:  # this process and its finished children (the worker processes)
        return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                      resource.getrusage(resource.RUSAGE_CHILDREN)))

    sc = layout(family, K, slots, side_m)
    t0, c0 = time.perf_counter(), cpu()
    sol = solve(sc, Settings())
    wall, cpu_s = time.perf_counter() - t0, cpu() - c0
    return {"family": family, "K": K, "N": slots, "side_m": side_m, "name": sc.name, "wall_s": wall,
            "cpu_s": cpu_s,
            "sbar": sol.average_sum_rate_bps_hz, "m": sol.m, "feasible": bool(sol.check.ok),
            "stage_wall_s": {k: v.wall_time_s for k, v in sol.stages.items()},
            "candidates": len(sol.stages["candidates"].info.table) if "candidates" in sol.stages else None,
            "peak_rss_mib": _peak_rss_mib(), "usable_cores": usable_cores()}


def _budgeted(family: str, K: int, slots: int, side_m: float) -> dict:
    """:func:`run_here` in a child process in its own session, stopped after ``BUDGET_S[K]``."""
    import signal

    args = json.dumps([family, K, slots, side_m])
    cmd = [sys.executable, "-c", "import json, sys, replication.bench_scale_default as b; from tpc.core.durable import "
           f"jsonable; print(json.dumps(jsonable(b.run_here(*json.loads(sys.argv[1])))))", args]
    load0 = [round(v, 2) for v in os.getloadavg()]
    child = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, _ = child.communicate(timeout=BUDGET_S[K])
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
        out = None
    except BaseException:
        os.killpg(child.pid, signal.SIGKILL)
        raise
    row = {"family": family, "K": K, "N": slots, "side_m": side_m, "timed_out_s": BUDGET_S[K]} if out is None else None
    if row is None:
        if child.returncode != 0:
            raise RuntimeError(f"bench_scale_default {family} K={K}: the run failed (exit {child.returncode})")
        row = json.loads(out.strip().splitlines()[-1])
    row["load_before"], row["load_after"] = load0, [round(v, 2) for v in os.getloadavg()]
    row["resolved"], row["swarm_resolved"] = resolved(K), resolved(K, _swarm())
    return row


def _swarm() -> dict:
    from tpc.model.settings import PRESETS

    return dict(PRESETS["swarm"])


def swarm_rows(doc: str) -> dict[int, dict]:
    """The large-swarm runs of the bench layouts in BENCHMARKS.md's issue-16 block: K -> wall (s,
    as rendered there) and S-bar."""
    from replication.bench_scale import BEGIN as B16, END as E16

    if B16 not in doc or E16 not in doc:
        return {}
    block = doc[doc.index(B16):doc.index(E16)]
    out = {}
    for K, pattern in _SWARM_PATTERNS.items():
        m = re.search(pattern, block)
        if m:
            out[K] = {"wall_s": float(m.group(1)), "sbar": float(m.group(2))}
    return out


def swarm_figures(doc: str) -> dict[int, float]:
    """The large-swarm S-bar of each bench layout (K -> S-bar) in BENCHMARKS.md's issue-16 block."""
    return {K: r["sbar"] for K, r in swarm_rows(doc).items()}


def large_swarm() -> dict:
    """The section ``large_swarm``: :func:`swarm_rows` of the current BENCHMARKS.md (what the
    rows are held against; the issue-16 block's own date and commit are in its JSON)."""
    doc = (REPO / "BENCHMARKS.md").read_text() if (REPO / "BENCHMARKS.md").is_file() else ""
    return {str(K): r for K, r in swarm_rows(doc).items()}


FAMILIES = ("bench", "one-side")


def _section(key: str, families: tuple[str, ...] = FAMILIES):
    K, slots, side_m = SIZES[key]

    def run() -> dict:
        doc = (REPO / "BENCHMARKS.md").read_text() if (REPO / "BENCHMARKS.md").is_file() else ""
        rows = {}
        for family in families:
            rows[family] = _budgeted(family, K, slots, side_m)
            r = rows[family]
            print(f"  {key} {family}: " + (f"{r['wall_s']:.0f} s, S-bar {r['sbar']:.4f}" if "wall_s" in r
                                           else f"stopped after {r['timed_out_s']:.0f} s"), flush=True)
        return {"rows": rows, "swarm_sbar_bench": swarm_figures(doc).get(K)}

    run.__doc__ = f"K = {K}, N = {slots}: both families with the default settings."
    return run


#: ``k16`` ... : both families; ``k16-bench``, ``k16-one-side`` ...: one (a re-run that replaces
#: that family's row of the size's section in the block).
SECTIONS = {**{key: _section(key) for key in SIZES},
            **{f"{key}-{fam}": _section(key, (fam,)) for key in SIZES for fam in FAMILIES},
            "large_swarm": large_swarm}


def _row_text(r: dict, K: int, ref: float | None, ref_wall: float | None = None) -> tuple[str, str, str]:
    """(measured, met, distance and reason) of one run; ``ref``/``ref_wall``: the large-swarm S-bar
    and wall of the same layout (None: none)."""
    target = TARGET_S[K]
    if "timed_out_s" in r:
        return (f"not finished within {r['timed_out_s']:.0f} s (stopped)", "no",
                f"at least {r['timed_out_s'] / target:.1f}x the time; {_load_text(r)}")
    same = r["resolved"] == r["swarm_resolved"]
    d = None if ref is None else (r["sbar"] / ref - 1.0) * 100.0
    cpu = f" ({r['cpu_s']:.0f} s CPU)" if "cpu_s" in r else ""
    vs = "" if d is None else (f" (large-swarm: {ref:.4f}, the same to 4 decimals)" if abs(d) < 5e-5 * 100
                               else f" ({d:+.2f}% vs large-swarm {ref:.4f})")
    text = (f"{r['wall_s']:.0f} s{cpu}, S-bar {r['sbar']:.4f}" + vs
            + f", m = {r['m']}, {r['peak_rss_mib']:.0f} MiB, "
            + ("checked feasible" if r["feasible"] else "NOT feasible"))
    fast = r["wall_s"] <= target
    good = d is None or d >= -100.0 * SBAR_TOL
    reasons = []
    if not fast:
        reasons.append(f"{r['wall_s'] - target:.0f} s over ({r['wall_s'] / target:.1f}x); {_load_text(r)}"
                       + (f"; its {r['cpu_s']:.0f} s of CPU on {r['usable_cores']} usable cores need at least "
                          f"{r['cpu_s'] / r['usable_cores']:.0f} s of wall even on an idle machine" if "cpu_s" in r else "")
                       + (f"; the same settings took {ref_wall:.0f} s on this layout in the issue-16 block"
                          if ref_wall is not None else "")
                       + "; stage walls: " + ", ".join(f"{k} {v:.0f} s" for k, v in r["stage_wall_s"].items()))
    if not good:
        reasons.append(f"S-bar {d:+.2f}%, {-100.0 * SBAR_TOL - d:.2f} points below the bound")
    if d is None:
        reasons.append("no earlier large-swarm figure for this layout; the default resolved to the swarm "
                       "preset's settings" if same else "no earlier large-swarm figure for this layout")
    met = "yes" if fast and good and r["feasible"] and d is not None else ("no" if not (fast and good) else "time: yes")
    return text, met, "; ".join(reasons)


def _load_text(r: dict) -> str:
    """The load the run saw, in words."""
    cores = r.get("usable_cores") or 2
    worst = max(r["load_before"][0], r["load_after"][0])
    return (f"load average {r['load_before'][0]:.1f} before, {r['load_after'][0]:.1f} after on {cores} usable "
            f"cores (up to {worst / cores:.1f} runnable jobs per core: the machine was shared)")


def render_block(data: dict) -> list[str]:
    """The "Issue 26: scale at default settings" block (between the BEGIN/END markers)."""
    from tpc.model.settings import PRESETS

    L = [BEGIN, "## Issue 26: scale at default settings", "",
         "Generated by `python -m replication.bench_scale_default` from results/bench/issue26-scale.json. "
         "Every run is `Settings()`: no `--set`, no preset; each in a fresh process. `bench`: the layout of "
         "the issue-16 block (replication/bench_scale.py, BSs uniform in a square at the starts' corner); "
         "`one-side`: the second family (replication/bench_scale_default.one_side_scenario, the BSs in a band "
         "on one side of the starts), same K, N and side, seed 3. The large-swarm figure is the issue-16 "
         "block's S-bar of the same bench layout with the swarm preset ("
         + ", ".join(f"{k} = {v}" for k, v in PRESETS["swarm"].items()) + ") when the row was measured. "
         "Load: the 1-minute load average before and after the run (2 usable cores shared with other jobs); "
         "CPU: the solve's process and its worker processes, user + system.", "",
         "| K, N | layout | target | measured (default settings) | met | resolved settings (= swarm preset?) | "
         "load before / after | distance and reason where not met |",
         "|---|---|---|---|---|---|---|---|"]
    for key in SIZES:
        sec = data.get(key)
        for fam in FAMILIES:  # a one-family re-run replaces that row
            again = data.get(f"{key}-{fam}")
            if again:
                sec = {"rows": {**(sec or {}).get("rows", {}), **again["rows"]},
                       "swarm_sbar_bench": (sec or {}).get("swarm_sbar_bench") or again.get("swarm_sbar_bench")}
        K, slots, _ = SIZES[key]
        target = f"<= {TARGET_S[K]:.0f} s" if TARGET_S[K] < 600 else f"<= {TARGET_S[K] / 60:.0f} min"
        if not sec:
            L.append(f"| {K}, {slots} | both | {target} | not measured | no | | | not run in the time available "
                     f"(`python -m replication.bench_scale_default {key}`) |")
            continue
        swarm = (data.get("large_swarm") or {}).get(str(K), {})
        for family, r in sec["rows"].items():
            ref = (sec.get("swarm_sbar_bench") or swarm.get("sbar")) if family == "bench" else None
            ref_wall = swarm.get("wall_s") if family == "bench" else None
            text, met, why = _row_text(r, K, ref, ref_wall)
            res = r["resolved"]
            res_text = (f"{res['hover_candidates']} candidate(s), {res['flight_mode']}, parallel_workers "
                        f"{res['parallel_workers']} ({'yes' if res == r['swarm_resolved'] else 'no'})")
            L.append(f"| {K}, {slots} | {family} | {target}, S-bar >= -{100 * SBAR_TOL:.1f}% | {text} | {met} | "
                     f"{res_text} | {r['load_before'][0]:.1f} / {r['load_after'][0]:.1f} | {why} |")
    L += ["", "`time: yes`: within the time target; no earlier large-swarm figure to hold the S-bar against "
          "(the default resolved to the swarm preset's settings, so its S-bar is the swarm preset's: results do "
          "not depend on the worker count).", END]
    return L


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
carried_block, write_document = BLOCK.carried, BLOCK.write_document


#: What a run without arguments measures: each size (both families) and the large-swarm figures; the
#: one-family sections are re-runs, measured only when named.
DEFAULT_SECTIONS = (*SIZES, "large_swarm")


def _call(name: str, fn, save):
    """Run section ``name``; a size measured whole supersedes its older one-family re-runs (their
    entries are cleared, so that the block renders the new rows)."""
    value = fn()
    if name in SIZES:
        for fam in FAMILIES:
            save(f"{name}-{fam}", None)
    return value


def main() -> None:
    blocks.run_sections("bench_scale_default", JSON, SECTIONS, write_document,
                        sys.argv[1:] or list(DEFAULT_SECTIONS), _call)
    print("bench_scale_default: wrote results/bench/issue26-scale.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
