"""Issue 24 (objectives) measurements: the default against IPOPT under each objective, written to
results/bench/objectives.json and rendered into BENCHMARKS.md's "Issue 24: objectives" block.

    python -m replication.bench_objectives [SECTION ...]   # all sections without arguments
    python -m replication.bench_objectives render          # re-render the block from the JSON
    python -m replication.bench_objectives layouts --keep-ipopt  # re-run the default, reuse IPOPT rows
                                                           # whose layout, objective and start are unchanged

Sections (each keeps the other's numbers already in the JSON):
- seed_k4: max-min and proportional fairness on seed-k4, end to end, with the default scheme's
  sum-rate start (``joint``) and with the seed's method's (``pipeline``), against IPOPT in epigraph
  form from the default's SCA start (``IPOPT_MAX_ITER`` iterations) and the stored IPOPT max-min
  answer (../shared/anchors/seed-k4-ipopt-maxmin.npz, when present);
- seed_k4_horizons: the objective stage on seed-k4 with the half horizon only and with the whole
  horizon too, from one joint start, side by side (what ``objective_whole_max_slots`` weighs);
- layouts: 20 random layouts (K in {2, 3, 4, 6, 8}, 4 each, N = LAYOUT_SLOTS, seeds 24001-24020,
  used nowhere else): max-min, weighted (random weights in [0.5, 2]) and proportional, and the sum
  with minimum rates at 80% of the layout's max-min value (the stage's without the jump); the default (the objective stage from
  the ``joint`` sum-rate answer and, under max-min, TDMA's time split: as ``tpc solve --objective``
  runs it) against IPOPT from the default's SCA start under the same objective; and max-min with
  ``objective_patience = PATIENCE_VARIANT`` and with ``objective_jump = 0`` (whose value sets the
  minimum rates), and the minimum rates with ``objective_met_start = false`` and with
  ``objective_penalty_start = 0`` beside the default, against the same IPOPT rows.

Every trajectory is checked by the exact checker and every objective evaluated from its rates
(:func:`tpc.model.checker.evaluate_objective`); an IPOPT point that fails the checker loses.
"""

from __future__ import annotations

import collections
import json
import math
import sys
import time
import traceback

import numpy as np

from replication import blocks
from replication.common import REPO, seed_scenario
from tpc.model.settings import Settings

OUT = blocks.DATA
JSON = OUT / "objectives.json"
ANCHOR = REPO.parent / "shared" / "anchors" / "seed-k4-ipopt-maxmin.npz"
BEGIN = "<!-- issue-24 objectives: begin -->"
END = "<!-- issue-24 objectives: end -->"
LAYOUT_KS = (2, 3, 4, 6, 8)
LAYOUTS = tuple((K, 24001 + 4 * i + j) for i, K in enumerate(LAYOUT_KS) for j in range(4))
LAYOUT_SLOTS = 81
#: IPOPT's iteration caps on seed-k4 and on the random layouts (20 layouts x 4 objectives on 2 shared
#: cores); IPOPT's best seed-k4 max-min answer (7000 iterations, ../shared/anchors) is a row of its own.
IPOPT_MAX_ITER = 1000
IPOPT_LAYOUT_MAX_ITER = 1000
MIN_RATE_SHARE = 0.8
#: The issue's targets.
SEED_K4_WALL_S = 10.0
WINS_NEEDED = 19
TIME_SHARE = 0.2
REL_TIE = 1e-6
#: IPOPT's answer meets a minimum rate when short of it by at most this (relative): the margin the
#: default's own steps add (tpc.conic.subproblem.MIN_RATE_MARGIN[0], tested equal).
RATES_MET_RTOL = 1e-6
#: The max-min variant measured beside the default (setting objective_patience; the default is 3):
#: the sum-rate stages' rule, the stage's default before.
PATIENCE_VARIANT = 1
PATIENCE_LABEL = f"max-min, objective_patience = {PATIENCE_VARIANT}"
#: The minimum-rate variant measured beside the default: without the run whose minimum-rate phase
#: stops once the rates are met (setting objective_met_start), the stage's method before.
MET_LABEL = "sum+min-rate, objective_met_start = false"
#: And without the run whose first phase penalises the shortfall (setting objective_penalty_start).
PENALTY_LABEL = "sum+min-rate, objective_penalty_start = 0"
#: The max-min variant without the jump from the stage's answer (setting objective_jump, 0.02 by
#: default since 2026-12-22): the stage's method before. The minimum rates of the sum+min-rate rows
#: are set from this row's value, so that the jump's default leaves those problems (and their IPOPT
#: rows) as they were.
JUMP_LABEL = "max-min, objective_jump = 0"


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def _error(exc: BaseException) -> dict:
    traceback.print_exc()
    return {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:300]}


def _row(report, objective, wall_s: float, **extra) -> dict:
    from tpc.model.checker import evaluate_objective

    ev = evaluate_objective(report, objective)
    return {"ok": bool(report.ok), "value": float(ev.value) if report.ok else None,
            "rates": [float(v) for v in ev.average_rates_bps_hz], "min_rate": float(ev.average_rates_bps_hz.min()),
            "sbar": float(report.average_sum_rate_bps_hz), "rates_met": bool(ev.rates_met), "wall_s": wall_s, **extra}


def _kept(sol) -> dict:
    """Which of the objective stage's runs the answer came from (its ObjectiveInfo): the horizon and
    start kept and each start's final value, so that a later analysis can tell what each run is worth."""
    info = sol.stages["objective"].info
    return {"kept": info.kept, "start": info.start, "start_values": dict(info.start_values)}


def _objectives(K: int, seed: int) -> list:
    from tpc.model.objective import Objective

    w = tuple(float(v) for v in np.random.default_rng(seed + 100_000).uniform(0.5, 2.0, K))
    return [Objective("max-min"), Objective("weighted", weights=w), Objective("proportional")]


def seed_k4() -> dict:
    from tpc.schemes.baselines import solve_ipopt
    from tpc.model.checker import check
    from tpc.model.objective import Objective
    from tpc.schemes.pipeline import solve

    sc = seed_scenario()
    out: dict = {}
    for kind in ("max-min", "proportional"):
        obj = Objective(kind)
        rows = {}
        for scheme in ("joint", "pipeline"):
            try:
                sol, t = _timed(solve, sc, scheme=scheme, objective=obj)
                rows[scheme] = _row(sol.check, obj, t, stage_s=sol.stages["objective"].wall_time_s)
                if scheme == "joint":
                    start = (sol.start_q, sol.start_p)
            except Exception as exc:  # noqa: BLE001 - recorded
                rows[scheme] = _error(exc)
        try:
            r, t = _timed(solve_ipopt, sc, *start, objective=obj, max_iter=IPOPT_MAX_ITER)
            rows["ipopt"] = _row(r.check, obj, t, status=r.status, iterations=r.iterations)
        except Exception as exc:  # noqa: BLE001
            rows["ipopt"] = _error(exc)
        if kind == "max-min" and ANCHOR.is_file():
            with np.load(ANCHOR) as z:
                rows["ipopt_anchor"] = _row(check(sc, z["q"], z["p"]), obj, float("nan"))
        out[kind] = rows
        print(f"  seed-k4 {kind}: " + "; ".join(f"{m} {v.get('value', v.get('error'))}" for m, v in rows.items()),
              flush=True)
    return out


def _key(seed: int, spec: dict, with_start: bool = True) -> tuple:
    return seed, json.dumps({k: v for k, v in spec.items() if with_start or not k.startswith("start_")}, sort_keys=True)


def seed_k4_horizons() -> dict:
    """seed-k4 under max-min and proportional fairness from one joint sum-rate start, the objective
    stage with the half horizon only and with the whole horizon too (``objective_whole_max_slots``
    0 against N), side by side in one run: what the slot limit of the whole horizon weighs."""
    from tpc.model.objective import Objective
    from tpc.schemes.objective_stage import solve_objective
    from tpc.model.observe import Observer
    from tpc.schemes.pipeline import solve

    sc = seed_scenario()
    start = solve(sc)
    out: dict = {}
    for kind in ("max-min", "proportional"):
        obj = Objective(kind)
        rows = {}
        for label, limit in (("half", 0), ("both", sc.slots)):
            sol, t = _timed(solve_objective, sc, Settings(objective_whole_max_slots=limit), Observer(), obj, start)
            rows[label] = _row(sol.check, obj, t, kept=sol.stages["objective"].info.kept)
        out[kind] = rows
        print(f"  seed-k4 horizons {kind}: " + "; ".join(f"{m} {v['value']} ({v['wall_s']:.1f} s)"
                                                        for m, v in rows.items()), flush=True)
    return out


def _previous_ipopt(data: dict) -> dict:
    """IPOPT rows of the stored layouts run by (seed, objective[, start]), each marked with the commit
    it was measured at. Rows of a run that did not record its objective and start yet are keyed by
    the objective rebuilt from the row (kind, weights, minimum rates at MIN_RATE_SHARE of the run's
    max-min value) without the start, and marked ``matched_without_start``."""
    code = data.get("code", {}).get("layouts", "not recorded")
    out = {}
    for row in data.get("layouts", []):
        mm = next((r["default"].get("value") for r in row.get("runs", []) if r["objective"] == "max-min"), None)
        for run in row.get("runs", []):
            if "error" in run["ipopt"] or "same_as" in run["ipopt"]:
                continue
            ip = {**run["ipopt"], "measured_at": run["ipopt"].get("measured_at", code)}
            if "objective_spec" in run:
                out[_key(row["seed"], run["objective_spec"])] = ip
                continue
            kind = run["objective"].removesuffix("+min-rate")
            rates = None
            if run["objective"].endswith("+min-rate"):
                if mm is None:
                    continue
                rates = [MIN_RATE_SHARE * mm] * row["K"]
            spec = {"kind": kind, "weights": None if run["weights"] is None else list(run["weights"]),
                    "min_rates_bps_hz": rates}
            out[_key(row["seed"], spec, with_start=False)] = {**ip, "matched_without_start": True}
    return out


def layouts(save=None, previous: dict | None = None) -> list[dict]:
    """The 20 layouts; with ``previous`` (:func:`_previous_ipopt`, ``--keep-ipopt``) an IPOPT row
    whose layout and objective (kind, weights, minimum rates) are unchanged is reused, not re-run:
    IPOPT's answer depends only on the layout, the objective and the start, and the start (the joint
    sum-rate solve's SCA start) is recomputed and compared."""
    from replication.bench import random_scenario
    from tpc.schemes.baselines import solve_ipopt
    from tpc.model.objective import Objective
    from tpc.schemes.objective_stage import solve_objective
    from tpc.model.observe import Observer
    from tpc.schemes.pipeline import objective_starts, solve

    rows = []
    for K, seed in LAYOUTS:
        sc = random_scenario(K, LAYOUT_SLOTS, seed)
        row: dict = {"K": K, "seed": seed, "slots": LAYOUT_SLOTS, "runs": []}
        try:
            start, t_start = _timed(solve, sc)
        except Exception as exc:  # noqa: BLE001
            row["error"] = _error(exc)["error"]
            rows.append(row)
            continue
        row["start_wall_s"] = t_start
        # max-min's second start, as tpc.schemes.pipeline.solve makes it (setting objective_tdma_start):
        # once per layout, its time counted in every max-min row
        (extra, t_extra) = _timed(objective_starts, sc, Settings(), Observer(), Objective("max-min"), "joint", start)
        row["extra_starts_wall_s"] = t_extra
        cases = [(o, Settings(), o.name) for o in _objectives(K, seed)]
        cases.insert(1, (Objective("max-min"), Settings(objective_patience=PATIENCE_VARIANT), PATIENCE_LABEL))
        cases.insert(2, (Objective("max-min"), Settings(objective_jump=0.0), JUMP_LABEL))
        mm_value = None
        mm_ipopt = mr_ipopt = None
        for obj, settings, label in cases + [("min-rates", Settings(), None),
                                             ("min-rates", Settings(objective_met_start=False), MET_LABEL),
                                             ("min-rates", Settings(objective_penalty_start=0.0), PENALTY_LABEL)]:
            if obj == "min-rates":
                if mm_value is None:
                    continue
                obj = Objective("sum", min_rates_bps_hz=(MIN_RATE_SHARE * mm_value,) * K)
                label = label or obj.name
            spec = {**obj.to_dict(), "start_q_sum": float(np.sum(start.start_q)),
                    "start_p_sum": float(np.sum(start.start_p))}
            run = {"objective": label, "weights": obj.weights, "objective_spec": spec}
            starts = extra if obj.kind == "max-min" else {}
            t_pre = t_start + (t_extra if obj.kind == "max-min" else 0.0)
            try:
                sol, t = _timed(solve_objective, sc, settings, Observer(), obj, start, extra_starts=starts)
                run["default"] = _row(sol.check, obj, t_pre + t, stage_s=t, **_kept(sol))
                if label == JUMP_LABEL:
                    mm_value = run["default"]["value"]
            except Exception as exc:  # noqa: BLE001
                run["default"] = _error(exc)
            prev = previous or {}
            kept = prev.get(_key(seed, spec)) or prev.get(_key(seed, spec, with_start=False))
            if label in (PATIENCE_LABEL, JUMP_LABEL) and mm_ipopt is not None:
                run["ipopt"] = {**mm_ipopt, "same_as": "max-min"}  # the same IPOPT problem as the max-min row
            elif label in (MET_LABEL, PENALTY_LABEL) and mr_ipopt is not None:
                run["ipopt"] = {**mr_ipopt, "same_as": "sum+min-rate"}
            elif kept is not None:
                run["ipopt"] = kept
            else:
                try:
                    r, t = _timed(solve_ipopt, sc, start.start_q, start.start_p, objective=obj,
                                  max_iter=IPOPT_LAYOUT_MAX_ITER)
                    run["ipopt"] = _row(r.check, obj, t, status=r.status, iterations=r.iterations)
                except Exception as exc:  # noqa: BLE001
                    run["ipopt"] = _error(exc)
            if label == "max-min":
                mm_ipopt = run["ipopt"]
            elif label == obj.name and obj.min_rates_bps_hz is not None:
                mr_ipopt = run["ipopt"]
            row["runs"].append(run)
            if save is not None:
                save(rows + [row])
            print(f"  K={K} seed={seed} {run['objective']}: default {run['default'].get('value')} "
                  f"({run['default'].get('wall_s', 0):.1f} s), ipopt {run['ipopt'].get('value')} "
                  f"({run['ipopt'].get('wall_s', 0):.1f} s, {run['ipopt'].get('status')})", flush=True)
        rows.append(row)
    return rows


SECTIONS = {"seed_k4": seed_k4, "seed_k4_horizons": seed_k4_horizons, "layouts": layouts}


# --- rendering: every verdict from the stored numbers ------------------------------------------


def _ge(a, b) -> bool:
    """a >= b up to a relative tie; a missing (failed) value loses, a failed b wins for a."""
    if a is None:
        return False
    if b is None:
        return True
    return a >= b - REL_TIE * max(abs(a), abs(b), 1e-12)


def _ipopt_met(run: dict) -> bool:
    """IPOPT's answer passed the checker and meets every minimum rate up to ``RATES_MET_RTOL``
    relative (its constraint tolerance leaves a bound it holds as active short by ~1e-8; the
    default's own steps add such a margin, so its rows are met exactly)."""
    i = run["ipopt"]
    if not i.get("ok") or "rates" not in i:
        return False
    r = run.get("objective_spec", {}).get("min_rates_bps_hz")
    if i.get("rates_met", False) or not r:  # no stored minimum rates: as the checker said
        return bool(i.get("rates_met", False))
    return all(x >= m * (1.0 - RATES_MET_RTOL) for x, m in zip(i["rates"], r))


def _compared(name: str, run: dict) -> tuple:
    """(default, IPOPT) in the measure the table compares for objective row ``name``: the objective's
    value; under minimum rates the sum rate, counted only where every rate is met (IPOPT's answer:
    passed the checker, rates met as :func:`_ipopt_met`). None: no value to count."""
    d, i = run["default"], run["ipopt"]
    if "+min-rate" in name:
        return (d.get("sbar") if d.get("rates_met") else None, i.get("sbar") if _ipopt_met(run) else None)
    return d.get("value"), i.get("value")


def _f(v, spec=".4f") -> str:
    if not isinstance(v, (int, float)) or not np.isfinite(v):  # None, or NaN as stored (JSON has no NaN)
        return "-"
    return format(v, spec)


def _codes(data: dict) -> str:
    """The commit each section was measured at (``-dirty``: with uncommitted changes)."""
    codes = data.get("code", {})
    return ", ".join(f"{name} at {codes[name][:12]}{'-dirty' if codes[name].endswith('-dirty') else ''}"
                     if name in codes else f"{name} not recorded" for name in SECTIONS if name in data)


def _peaks(data: dict) -> str:
    """``; the highest 1-minute load at a save: layouts 5.2, ...`` for the sections that recorded one."""
    peaks = {n: v for n, v in data.get("peak_load", {}).items() if n in data}
    return ("; the highest 1-minute load at a save: " + ", ".join(f"{n} {v:g}" for n, v in peaks.items())
            if peaks else "")


def render_block(data: dict) -> list[str]:
    lines = [BEGIN, "## Issue 24: objectives (max-min, weighted, proportional, minimum rates)", "",
             f"Measured {data.get('date', '?')} on 2 shared cores by `python -m replication.bench_objectives` "
             f"(results/bench/objectives.json); code: {_codes(data)}; load average "
             f"{data.get('load', '?')} at the end{_peaks(data)}. Values are exact "
             "(the checker's rates); IPOPT (CasADi) starts from the default's SCA start, "
             f"at most {IPOPT_MAX_ITER} iterations on seed-k4 and {IPOPT_LAYOUT_MAX_ITER} on the random layouts "
             "(proportional fairness with a limited-memory Hessian: the exact one is dense).", ""]
    s = data.get("seed_k4")
    if s:
        lines += ["### seed-k4", "",
                  "| objective | method | value | smallest average rate | S-bar | wall (s) |", "|---|---|---|---|---|---|"]
        for kind, rows in s.items():
            for m, r in rows.items():
                label = {"joint": "default (joint start)", "pipeline": "default, --scheme pipeline",
                         "ipopt": "IPOPT, epigraph form" if kind == "max-min" else "IPOPT",
                         "ipopt_anchor": "IPOPT, stored answer (epigraph form, 7000 iterations, ~8 min)"}[m]
                if "error" in r:
                    lines.append(f"| {kind} | {label} | failed: {r['error']} | | | |")
                    continue
                lines.append(f"| {kind} | {label} | {_f(r['value'])} | {_f(r['min_rate'])} | {_f(r['sbar'])} | "
                             f"{_f(r['wall_s'], '.1f')} |")
        mm = s.get("max-min", {})
        best_ipopt = max((mm[m]["value"] for m in ("ipopt", "ipopt_anchor") if m in mm and mm[m].get("value") is not None),
                         default=None)
        for m in ("joint", "pipeline"):
            r = mm.get(m, {})
            if "value" in r:
                lines.append("")
                lines.append(f"Target (max-min, {m} start): every UAV served "
                             f"{'met' if r['min_rate'] > 0 else 'NOT met'}; min_k R_bar_k >= IPOPT's best "
                             f"{'met' if _ge(r['value'], best_ipopt) else 'NOT met'} ({_f(r['value'])} against "
                             f"{_f(best_ipopt)}); end to end <= {SEED_K4_WALL_S:g} s "
                             f"{'met' if r['wall_s'] <= SEED_K4_WALL_S else 'NOT met'} ({r['wall_s']:.1f} s"
                             + (f", of it {r['stage_s']:.1f} s in the objective stage after the scheme's solve"
                                if "stage_s" in r else "") + "); "
                             f"sum-rate cost: S-bar {r['sbar']:.4f}.")
        lines.append("")
    hz = data.get("seed_k4_horizons")
    if hz:
        lines += ["Where Lemma 1 is not proved the objective stage also solves the whole horizon when N <= "
                  "`objective_whole_max_slots` (161; seed-k4 has N = 321, so the rows above are the half "
                  "horizon's). Both ways from one joint start, same run:", "",
                  "| objective | half horizon | half and whole | relative gain | stage time (s) half / both |",
                  "|---|---|---|---|---|"]
        for kind, rows in hz.items():
            h, b = rows["half"], rows["both"]
            lines.append(f"| {kind} | {_f(h['value'])} | {_f(b['value'])} (kept: {b['kept']}) | "
                         f"{(b['value'] - h['value']) / abs(h['value']):.1e} | {h['wall_s']:.1f} / {b['wall_s']:.1f} |")
        lines.append("")
    L = data.get("layouts")
    if L:
        lines += [f"### {len(L)} random layouts (K in {{2, 3, 4, 6, 8}}, N = {LAYOUT_SLOTS}, seeds 24001-24020)", "",
                  "| objective | default >= IPOPT | default wall / IPOPT wall | IPOPT failed the checker | "
                  "minimum rates met (default / IPOPT) | targets |", "|---|---|---|---|---|---|"]
        names = list(dict.fromkeys(run["objective"] for row in L for run in row["runs"]))
        for name in names:
            runs = [run for row in L for run in row["runs"] if run["objective"] == name]
            wins = sum(_ge(*_compared(name, r)) for r in runs)
            wd = sum(r["default"].get("wall_s", 0.0) for r in runs)
            wi = sum(r["ipopt"].get("wall_s", 0.0) for r in runs)
            bad = sum(not r["ipopt"].get("ok", False) for r in runs)
            met = (f"{sum(bool(r['default'].get('rates_met')) for r in runs)}/{len(runs)} / "
                   f"{sum(_ipopt_met(r) for r in runs)}/{len(runs)}"
                   if "+min-rate" in name else "-")
            ratio = wd / max(wi, 1e-9)
            need = math.ceil(WINS_NEEDED / 20 * len(runs))  # 19 of 20, in proportion for a partial run
            mixed = any("measured_at" in r["ipopt"] for r in runs)  # IPOPT's walls from another run
            verdict = "; ".join([f"wins {'met' if wins >= need else 'NOT met'}",
                                 "time not judged (IPOPT walls from another run)" if mixed else
                                 f"time {'met' if ratio <= TIME_SHARE else 'NOT met'}"])
            lines.append(f"| {name} | {wins}/{len(runs)} | {wd:.0f} s / {wi:.0f} s = {ratio:.2f} | "
                         f"{bad} | {met} | {verdict} |")
        own = [r for row in L for r in row["runs"] if "same_as" not in r["ipopt"]]  # a variant's copy is not a row
        reused = sorted({r["ipopt"]["measured_at"] for r in own if "measured_at" in r["ipopt"]})
        n_reused = sum("measured_at" in r["ipopt"] for r in own)
        n_legacy = sum(bool(r["ipopt"].get("matched_without_start")) for r in own)
        if reused:
            at = ", ".join("an earlier run (its commit not recorded)" if c == "not recorded" else f"the run at {c[:12]}"
                           for c in reused)
            lines += ["", f"{n_reused} of {len(own)} IPOPT rows were reused from {at} "
                      "(`--keep-ipopt`: same layout, objective and start; "
                      "their walls were measured in that run, at its load"
                      + (f"; {n_legacy} of them from a run that did not record its start, matched by layout and "
                         "objective only" if n_legacy else "") + ")."]
        lines += ["", f"Targets: default >= IPOPT on >= {WINS_NEEDED}/20 per objective (for the minimum rates: the "
                  f"sum rate, each constraint met; IPOPT's when short by at most {RATES_MET_RTOL:g} relative, its "
                  "constraint tolerance), at <= 1/5 of IPOPT's total time. The default is the objective "
                  "stage as `tpc solve --objective` runs it: from the joint sum-rate answer and, under max-min, "
                  "also from TDMA's time split on the seed's method's trajectory (setting `objective_tdma_start`). "
                  "Its wall includes the joint sum-rate solve it starts from (run once per layout, counted in "
                  "every objective's row) and, under max-min, the seed's method's solve and the TDMA split. "
                  f"The row `{PATIENCE_LABEL}` is the default with that setting (converged only after "
                  f"{PATIENCE_VARIANT} step(s) in a row within sca_tol), and the row `{JUMP_LABEL}` the default without "
                  "the jump from the stage's answer, both against the same IPOPT rows as max-min (the minimum rates "
                  f"below are {MIN_RATE_SHARE:.0%} of that row's value); "
                  f"the row `{MET_LABEL}` is the default without the second run whose minimum-rate phase stops "
                  f"once the rates are met, and the row `{PENALTY_LABEL}` the default without the run whose first "
                  "phase penalises the shortfall, both against the same IPOPT rows as sum+min-rate. "
                  "Per layout: results/bench/objectives.json.", ""]
        lines += _losses_lines(L)
        lines += _kept_lines(L)
        lines += _variant_lines(L, JUMP_LABEL, f"`objective_jump` ({Settings().objective_jump:g} by default)",
                                base="max-min", measure="value", met=False)
        lines += _variant_lines(L, MET_LABEL, "`objective_met_start` (on by default)")
        lines += _variant_lines(L, PENALTY_LABEL,
                                f"`objective_penalty_start` ({Settings().objective_penalty_start:g} by default)")
        lines += _time_parts_lines(L)
    lines.append(END)
    return lines


def _time_parts_lines(L: list) -> list[str]:
    """Where each objective's wall goes on the layouts, from the stored rows: the start solves (the
    joint sum-rate answer; under max-min also the seed's method's solve and TDMA's split) and the
    objective stage, each against IPOPT's total, and the wall the time target allows. A start
    solve's share at or above the target means no objective stage could meet it."""
    names = [n for n in dict.fromkeys(run["objective"] for row in L for run in row["runs"])
             if n in ("max-min", "weighted", "proportional") or n.endswith("+min-rate")]
    out = []
    for name in names:
        pre = stage = ipopt = 0.0
        n = 0
        for row in L:
            run = next((r for r in row["runs"] if r["objective"] == name), None)
            if run is None or "stage_s" not in run["default"] or "wall_s" not in run["ipopt"]:
                continue
            n += 1
            pre += row.get("start_wall_s", 0.0) + (row.get("extra_starts_wall_s", 0.0) if name == "max-min" else 0.0)
            stage += run["default"]["stage_s"]
            ipopt += run["ipopt"]["wall_s"]
        if n and ipopt > 0:
            allowed = TIME_SHARE * ipopt
            if pre >= allowed:
                why = "the start solves alone exceed it: no objective stage after them can meet the target"
            elif stage <= allowed - pre:
                why = "within it"
            else:
                why = f"the stage would need <= {allowed - pre:.0f} s ({stage / (allowed - pre):.1f}x less)"
            out.append(f"| {name} | {n} | {pre:.0f} s ({pre / ipopt:.2f}) | {stage:.0f} s ({stage / ipopt:.2f}) | "
                       f"{ipopt:.0f} s | {allowed:.0f} s: {why} |")
    if not out:
        return []
    return ["Where the default's wall goes, per objective (sums over the layouts; in brackets: the share of "
            "IPOPT's total wall, whose walls may come from another run as above). The start solves are the joint "
            "sum-rate solve every objective starts from and, under max-min, the seed's method's solve for TDMA's "
            "start (`objective_starts`); the objective stage is `solve_objective` alone.", "",
            f"| objective | layouts | start solves | objective stage | IPOPT | allowed by the 1/{1 / TIME_SHARE:g} target |",
            "|---|---|---|---|---|---|", *out, ""]


def _losses_lines(L: list) -> list[str]:
    """The layouts where the default ends below IPOPT (as the table counts them), with the gap."""
    out = []
    for name in dict.fromkeys(run["objective"] for row in L for run in row["runs"]):
        lost = []
        for row in L:
            for r in row["runs"]:
                if r["objective"] != name:
                    continue
                d, i = _compared(name, r)
                if not _ge(d, i):
                    lost.append(f"K={row['K']} seed {row['seed']} "
                                + (f"{(d - i) / max(abs(i), 1e-12):+.2%}" if d is not None else "(default failed)"))
        if lost:
            out.append(f"{name}: {', '.join(lost)}")
    return (["Where the default ends below IPOPT (relative gap in the table's measure: the objective's value, "
             "or the sum rate under minimum rates): " + "; ".join(out) + ".", ""] if out else [])


def _kept_lines(L: list) -> list[str]:
    """Which of the objective stage's runs each answer came from (start and horizon kept, recorded
    since 2026-12-21), counted per objective over the layouts that recorded it."""
    out = []
    for name in dict.fromkeys(run["objective"] for row in L for run in row["runs"]):
        kept = [r["default"] for row in L for r in row["runs"] if r["objective"] == name and "kept" in r["default"]]
        if not kept:
            continue
        counts = collections.Counter(f"{d['start']}/{d['kept']}" for d in kept)
        out.append(f"{name}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return (["Which run each answer came from (start / horizon kept; starts: `sum` the joint sum-rate answer, "
             "`tdma` TDMA's split on the seed's method's trajectory, `met` / `tdma-met` the minimum-rate phase "
             "stopped once met, `penalty` a first phase that penalises the shortfall; horizons: `half` by Lemma 1, `whole` beside it where N <= "
             "`objective_whole_max_slots`): " + "; ".join(out) + ".", ""] if out else [])


def _variant_lines(L: list, label: str, setting: str, base: str = "sum+min-rate", measure: str = "sbar",
                   met: bool = True) -> list[str]:
    """What a setting does on the layouts measured both ways (the default's ``base`` rows against
    the variant rows ``label``, without it): ``measure`` (the sum rate, or the objective's value;
    with ``met``, only where both meet every minimum rate) and the stage's time, per layout, from
    the stored rows."""
    pairs = []
    for row in L:
        by = {r["objective"]: r["default"] for r in row["runs"]}
        on, off = by.get(base, {}), by.get(label, {})
        if (not met or (on.get("rates_met") and off.get("rates_met"))) and on.get(measure) and off.get(measure):
            pairs.append((row["seed"], on[measure] / off[measure] - 1.0, on.get("stage_s", 0.0), off.get("stage_s", 0.0)))
    if not pairs:
        return []
    gains = [(seed, g) for seed, g, _, _ in pairs if g > REL_TIE]
    losses = [(seed, g) for seed, g, _, _ in pairs if g < -REL_TIE]
    best, worst = max(pairs, key=lambda x: x[1]), min(pairs, key=lambda x: x[1])
    ton, toff = sum(x[2] for x in pairs), sum(x[3] for x in pairs)
    up = f" (largest {best[1]:+.2%}, seed {best[0]})" if gains else ""
    down = f" (largest {worst[1]:+.2%}, seed {worst[0]})" if losses else ""
    what = "S-bar" if measure == "sbar" else "the objective's value"
    return [f"{setting} on the {len(pairs)} layouts measured both ways"
            + (", every minimum rate met in both" if met else "") + f": {what} higher on {len(gains)}{up}, lower on {len(losses)}{down}, equal on the rest; the stage's time {ton:.0f} s against {toff:.0f} s ({ton / max(toff, 1e-9):.2f}x).",
            ""]


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
strip, carried_block, write_document = BLOCK.strip, BLOCK.carried, BLOCK.write_document


def main() -> None:
    keep_ipopt = "--keep-ipopt" in sys.argv[1:]

    def call(name, fn, save):
        if name != "layouts":
            return fn()
        prev = _previous_ipopt(json.loads(JSON.read_text())) if keep_ipopt and JSON.is_file() else None
        return fn(lambda rows: save(name, rows), prev)

    blocks.run_sections("bench_objectives", JSON, SECTIONS, write_document,
                        [a for a in sys.argv[1:] if a != "--keep-ipopt"], call)
    print("bench_objectives: wrote results/bench/objectives.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
