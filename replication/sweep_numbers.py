"""Numbers REPLICATION.md quotes from the sweep table (`make sweep`), and its summary table.

The table is cached in ``replication/sweep-results.parquet`` (committed; `make sweep` rewrites
it), so `make replicate` can regenerate the sweep figures and numbers without re-running hours
of solves. Without that file the sweep section is reported as not run.

Wall times are left out of these numbers (they are the sweep machine's, and REPLICATION.md holds
only what a re-run reproduces); :func:`timing` gives them to TIMINGS.md (`make timings`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from replication.common import REPO
from tpc.schemes import registry as schemes

#: Relative S-bar difference within which two schemes tie: a win is by more than this, a loss too
#: (the rule of every wins / ties / losses count here and of claims.TIE).
TIE = 1e-3

TABLE = REPO / "replication" / "sweep-results.parquet"
MC, GRID, JOINT = "monte-carlo-k4", "grid-k-pmax", "joint-vs-seed-k4"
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
    the sweep): median per scheme of monte-carlo-k4, and of joint-vs-seed-k4 per scheme."""
    df = load() if df is None else df
    if df is None:
        return {"available": False}
    ok = df[df["status"] == "ok"]
    out: dict[str, Any] = {"available": True, "schemes": []}
    for sweep in (MC, JOINT):
        for scheme, g in ok[ok["sweep"] == sweep].groupby("scheme"):
            out["schemes"].append({"sweep": sweep, "scheme": str(scheme), "rows": int(len(g)),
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
