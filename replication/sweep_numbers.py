"""Numbers REPLICATION.md quotes from the sweep table (`make sweep`), and its summary table.

The table is cached in ``replication/sweep-results.parquet`` (committed; `make sweep` rewrites
it), so `make replicate` can regenerate the sweep figures and numbers without re-running hours
of solves. Without that file the sweep section is reported as not run.

Wall times are left out of these numbers (they are the sweep machine's, and REPLICATION.md holds
only what a re-run reproduces); :func:`timing` gives them to TIMINGS.md (`make timings`).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from replication.common import REPO
from tpc.schemes import registry as schemes

#: Relative S-bar difference within which two schemes tie: a win is by more than this, a loss too
#: (the rule of every wins / ties / losses count here and of claims.TIE).
TIE = 1e-3

TABLE = REPO / "replication" / "sweep-results.parquet"
MC, GRID, JOINT, FAIR, PRUNE = "monte-carlo-k4", "grid-k-pmax", "joint-vs-seed-k4", "fairness-k4", "prune-k4"
#: The objectives of the fairness sweep, in the order REPLICATION.md lists them (model §10).
FAIR_OBJECTIVES = ("sum", "max-min", "proportional")
#: The baselines each method is compared with: the registry's (tpc.schemes.registry), in its order; one the
#: table has no rows of (ipopt) is left out of every comparison.
BASELINES = schemes.baselines()
#: The widths at which the wins are also counted (claim 9's threshold perturbed: half and double).
TIES = (0.5 * TIE, TIE, 2 * TIE)
#: How many power-only rows of monte-carlo-k4 (the lowest draws) the doc test re-solves with today's code.
POWER_ONLY_RECHECK = 3


def _wins_at(ratio) -> dict[str, dict[str, int]]:
    """Wins of either side at every tie width of TIES."""
    return {f"{t:g}": {"wins": int((ratio > 1.0 + t).sum()), "losses": int((ratio < 1.0 - t).sum())} for t in TIES}


def load():
    import pandas as pd

    return pd.read_parquet(TABLE) if TABLE.is_file() else None


def compute() -> dict[str, Any]:
    df = load()
    if df is None:
        return {"available": False}
    out: dict[str, Any] = {"available": True, "rows": int(len(df)), "power_only_recheck": POWER_ONLY_RECHECK,
                           "failed": int((df["status"] == "failed").sum()),
                           "timeout": int((df["status"] == "timeout").sum())}
    mc = df[df["sweep"] == MC]
    ok = mc[(mc["status"] == "ok")]
    schemes = []
    for scheme, g in ok.groupby("scheme"):
        feas = g[g["check_ok"]]
        schemes.append({"scheme": scheme, "rows": int(len(g)), "checker_ok": int(g["check_ok"].sum()),
                        "median_sbar": float(feas["sbar_bps_hz"].median()) if len(feas) else float("nan"),
                        "mean_sbar": float(feas["sbar_bps_hz"].mean()) if len(feas) else float("nan")})
    out["mc_layouts"] = int(mc["draw"].nunique())
    out["mc_K"] = sorted(int(k) for k in mc["K"].unique())
    out["mc_N"] = sorted(int(k) for k in mc["N"].unique())
    out["mc_schemes"] = schemes
    pipe = ok[(ok["scheme"] == "pipeline") & ok["check_ok"]].set_index("draw")["sbar_bps_hz"]
    gains = []
    for base in BASELINES:
        b = ok[(ok["scheme"] == base) & ok["check_ok"]].set_index("draw")["sbar_bps_hz"]
        both = pipe.index.intersection(b.index)
        if len(both) == 0:
            continue
        ratio = pipe.loc[both] / b.loc[both]
        gains.append({"baseline": base, "pairs": int(len(both)), "median_gain": float(ratio.median() - 1.0),
                      "pipeline_wins": int((ratio > 1.0 + TIE).sum()), "ties": int(((ratio - 1.0).abs() <= TIE).sum()),
                      "baseline_wins": int((ratio < 1.0 - TIE).sum()), "at_tie": _wins_at(ratio)})
    out["mc_gains"] = gains
    out["joint_vs_seed"] = joint_vs_seed(df)
    out["joint_gains"] = joint_vs_baselines(df)
    out["fairness"] = fairness(df)
    out["prune"] = prune(df)
    out["commits"] = [{"sweep": str(sw), "git_commit": sorted(str(c) for c in g["git_commit"].dropna().unique()),
                       "rows": int(len(g))} for sw, g in df.groupby("sweep")]
    grid = df[(df["sweep"] == GRID) & (df["status"] == "ok") & df["check_ok"]]
    out["grid_by_k"] = [{"K": int(k), **{s: float(g[g["scheme"] == s]["sbar_bps_hz"].mean()) for s in sorted(g["scheme"].unique())}}
                        for k, g in grid.groupby("K")]
    out["grid_by_pmax"] = [{"p_max_w": float(p), **{s: float(g[g["scheme"] == s]["sbar_bps_hz"].mean()) for s in sorted(g["scheme"].unique())}}
                           for p, g in grid.groupby("p_max_w")]
    return out


def joint_vs_seed(df) -> dict[str, Any] | None:
    """The default scheme (joint) against the seed's method (pipeline) on the same layouts of the
    joint-vs-seed-k4 sweep: pairs, wins / ties / losses (a tie is within 0.1%), median and worst
    gain, median walls. None when the sweep has no such rows."""
    js = df[(df["sweep"] == JOINT) & (df["status"] == "ok") & df["check_ok"]]
    if js.empty:
        return None
    a = js[js["scheme"] == "joint"].set_index("draw")
    b = js[js["scheme"] == "pipeline"].set_index("draw")
    both = a.index.intersection(b.index)
    if len(both) == 0:
        return None
    ratio = a.loc[both, "sbar_bps_hz"] / b.loc[both, "sbar_bps_hz"]
    rows = df[df["sweep"] == JOINT]
    # the seed method's rows of this sweep (new code) against the same draws of monte-carlo-k4
    mc = df[(df["sweep"] == MC) & (df["scheme"] == "pipeline") & (df["status"] == "ok")].set_index("draw")
    same = b.index.intersection(mc.index)
    unchanged = int((np.abs(b.loc[same, "sbar_bps_hz"] - mc.loc[same, "sbar_bps_hz"])
                     <= 1e-9 * mc.loc[same, "sbar_bps_hz"].abs()).sum())
    return {"pipeline_rows_compared": int(len(same)), "pipeline_rows_unchanged": unchanged, "pairs": int(len(both)), "rows": int(len(rows)), "failed": int((rows["status"] != "ok").sum()),
            "median_gain": float(ratio.median() - 1.0), "mean_gain": float(ratio.mean() - 1.0),
            "worst_gain": float(ratio.min() - 1.0), "best_gain": float(ratio.max() - 1.0),
            "joint_wins": int((ratio > 1.0 + TIE).sum()), "ties": int(((ratio - 1.0).abs() <= TIE).sum()),
            "seed_wins": int((ratio < 1.0 - TIE).sum()),
            "joint_ge_seed": int((ratio >= 1.0 - 1e-9).sum()),
            "worst_draws": [int(d) for d in ratio.sort_values().index[:3]],
            "joint_mean_sbar": float(a.loc[both, "sbar_bps_hz"].mean()),
            "seed_mean_sbar": float(b.loc[both, "sbar_bps_hz"].mean())}


def fairness(df) -> dict[str, Any] | None:
    """The price of fairness over the fairness-k4 sweep (the same 100 K = 4 layouts, the default
    scheme and orthogonal TDMA under each objective of FAIR_OBJECTIVES, one commit).

    Per (objective, scheme): the feasible rows, mean S-bar, the smallest average rate (mean and
    median over layouts), the rows whose outcome is ``degraded`` (a solver stage failed and the run
    went on from its last checked point: still checked feasible), the layouts with a silent UAV (average rate below
    ``tpc.model.checker.SILENT_RATE_BPS_HZ``, counted by the sweep's checker columns) and, for the
    default scheme, the S-bar given up against its own sum-rate answer on the same layout
    (median and largest; TDMA's against the default's sum-rate answer too). Then max-min and proportional fairness of the default against TDMA's
    under the same objective (its exact objective value, a tie within TIE), and the default's
    sum-rate rows against those of joint-vs-seed-k4 on the same draws (older code). None when the
    table has no fairness-k4 rows."""
    fs = df[df["sweep"] == FAIR] if "sweep" in df.columns else df.iloc[:0]
    if fs.empty or "objective" not in fs.columns:
        return None
    from tpc.sweep.report import usable

    fs = fs.assign(objective=fs["objective"].fillna("sum"))
    ok = usable(fs)
    base = ok[(ok["scheme"] == "joint") & (ok["objective"] == "sum")].set_index("draw")["sbar_bps_hz"]
    rows = []
    for objective in FAIR_OBJECTIVES:
        for scheme in ("joint", "orthogonal"):
            g = ok[(ok["objective"] == objective) & (ok["scheme"] == scheme)].set_index("draw")
            if g.empty:
                continue
            row: dict[str, Any] = {
                "objective": objective, "scheme": scheme, "rows": int(len(g)),
                "not_ok": int(((fs["objective"] == objective) & (fs["scheme"] == scheme)).sum() - len(g)),
                "mean_sbar": float(g["sbar_bps_hz"].mean()),
                "mean_min_rate": float(g["min_rate_bps_hz"].mean()),
                "median_min_rate": float(g["min_rate_bps_hz"].median()),
                "layouts_with_silent": int((g["silent_uavs"] > 0).sum()),
                "silent_uavs": int(g["silent_uavs"].sum()),
                "degraded": int((g["outcome"] == "degraded").sum()) if "outcome" in g.columns else 0}
            both = g.index.intersection(base.index)
            cost = 1.0 - g.loc[both, "sbar_bps_hz"] / base.loc[both]
            row["sbar_cost_median"] = float(cost.median()) if len(both) else float("nan")
            row["sbar_cost_max"] = float(cost.max()) if len(both) else float("nan")
            rows.append(row)
    vs_tdma = []
    for objective in FAIR_OBJECTIVES[1:]:
        a = ok[(ok["objective"] == objective) & (ok["scheme"] == "joint")].set_index("draw")["objective_value"]
        b = ok[(ok["objective"] == objective) & (ok["scheme"] == "orthogonal")].set_index("draw")["objective_value"]
        both = a.dropna().index.intersection(b.dropna().index)
        if len(both) == 0:
            continue
        d = a.loc[both] - b.loc[both]
        scale = b.loc[both].abs().clip(lower=1e-12)
        vs_tdma.append({"objective": objective, "pairs": int(len(both)),
                        "default_wins": int((d > TIE * scale).sum()), "ties": int((d.abs() <= TIE * scale).sum()),
                        "tdma_wins": int((d < -TIE * scale).sum())})
    old = df[(df["sweep"] == JOINT) & (df["scheme"] == "joint") & (df["status"] == "ok")].set_index("draw")["sbar_bps_hz"]
    same = base.index.intersection(old.index)
    mm = ok[(ok["objective"] == "max-min") & (ok["scheme"] == "joint")]
    rel = (base.loc[same] - old.loc[same]) / old.loc[same]
    return {"rows": int(len(fs)), "layouts": int(fs["draw"].nunique()), "table": rows, "vs_tdma": vs_tdma,
            "sum_vs_joint_sweep": {"pairs": int(len(same)), "within_1e-4": int((rel.abs() <= 1e-4).sum()),
                                   "largest_drop": float(-rel.min()) if len(same) else float("nan"),
                                   "largest_gain": float(rel.max()) if len(same) else float("nan")},
            "max_min_jump": _with_setting(mm, "objective_jump")}


def _with_setting(rows, name: str) -> dict[str, Any]:
    """How many of ``rows`` ran with setting ``name`` at today's default (their ``settings_json``),
    how many with another value and how many predate the setting (it is not in their settings)."""
    from tpc.model.settings import Settings

    now = getattr(Settings(), name)
    counts = {"rows": int(len(rows)), "at_default": 0, "other": 0, "predate": 0, "default": now}
    for text in rows["settings_json"] if "settings_json" in rows.columns else [None] * len(rows):
        try:
            old = json.loads(text) if text else {}
        except ValueError:
            old = {}
        key = "predate" if name not in old else ("at_default" if old[name] == now else "other")
        counts[key] += 1
    return counts


def prune(df) -> dict[str, Any] | None:
    """The default scheme with early candidate pruning on (sweep prune-k4, ``candidate_prune =
    0.025``) against the default, the rule off (fairness-k4's sum-rate rows), on the same draws:
    pairs, bit-identical S-bar, lower by more than 1e-4 relative (the issue-26 tolerance), the
    largest loss and the draws that lose. None without prune-k4 rows."""
    if "sweep" not in df.columns:
        return None
    from tpc.sweep.report import usable

    ok = usable(df)
    on = ok[(ok["sweep"] == PRUNE) & (ok["scheme"] == "joint")].set_index("draw")["sbar_bps_hz"]
    fair = ok[(ok["sweep"] == FAIR) & (ok["scheme"] == "joint")]
    if "objective" in fair.columns:
        fair = fair[fair["objective"].fillna("sum") == "sum"]
    off = fair.set_index("draw")["sbar_bps_hz"]
    both = on.index.intersection(off.index)
    if len(both) == 0:
        return None
    rel = (on.loc[both] - off.loc[both]) / off.loc[both]
    losing = rel[rel < -1e-4].sort_values()
    return {"pairs": int(len(both)), "identical": int((on.loc[both] == off.loc[both]).sum()),
            "lower": int(len(losing)), "higher": int((rel > 1e-4).sum()),
            "largest_loss": float(-rel.min()), "losing_draws": [int(d) for d in losing.index]}


def prune_markdown(n: dict[str, Any]) -> str:
    """REPLICATION.md's sentence on candidate pruning over the sweep (``prune`` of :func:`compute`)."""
    r = n.get("prune") if n.get("available") else None
    if not r:
        return "_The candidate-pruning sweep (`replication/sweeps/prune-k4.toml`) has not been run._"
    draws = ", ".join(map(str, r["losing_draws"])) or "none"
    return (f"With early candidate pruning on (`candidate_prune = 0.025`, sweep prune-k4) the default's S-bar "
            f"is bit-identical to the rule off (the default, sweep fairness-k4) on {r['identical']} of "
            f"{r['pairs']} layouts, lower by more than 1e-4 relative on {r['lower']} (draws {draws}; the "
            f"largest loss {100 * r['largest_loss']:.3f}%) and higher on {r['higher']}; so the rule is off by "
            f"default.")


def fairness_markdown(n: dict[str, Any]) -> str:
    """REPLICATION.md's price-of-fairness table over the sweep (``fairness`` of :func:`compute`)."""
    f = n.get("fairness") if n.get("available") else None
    if not f:
        return ("_The fairness sweep (`replication/sweeps/fairness-k4.toml`, part of `make sweep`) has not "
                "been run; no rows of it are cached._")
    lines = ["| objective | scheme | layouts (checker ok) | mean S-bar | S-bar given up, median / largest | "
             "smallest average rate, mean / median | layouts with a silent UAV | degraded |",
             "|---|---|---|---|---|---|---|---|"]
    for r in f["table"]:
        cost = f"{100 * r['sbar_cost_median']:.1f}% / {100 * r['sbar_cost_max']:.1f}%"
        lines.append(f"| {r['objective']} | {'default' if r['scheme'] == 'joint' else 'TDMA'} | {r['rows']} | "
                     f"{r['mean_sbar']:.3f} | {cost} | {r['mean_min_rate']:.3f} / {r['median_min_rate']:.3f} | "
                     f"{r['layouts_with_silent']} | {r['degraded']} |")
    for v in f["vs_tdma"]:
        lines += ["", f"Under {v['objective']} the default's objective value is higher than TDMA's (under the same "
                  f"objective) by more than {100 * TIE:g}% on {v['default_wins']} of {v['pairs']} layouts, within "
                  f"{100 * TIE:g}% on {v['ties']} and lower by more than {100 * TIE:g}% on {v['tdma_wins']}."]
    s = f["sum_vs_joint_sweep"]
    if s["pairs"]:
        lines += ["", f"The default's sum-rate rows of this sweep against the joint-vs-seed-k4 sweep's on the same "
                  f"{s['pairs']} draws (older code): equal within 1e-4 relative on {s['within_1e-4']}; largest drop "
                  f"{100 * s['largest_drop']:.3f}%, largest gain {100 * s['largest_gain']:.3f}%."]
    j = f.get("max_min_jump")
    if j and j["rows"]:
        lines += ["", f"Of the default's {j['rows']} max-min rows, {j['at_default']} ran with the max-min jump at "
                  f"today's default (`objective_jump` = {j['default']:g}, docs/tpc-model.md §10), {j['other']} with "
                  f"another value and {j['predate']} before the setting existed (without the jump: a resumed `make "
                  "sweep` names such rows stale and `--rerun-stale` re-solves them); the seed-k4 row above and BENCHMARKS.md's issue-24 block measure the "
                  "default with it."]
    return "\n".join(lines)


def _matched(df, sweep: str, scheme: str):
    """S-bar of one scheme's feasible rows of a sweep, indexed by (draw, BS positions)."""
    rows = df[(df["sweep"] == sweep) & (df["scheme"] == scheme) & (df["status"] == "ok") & df["check_ok"]]
    return rows.set_index(["draw", "bs_m_json"])["sbar_bps_hz"]


def joint_vs_baselines(df) -> list[dict[str, Any]]:
    """The default scheme's rows (sweep joint-vs-seed-k4) against each baseline of monte-carlo-k4
    on the same layouts (matched by draw and BS positions): wins / ties / losses, a tie within 0.1%."""
    a = _matched(df, JOINT, "joint")
    out = []
    for base in BASELINES:
        b = _matched(df, MC, base)
        both = a.index.intersection(b.index)
        if len(both) == 0:
            continue
        ratio = a.loc[both] / b.loc[both]
        out.append({"baseline": base, "pairs": int(len(both)), "median_gain": float(ratio.median() - 1.0),
                    "joint_wins": int((ratio > 1.0 + TIE).sum()), "ties": int(((ratio - 1.0).abs() <= TIE).sum()),
                    "baseline_wins": int((ratio < 1.0 - TIE).sum()), "at_tie": _wins_at(ratio)})
    return out


def timing(df=None) -> dict[str, Any]:
    """The sweep table's wall times (one run per row, on the machine and at the commit that ran
    the sweep): median per scheme of monte-carlo-k4, of joint-vs-seed-k4 per scheme, and of
    fairness-k4 per scheme and objective (``scheme [objective]``; an orthogonal row's wall is the
    seed's method's solve it reads its trajectory from)."""
    df = load() if df is None else df
    if df is None:
        return {"available": False}
    ok = df[df["status"] == "ok"]
    if "objective" in ok.columns:
        ok = ok.assign(objective=ok["objective"].fillna("sum"))
    else:
        ok = ok.assign(objective="sum")
    out: dict[str, Any] = {"available": True, "schemes": []}
    for sweep in (MC, JOINT, FAIR):
        for (scheme, objective), g in ok[ok["sweep"] == sweep].groupby(["scheme", "objective"], sort=True):
            label = str(scheme) if objective == "sum" else f"{scheme} [{objective}]"
            out["schemes"].append({"sweep": sweep, "scheme": label, "rows": int(len(g)),
                                   "median_wall_s": float(g["wall_time_s"].median()),
                                   "q25_wall_s": float(g["wall_time_s"].quantile(0.25)),
                                   "q75_wall_s": float(g["wall_time_s"].quantile(0.75)),
                                   "git_commit": sorted(str(c) for c in g["git_commit"].dropna().unique())})
    return out


def markdown(n: dict[str, Any]) -> str:
    if not n.get("available"):
        return "_The sweep has not been run (`make sweep`); no table is cached._"
    lines = [f"{n['mc_layouts']} random layouts with K = {', '.join(map(str, n['mc_K']))} (BSs uniform in a square, "
             f"seed per draw), N = {', '.join(map(str, n['mc_N']))}; "
             f"{n['rows']} rows in all, {n['failed']} failed, {n['timeout']} timed out.", "",
             "| scheme | rows | checker ok | median S-bar | mean S-bar |", "|---|---|---|---|---|"]
    for r in n["mc_schemes"]:
        lines.append(f"| {r['scheme']} | {r['rows']} | {r['checker_ok']} | {r['median_sbar']:.3f} | {r['mean_sbar']:.3f} |")
    lines += ["", f"Pipeline against each baseline on the same layouts (feasible pairs; a tie is within {100 * TIE:g}%):", "",
              "| baseline | pairs | median gain of the pipeline | pipeline better | ties | baseline better |", "|---|---|---|---|---|---|"]
    for g in n["mc_gains"]:
        lines.append(f"| {g['baseline']} | {g['pairs']} | {100 * g['median_gain']:+.1f}% | {g['pipeline_wins']} | {g['ties']} | {g['baseline_wins']} |")
    j = n.get("joint_vs_seed")
    if j:
        lines += ["", f"The default scheme (joint) against the seed's method (pipeline) on the same {j['pairs']} K = 4 "
                  f"layouts (sweep joint-vs-seed-k4, {j['rows']} rows, {j['failed']} not ok):", "",
                  "| mean S-bar seed / default | median gain | mean gain | worst gain | best gain | default better | "
                  "ties | seed better | default >= seed |",
                  "|---|---|---|---|---|---|---|---|---|",
                  f"| {j['seed_mean_sbar']:.3f} / {j['joint_mean_sbar']:.3f} | {100 * j['median_gain']:+.2f}% | "
                  f"{100 * j['mean_gain']:+.2f}% | {100 * j['worst_gain']:+.2f}% | {100 * j['best_gain']:+.2f}% | "
                  f"{j['joint_wins']} | {j['ties']} | {j['seed_wins']} | {j['joint_ge_seed']} of {j['pairs']} |", "",
                  f"The pipeline's S-bar in this sweep equals its S-bar in monte-carlo-k4 (computed by older code) on "
                  f"{j['pipeline_rows_unchanged']} of {j['pipeline_rows_compared']} layouts (within 1e-9 relative)."]
    if n.get("joint_gains"):
        lines += ["", "The default scheme against each baseline of monte-carlo-k4 on the same layouts (matched by draw "
                  f"and BS positions; feasible pairs; a tie is within {100 * TIE:g}%):", "",
                  "| baseline | pairs | median gain of the default | default better | ties | baseline better |",
                  "|---|---|---|---|---|---|"]
        for g in n["joint_gains"]:
            lines.append(f"| {g['baseline']} | {g['pairs']} | {100 * g['median_gain']:+.1f}% | {g['joint_wins']} | "
                         f"{g['ties']} | {g['baseline_wins']} |")
    for key, label in (("grid_by_k", "K"), ("grid_by_pmax", "p_max_w")):
        rows = n[key]
        if not rows:
            continue
        schemes = sorted({s for r in rows for s in r if s not in ("K", "p_max_w")})
        lines += ["", f"Grid sweep, mean S-bar (bit/s/Hz) by {label}:", "",
                  "| " + label + " | " + " | ".join(schemes) + " |", "|---" * (len(schemes) + 1) + "|"]
        for r in rows:
            lines.append(f"| {r[label]:g} | " + " | ".join(f"{r.get(s, np.nan):.3f}" for s in schemes) + " |")
    return "\n".join(lines)
