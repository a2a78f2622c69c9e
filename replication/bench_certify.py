"""Issue 30 (certified quality) measurements: the per-slot power certificate and the objective
bound on seed-k4 and the 20 random layouts of the objectives bench, written to
results/bench/certify.json and rendered into BENCHMARKS.md's "Issue 30: certified quality" block.

    python -m replication.bench_certify [SECTION ...]   # all sections without arguments
    python -m replication.bench_certify render          # re-render the block from the JSON

Sections (each keeps the other's numbers already in the JSON):
- seed_k4: the default scheme (``joint``, sum rate) solved and timed, then ``certify_powers`` at
  tolerance 1e-2 (absolute, bit/s/Hz per slot) and the S-bar bound (reach-set relaxation, relative
  tolerance 1e-2 per reach set) with a ``SEED_K4_BOUND_S`` time limit;
- layouts: the 20 random layouts of replication/bench_objectives.py (K in {2, 3, 4, 6, 8}, 4 each,
  N = 81, seeds 24001-24020), each solved by the default, then the same certificate and the bound
  with a ``LAYOUT_BOUND_S`` time limit.

REPLICATION.md's certificates of seed-k4 (the powers, and the S-bar bound with a box budget) are
computed by `make replicate` itself (replication.claims.certified_bound, into numbers.json).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from replication import blocks
from replication.bench_objectives import LAYOUT_SLOTS, LAYOUTS
from replication.common import REPO, seed_scenario

OUT = blocks.DATA
JSON = OUT / "certify.json"
BEGIN = "<!-- issue-30 certify: begin -->"
END = "<!-- issue-30 certify: end -->"
TOL = 1e-2
BOUND_TOL = 1e-2
SEED_K4_BOUND_S = 600.0
LAYOUT_BOUND_S = 30.0
#: Open boxes the seed-k4 bound may hold (about 0.3 KB each at K = 4; the default 400 000 stopped it
#: after ~140 s of its 600).
SEED_K4_MAX_OPEN = 2_000_000
#: The issue's targets: the power certificate in <= 10 % of the solve at K = 4, <= the solve at
#: K = 8; the S-bar bound's gap on seed-k4 <= 5 % (stretch 2 %) within 10 minutes.
SHARE_K4 = 0.10
SHARE_K8 = 1.0
GAP_TARGET = 0.05
GAP_STRETCH = 0.02


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def _power_row(cert, solve_s: float) -> dict:
    d = cert.to_dict()
    return {k: d[k] for k in ("limited_by", "time_s", "boxes", "distinct_slots", "objective_upper_bps_hz",
                              "objective_best_bps_hz", "objective_returned_bps_hz", "slots_within_tol", "slots",
                              "largest_slot_gap_bps_hz", "largest_slot_gain_bps_hz")} | {
        "solve_s": solve_s, "time_share": d["time_s"] / max(solve_s, 1e-9)}


def _bound_row(bound) -> dict:
    d = bound.to_dict()
    return {k: d[k] for k in ("upper_bps_hz", "achieved_bps_hz", "gap", "relaxed_best_bps_hz", "limited_by",
                              "time_s", "boxes", "instances", "instance_slots", "instance_upper_bps_hz",
                              "instance_best_bps_hz", "instance_count", "instance_open_boxes",
                              "widest_instance_slot", "searches")}


def _certify(sc, sol, solve_s: float, bound_s: float, **bound_kw) -> dict:
    from tpc.certify import certify_powers, sbar_upper_bound

    cert = certify_powers(sc, sol.q, sol.p, tol=TOL)
    row = {"K": sc.K, "slots": sc.N, "sbar": float(sol.average_sum_rate_bps_hz), "power": _power_row(cert, solve_s)}
    bound = sbar_upper_bound(sc, q=sol.q, p=sol.p, tol=BOUND_TOL, time_limit_s=bound_s, **bound_kw)
    row["bound"] = _bound_row(bound) | {"time_limit_s": bound_s}
    return row


def seed_k4() -> dict:
    from tpc.schemes.pipeline import solve

    sc = seed_scenario()
    sol, t = _timed(solve, sc)
    row = _certify(sc, sol, t, SEED_K4_BOUND_S, max_open=SEED_K4_MAX_OPEN)
    print(f"  seed-k4: S-bar {row['sbar']:.4f}, power bound {row['power']['objective_upper_bps_hz']:.4f} in "
          f"{row['power']['time_s']:.2f} s (solve {t:.1f} s), S-bar bound {row['bound']['upper_bps_hz']:.4f} "
          f"({row['bound']['limited_by']})", flush=True)
    return row


def layouts(save=None) -> list[dict]:
    from replication.bench import random_scenario
    from tpc.schemes.pipeline import solve

    rows = []
    for K, seed in LAYOUTS:
        sc = random_scenario(K, LAYOUT_SLOTS, seed)
        try:
            sol, t = _timed(solve, sc)
            row = {"seed": seed} | _certify(sc, sol, t, LAYOUT_BOUND_S)
        except Exception as exc:  # noqa: BLE001 - a failed layout is a row, not the end of the bench
            row = {"K": K, "seed": seed, "error": f"{type(exc).__name__}: {exc}"[:300]}
        rows.append(row)
        if save is not None:
            save(rows)
        if "error" not in row:
            print(f"  K={K} seed={seed}: power {row['power']['slots_within_tol']}/{row['power']['slots']} within tol, "
                  f"gain {row['power']['largest_slot_gain_bps_hz']:.3g}, {row['power']['time_s']:.2f} s / solve "
                  f"{row['power']['solve_s']:.1f} s; bound gap {row['bound']['gap']:.3f}", flush=True)
    return rows


SECTIONS = {"seed_k4": seed_k4, "layouts": layouts}


# --- rendering: every verdict from the stored numbers ------------------------------------------

def _f(v, spec=".4f") -> str:
    return "n/a" if v is None else format(v, spec)


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def render_block(data: dict) -> list[str]:
    code = data.get("code", {})
    lines = [BEGIN, "## Issue 30: certified quality (power certificate, S-bar bound)", "",
             f"Measured {data.get('date', '?')} on 2 shared cores by `python -m replication.bench_certify` "
             f"(results/bench/certify.json); code: {', '.join(f'{k} {v}' for k, v in code.items()) or 'not recorded'}; "
             f"load average {data.get('load', '?')}. Power certificate: `tpc.certify.certify_powers`, tolerance "
             f"{TOL:g} absolute (bit/s/Hz per slot), on the default's (`joint`, sum rate) answer. S-bar bound: "
             f"`tpc.certify.sbar_upper_bound` (reach sets, separation and slot coupling dropped), relative tolerance "
             f"{BOUND_TOL:g} per reach set, time-limited.", ""]
    s = data.get("seed_k4")
    if s:
        pw, b = s["power"], s["bound"]
        lines += ["### seed-k4", "",
                  "| quantity | value |", "|---|---|",
                  f"| S-bar of the default's answer | {s['sbar']:.4f} |",
                  f"| power certificate: per-slot optimum, averaged (upper bound) | {pw['objective_upper_bps_hz']:.4f} |",
                  f"| slots whose returned powers are within {TOL:g} | {pw['slots_within_tol']}/{pw['slots']} |",
                  f"| largest gain found in a slot (bit/s/Hz) | {pw['largest_slot_gain_bps_hz']:.3g} |",
                  f"| certify time / solve time | {pw['time_s']:.2f} s / {pw['solve_s']:.1f} s = {pw['time_share']:.3f} "
                  f"({pw['limited_by']}; {pw['distinct_slots']} distinct slots) |",
                  f"| S-bar upper bound (relaxation) | {b['upper_bps_hz']:.4f} |",
                  f"| certified gap to the answer | {100 * b['gap']:.1f}% |",
                  f"| bound's time, limited by | {b['time_s']:.0f} s (limit {b['time_limit_s']:.0f} s), {b['limited_by']} |",
                  f"| loosest reach set (slot) | {b['widest_instance_slot']} |", ""]
        lines.append(f"Targets: power certificate <= {SHARE_K4:.0%} of the solve at K = 4: "
                     f"{_met(pw['time_share'] <= SHARE_K4)} ({pw['time_share']:.3f}); S-bar gap <= {GAP_TARGET:.0%}: "
                     f"{_met(b['gap'] <= GAP_TARGET)} ({100 * b['gap']:.1f}%), stretch {GAP_STRETCH:.0%}: "
                     f"{_met(b['gap'] <= GAP_STRETCH)}.")
        lines += ["", "Per reach set (slot n stands for every slot whose reach set it contains; 0 slots: its "
                  "non-dominated boxes are those of the smaller reach set above it, whose search covers it): bound / "
                  "best relaxed point / slots covered / boxes left open:", "",
                  "| slot | bound | best relaxed | slots | open boxes |", "|---|---|---|---|---|"]
        for row in zip(b["instance_slots"], b["instance_upper_bps_hz"], b["instance_best_bps_hz"], b["instance_count"],
                       b["instance_open_boxes"]):
            lines.append(f"| {row[0]} | {row[1]:.3f} | {row[2]:.3f} | {row[3]} | {row[4]} |")
        lines.append("")
    L = [r for r in data.get("layouts") or [] if "error" not in r]
    failed = [r for r in data.get("layouts") or [] if "error" in r]
    if L or failed:
        lines += [f"### {len(L) + len(failed)} random layouts (the objectives bench's: K in {{2, 3, 4, 6, 8}}, "
                  f"N = {LAYOUT_SLOTS}, seeds 24001-24020)", "",
                  "| K | layouts | slots within tol (all layouts) | largest slot gain | certify / solve time (max) | "
                  "certificate limited by | S-bar gap (min / median / max) | bound limited by | bound time limit |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for K in sorted({r["K"] for r in L}):
            rs = [r for r in L if r["K"] == K]
            within = sum(r["power"]["slots_within_tol"] for r in rs)
            slots = sum(r["power"]["slots"] for r in rs)
            gain = max(r["power"]["largest_slot_gain_bps_hz"] for r in rs)
            share = max(r["power"]["time_share"] for r in rs)
            lim = ", ".join(sorted({r["power"]["limited_by"] for r in rs}))
            gaps = sorted(r["bound"]["gap"] for r in rs if r["bound"]["gap"] is not None)
            g = f"{100 * gaps[0]:.0f}% / {100 * float(np.median(gaps)):.0f}% / {100 * gaps[-1]:.0f}%" if gaps else "n/a"
            blim = ", ".join(f"{v} {sum(r['bound']['limited_by'] == v for r in rs)}"
                             for v in sorted({r["bound"]["limited_by"] for r in rs}))
            lines.append(f"| {K} | {len(rs)} | {within}/{slots} | {gain:.3g} | {share:.3f} | {lim} | {g} | {blim} | "
                         f"{rs[0]['bound']['time_limit_s']:.0f} s |")
        for r in failed:
            lines.append(f"| {r['K']} | seed {r['seed']} failed: {r['error']} | | | | | | | |")
        k8 = [r for r in L if r["K"] == 8]
        k4 = [r for r in L if r["K"] == 4]
        lines += ["", "Targets: certify <= 10% of the solve at K = 4: "
                  + (_met(all(r["power"]["time_share"] <= SHARE_K4 for r in k4)) if k4 else "n/a")
                  + "; <= the solve at K = 8: "
                  + (_met(all(r["power"]["time_share"] <= SHARE_K8 for r in k8)) if k8 else "n/a")
                  + ". Per layout: results/bench/certify.json.", ""]
    lines.append(END)
    return lines


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
strip, carried_block, write_document = BLOCK.strip, BLOCK.carried, BLOCK.write_document


def main() -> None:
    def call(name, fn, save):
        return fn(lambda rows: save(name, rows)) if name == "layouts" else fn()

    blocks.run_sections("bench_certify", JSON, SECTIONS, write_document, sys.argv[1:], call)
    print("bench_certify: wrote results/bench/certify.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
