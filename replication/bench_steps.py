"""Issue 26, item 3 (cheaper SCA steps) measurements: each change on seed-k4 and on the 20 layouts
of the solution-quality table (replication/bench_quality.py), side by side in one run, written to
results/bench/steps.json and rendered into BENCHMARKS.md's "issue-26 steps" block.

    python -m replication.bench_steps [SECTION ...]   # all sections without arguments
    python -m replication.bench_steps render          # re-render the block from the JSON

Sections (each keeps the other's numbers already in the JSON):
- seed_k4: seed-k4, the default scheme (``joint``) under every configuration of :data:`CONFIGS`;
- quality: the 20 quality layouts (random_scenario(K, 201, seed), seeds 9001-9020) likewise.

Every configuration runs in a fresh process (one solve, ``candidate_workers = 1``: every convex
step in that process, where it is counted), one after the other for each case, so the load is
shared alike. ``today`` is the code of :data:`BASE_COMMIT` (exported from git into a temporary
directory and put first on the path); the others are this tree's code with the settings shown.
Per run: wall (the solve alone, imports excluded), Clarabel's solve time summed over every
attempt, interior-point iterations per attempt, the number of rate and FPP attempts, S-bar and
the exact checker's verdict.
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file (a worker of another tree's code): the tree's root on the path
    sys.path.append(str(Path(__file__).resolve().parents[1]))

from replication import blocks  # noqa: E402
from replication.common import REPO  # noqa: E402

OUT = blocks.DATA
JSON = OUT / "steps.json"
BEGIN = "<!-- issue-26 steps: begin -->"
END = "<!-- issue-26 steps: end -->"
#: The code the changes are measured against (the branch point of issue 26's item 3).
BASE_COMMIT = "1b019af6378bac05d2e6299180ef63d7ac1b62d6"
#: name -> (what it is, settings on top of the default; None: the code of BASE_COMMIT, default settings).
CONFIGS: dict[str, tuple[str, dict | None]] = {
    "today": ("the code before item 3 (BASE_COMMIT), default settings", None),
    "power": ("the power pass's polish with its moving slots packed (change 1; bit-identical, so S-bar is "
              "today's)",
              {"solver_tol_early": 0.0, "solver_reuse": False}),
    "inexact": ("change 1 + solver tolerance tied to the SCA's progress (change 2)",
                {"solver_tol_early": 1e-5, "solver_reuse": False}),
    "reuse": ("changes 1 + 2 + Clarabel's factorisation reused across SCA steps (change 3)",
              {"solver_tol_early": 1e-5, "solver_reuse": True}),
    "inexact-1e-6": ("change 2 with solver_tol_early = 1e-6 (the probe section only)",
                     {"solver_tol_early": 1e-6, "solver_reuse": False}),
}
#: The issue's quality rules: seed-k4's S-bar >= SEED_K4_FLOOR, every layout >= today's within REL_TIE.
SEED_K4_FLOOR = 11.944866 - 1e-6
#: Configurations of the probe section alone (not in the main table's rules).
PROBE_ONLY = ("inexact-1e-6",)
REL_TIE = 1e-4


def _measure(case: dict, settings: dict) -> dict:
    """One solve of ``case`` ({"scenario": "seed-k4"} or {"K", "seed"}) in this process, every
    solver attempt counted (:func:`tpc.conic.step_solver._run_attempt` wrapped)."""
    import tpc
    from tpc.conic import step_solver
    from tpc.schemes.pipeline import solve
    from tpc.model.settings import Settings

    if case.get("scenario") == "seed-k4":
        from replication.common import seed_scenario

        sc = seed_scenario()
    else:
        from replication.bench import random_scenario
        from replication.bench_quality import LAYOUT_SLOTS

        sc = random_scenario(case["K"], LAYOUT_SLOTS, case["seed"])
    counts = {"rate": [0, 0, 0.0], "fpp": [0, 0, 0.0]}  # attempts, IPM iterations, solve s
    inner = step_solver._run_attempt

    def counted(desc, attempt):
        res = inner(desc, attempt)
        c = counts[desc.kind]
        c[0] += 1
        c[1] += int(res.iterations or 0)
        c[2] += float(res.solve_time_s)
        return res

    step_solver._run_attempt = counted
    st = Settings(candidate_workers=1, **settings)
    t0 = time.perf_counter()
    sol = solve(sc, st)
    wall = time.perf_counter() - t0
    n = counts["rate"][0] + counts["fpp"][0]
    return {"sbar": float(sol.average_sum_rate_bps_hz), "ok": bool(sol.check.ok), "wall_s": wall,
            "solver_s": counts["rate"][2] + counts["fpp"][2], "attempts": n,
            "rate_attempts": counts["rate"][0], "fpp_attempts": counts["fpp"][0],
            "ipm_per_attempt": (counts["rate"][1] + counts["fpp"][1]) / max(n, 1),
            "ipm_per_rate_attempt": counts["rate"][1] / max(counts["rate"][0], 1),
            "code": str(Path(tpc.__file__).resolve().parents[1])}


def _base_tree() -> Path:
    """BASE_COMMIT's files in a temporary directory (made once per run)."""
    global _BASE
    if _BASE is None:
        _BASE = Path(tempfile.mkdtemp(prefix="tpc-bench-steps-"))
        atexit.register(shutil.rmtree, _BASE, True)  # removed when the run ends
        archive = subprocess.run(["git", "-C", str(REPO), "archive", BASE_COMMIT], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", str(_BASE)], input=archive.stdout, check=True)
    return _BASE


_BASE: Path | None = None


def _run(case: dict, config: str) -> dict:
    """``case`` under ``config`` in a fresh process (this file as a worker, on that config's code)."""
    settings = CONFIGS[config][1]
    env = dict(os.environ)
    if settings is None:
        env["PYTHONPATH"] = str(_base_tree())
        settings = {}
    else:
        env["PYTHONPATH"] = str(REPO)
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", json.dumps(case),
                          json.dumps(settings)], env=env, capture_output=True, text=True)
    if out.returncode != 0:
        return {"error": (out.stderr.strip().splitlines() or ["?"])[-1][:300]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cases(cases: list[dict], configs: tuple[str, ...], label, save=None, name: str = "") -> dict:
    """Every case under every configuration, the configurations one after the other per case; with
    ``save``, the section is saved after each case (a long run keeps what it measured)."""
    out = {"rows": [], "of": len(cases), "configs": {c: {"what": CONFIGS[c][0], "settings": CONFIGS[c][1]}
                                                     for c in configs}}
    for case in cases:
        row = dict(case)
        for config in configs:
            row[config] = _run(case, config)
        print(f"  {label(case)}: " + ", ".join(
            f"{c} {row[c].get('sbar', float('nan')):.6f} ({row[c].get('wall_s', float('nan')):.1f} s, "
            f"{row[c].get('ipm_per_attempt', float('nan')):.1f} it)" for c in configs), flush=True)
        out["rows"].append(row)
        if save is not None:
            save(name, out)
    return out


#: seed-k4 is solved this many rounds (every configuration per round); its walls are the medians.
SEED_K4_ROUNDS = 3


def seed_k4(save=None) -> dict:
    return _cases([{"scenario": "seed-k4", "round": i} for i in range(SEED_K4_ROUNDS)], tuple(c for c in CONFIGS if c not in PROBE_ONLY),
                  lambda c: f"seed-k4 round {c['round'] + 1}", save, "seed_k4")


#: The quality section's configurations: ``power`` is left out (its S-bar is today's bit for bit,
#: tests/test_power_steps.py; its wall is seed-k4's row), for time on 2 shared cores.
QUALITY_CONFIGS = ("today", "inexact", "reuse")


def quality(save=None) -> dict:
    from replication.bench_quality import LAYOUTS

    order = sorted(range(len(LAYOUTS)), key=lambda i: (i % 4, i))  # one of each K first: a cut-short run spans K
    return _cases([{"K": LAYOUTS[i][0], "seed": LAYOUTS[i][1]} for i in order], QUALITY_CONFIGS,
                  lambda c: f"K={c['K']} seed={c['seed']}", save, "quality")


def moved_slots(save=None) -> dict:
    """How many slots keep their positions, bit for bit, from one power pass to the next of the
    same loop (the passes before every flight step of the default on seed-k4): the slots a pass
    "only on slots whose positions moved" could skip exactly."""
    import numpy as np

    from replication.common import seed_scenario
    from tpc.algorithms import sca
    from tpc.schemes.pipeline import solve
    from tpc.model.settings import Settings

    inner, last, passes = sca.allocate_power, {}, []

    def spy(scenario, q, p, **kw):
        prev = last.get(q.shape)
        if prev is not None:
            passes.append([int(q.shape[2]), int(np.all(prev == q, axis=(0, 1)).sum())])
        last[q.shape] = q.copy()
        return inner(scenario, q, p, **kw)

    sca.allocate_power = spy
    try:
        solve(seed_scenario(), Settings(candidate_workers=1))
    finally:
        sca.allocate_power = inner
    return {"passes": len(passes), "slots": sum(n for n, _ in passes), "unmoved": sum(u for _, u in passes)}


def probe(save=None) -> dict:
    """solver_tol_early = 1e-6 against today on seed-k4 and the K = 4 layout of seed 9009 (where a
    scratch run of it ended 1e-3 lower: the SCA's path, and so its local optimum, moves with the
    step tolerance)."""
    return _cases([{"scenario": "seed-k4"}, {"K": 4, "seed": 9009}], ("today", "inexact-1e-6"),
                  lambda c: c.get("scenario") or f"K={c['K']} seed={c['seed']}", save, "probe")


SECTIONS = {"seed_k4": seed_k4, "quality": quality, "moved_slots": moved_slots, "probe": probe}


def _total(rows: list[dict], config: str, key: str) -> float:
    return float(sum(r[config].get(key, float("nan")) for r in rows))


def render_block(data: dict) -> list[str]:
    L = [BEGIN, "## Issue 26: cheaper SCA steps", "",
         "Generated by `python -m replication.bench_steps` from results/bench/steps.json"
         + (f" (measured {data['date']}, load {data.get('load')})" if "date" in data else "") + ". "
         "Each configuration in a fresh process, one solve of the default scheme with "
         "`candidate_workers = 1`, the configurations one after the other per case (same load); `today` "
         f"is the code of {BASE_COMMIT[:12]}. Solver: Clarabel's solve time over every attempt; "
         "iterations: Clarabel's interior-point iterations over every attempt (rate and FPP steps) and per "
         "attempt, the load-free measure (walls on 2 shared cores vary by 2x between rounds).", ""]
    for c in CONFIGS:
        if c in PROBE_ONLY:
            continue
        L.append(f"- `{c}`: {CONFIGS[c][0]}" + ("" if CONFIGS[c][1] is None else
                                                f"; settings {json.dumps(CONFIGS[c][1])}"))
    L.append("")
    L += ["| case | configuration | wall | solver | IPM iterations: total (/ attempt) | attempts | S-bar | "
          "S-bar against today | checker |", "|---|---|---|---|---|---|---|---|---|"]
    for sec, title in (("seed_k4", "seed-k4"), ("quality", "20 quality layouts (sums; S-bar: worst relative)")):
        d = data.get(sec)
        if not d:
            L.append(f"| {title} | not measured | | | | | | | |")
            continue
        names = [c for c in CONFIGS if c in d.get("configs", CONFIGS) and c not in PROBE_ONLY]
        rows = [r for r in d["rows"] if all("error" not in r[c] for c in names)]
        if sec == "quality":
            title = f"{len(rows)} of {d.get('of', 20)} quality layouts (sums; S-bar: worst relative)"
        if sec == "seed_k4":
            title = f"seed-k4 (walls: median of {len(rows)} rounds)"
        for c in names:
            wall, solver = _total(rows, c, "wall_s"), _total(rows, c, "solver_s")
            att = _total(rows, c, "attempts")
            ipm = sum(r[c]["ipm_per_attempt"] * r[c]["attempts"] for r in rows) / max(att, 1)
            base_wall = _total(rows, "today", "wall_s")
            if sec == "seed_k4":  # rounds of one case: median times, the (deterministic) counts of one
                wall, solver = (statistics.median(r[c][k] for r in rows) for k in ("wall_s", "solver_s"))
                base_wall = statistics.median(r["today"]["wall_s"] for r in rows)
                att, ipm = rows[0][c]["attempts"], rows[0][c]["ipm_per_attempt"]
            rel = [(r[c]["sbar"] - r["today"]["sbar"]) / abs(r["today"]["sbar"]) for r in rows]
            ok = sum(r[c]["ok"] for r in rows)
            if sec == "seed_k4":
                sbar = f"{rows[0][c]['sbar']:.6f}"
                vs = f"{rows[0][c]['sbar'] - rows[0]['today']['sbar']:+.2e}"
            else:
                sbar = f"{sum(r[c]['sbar'] for r in rows):.4f} (sum)"
                vs = f"worst {min(rel):+.2e}, best {max(rel):+.2e}"
            L.append(f"| {title} | `{c}` | {wall:.1f} s ({wall / max(base_wall, 1e-9):.2f}x) | {solver:.1f} s | "
                     f"{ipm * att:.0f} ({ipm:.1f}) | {att:.0f} | {sbar} | {vs} | {ok}/{len(rows)} pass |")
        errors = [(r.get("seed", "seed-k4"), c, r[c]["error"]) for r in d["rows"] for c in names if "error" in r[c]]
        if errors:
            L.append(f"| {title} | errors | {len(errors)}: " + "; ".join(f"{s} {c}: {e}" for s, c, e in errors[:3])
                     + " | | | | | | |")
    q, k4 = data.get("quality"), data.get("seed_k4")
    if q or k4:
        L += ["", "Rules (issue 26): seed-k4 S-bar >= 11.944866 - 1e-6; every quality layout >= today's within "
              f"{REL_TIE:g} relative (`power` is not run on the layouts: bit-identical)."]
        for c in [c for c in CONFIGS if c not in PROBE_ONLY][1:]:
            verdicts = []
            if k4 and c in k4["rows"][0] and "sbar" in k4["rows"][0][c]:
                v = k4["rows"][0][c]["sbar"]
                verdicts.append(f"seed-k4 {'holds' if v >= SEED_K4_FLOOR else 'NOT met'} ({v:.6f})")
            if q and c in q.get("configs", {}):
                rows = [r for r in q["rows"] if "sbar" in r[c] and "sbar" in r["today"]]
                below = [r["seed"] for r in rows if r[c]["sbar"] < r["today"]["sbar"] * (1 - REL_TIE)]
                verdicts.append(f"every one of {len(rows)} layouts holds" if not below else
                                f"{len(below)} of {len(rows)} layouts below: seeds {', '.join(map(str, below))}")
            L.append(f"- `{c}`: " + "; ".join(verdicts))
    pr = data.get("probe")
    if pr:
        L += ["", "Probe, `solver_tol_early` = 1e-6 against today (IPM iterations in total, S-bar): " + "; ".join(
            f"{r.get('scenario') or 'K=%d seed %d' % (r['K'], r['seed'])}: "
            + ", ".join(f"{c} {r[c]['ipm_per_attempt'] * r[c]['attempts']:.0f} it, {r[c]['sbar']:.6f}"
                        for c in ("today", "inexact-1e-6") if "sbar" in r[c])
            for r in pr["rows"]) + ". The SCA's path, hence the local optimum it ends in, moves with the step "
              "tolerance: S-bar can end higher or lower, which is why both settings stay off by default."]
    m = data.get("moved_slots")
    if m:
        L += ["", f"Power pass only on moved slots: over the {m['passes']} power passes of seed-k4's default "
              f"(after the first of each loop) {m['unmoved']} of {m['slots']} slots "
              f"({100.0 * m['unmoved'] / max(m['slots'], 1):.2f}%) kept their positions bit for bit; skipping "
              "only those is all that is exact (a moved slot's allocation can change), so it is not built."]
    L += ["", END]
    return L


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
carried_block, write_document = BLOCK.carried, BLOCK.write_document


def main() -> None:
    if sys.argv[1:2] == ["--one"]:
        print(json.dumps(_measure(json.loads(sys.argv[2]), json.loads(sys.argv[3]))))
        return
    blocks.run_sections("bench_steps", JSON, SECTIONS, write_document, sys.argv[1:],
                        lambda name, fn, save: fn(save))
    print("bench_steps: wrote results/bench/steps.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
