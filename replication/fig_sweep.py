"""Figures of the sweep table (``results/sweep/results.parquet``, written by ``replication.run_sweep``):

    figures/sweep_sbar_cdf.png      CDF of S-bar over the random layouts, per scheme
    figures/sweep_gain.png          the pipeline's gain over each baseline, per layout (paired)
    figures/sweep_sbar_vs_pmax.png  S-bar versus P_max, one panel per K
    figures/sweep_sbar_vs_k.png     S-bar versus K, one panel per P_max
    figures/sweep_runtime_vs_k.png  wall time versus K, per scheme with its own computation
    figures/sweep_fairness.png      the price of fairness: S-bar against the smallest average rate,
                                    per layout and objective (sweep ``fairness-k4``; drawn when the
                                    table has its rows)

Only rows with ``status == "ok"`` AND a feasible checker verdict enter a statistic; the number of
rows left out (failed, timed out, or, for the layered initial trajectory, violating separation)
is written on each figure. The CDF and gain figures use the rows of the sweep ``--mc-sweep``
(default "monte-carlo-k4"), the versus-K/P_max figures those of ``--grid-sweep`` (default
"grid-k-pmax"), each falling back to the whole table when the table has no such sweep; the
run-time figure uses every row. One colour per scheme, the same in every figure
(:data:`SCHEME_COLOURS`). Nothing is solved here. The figures are drawn by
:mod:`tpc.sweep.report` (``tpc sweep-report`` draws the same for any sweep); this module picks the
replication's rows and names.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from replication.common import FIGURES, RESULTS  # noqa: E402

from tpc.schemes import registry as schemes  # noqa: E402
from tpc.sweep import report  # noqa: E402  (the figures themselves: tpc sweep-report draws the same)

SCHEME_COLOURS = report.SCHEME_COLOURS
SCHEME_LABELS = report.SCHEME_LABELS
ORDER = report.ORDER
#: Schemes whose wall time is their own computation (the registry's, tpc.schemes.registry.own_time: initial and
#: orthogonal reuse the pipeline's); the replication's run-time figure leaves the joint scheme's out,
#: as it always did.
OWN_TIME = tuple(s for s in schemes.own_time() if s != "joint")
TABLE = RESULTS / "sweep" / "results.parquet"

usable = report.usable
paired = report.paired
_excluded_note = report.excluded_note


def pick(df: pd.DataFrame, sweep: str) -> pd.DataFrame:
    """Rows of one sweep, or the whole table when it has none of that sweep."""
    sub = df[df.sweep == sweep]
    return sub if len(sub) else df


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
    return path


def cdf_figure(df: pd.DataFrame, path: Path) -> Path:
    return _save(report.cdf_figure(df), path)


def gain_figure(df: pd.DataFrame, path: Path) -> Path:
    return _save(report.gain_figure(df, "pipeline"), path)


def vs_pmax_figure(df: pd.DataFrame, path: Path) -> Path:
    return _save(report.vs_pmax_figure(df), path)


def vs_k_figure(df: pd.DataFrame, path: Path) -> Path:
    return _save(report.vs_k_figure(df), path)


def runtime_figure(df: pd.DataFrame, path: Path) -> Path:
    return _save(report.runtime_figure(df, OWN_TIME), path)


#: Marker and label of each (scheme, objective) of the fairness figure, in drawing order.
FAIRNESS_SERIES = (("orthogonal", "max-min", "x", "TDMA, max-min"),
                   ("joint", "sum", "o", "default, sum rate"),
                   ("joint", "proportional", "s", "default, proportional fairness"),
                   ("joint", "max-min", "^", "default, max-min"))


def fairness_figure(df: pd.DataFrame, path: Path, sweep: str = "fairness-k4") -> Path | None:
    """S-bar against the smallest average rate of each layout of ``sweep``, one series per
    (scheme, objective) of :data:`FAIRNESS_SERIES`, rows usable as everywhere here (ok and checked
    feasible); None (nothing written) when the table has no rows of ``sweep``."""
    sub = df[df.sweep == sweep] if "objective" in df.columns else df.iloc[:0]
    if sub.empty:
        return None
    sub = sub.assign(objective=sub["objective"].fillna("sum"))
    ok = usable(sub)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colours = {"sum": "tab:blue", "proportional": "tab:green", "max-min": "tab:red"}
    for scheme, objective, marker, label in FAIRNESS_SERIES:
        g = ok[(ok["scheme"] == scheme) & (ok["objective"] == objective)]
        if g.empty:
            continue
        ax.scatter(g["min_rate_bps_hz"], g["sbar_bps_hz"], s=16, marker=marker, label=f"{label} ({len(g)})",
                   color="0.4" if scheme == "orthogonal" else colours[objective], alpha=0.75,
                   linewidths=0.8 if marker == "x" else 0)
    left = len(sub) - len(ok)
    ax.set_xlabel("smallest average rate min_k R_bar_k (bit/s/Hz)")
    ax.set_ylabel("S-bar (bit/s/Hz)")
    ax.set_title(f"The price of fairness: {sub['draw'].nunique()} random K = 4 layouts"
                 + (f" ({left} rows left out)" if left else ""), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    return _save(fig, path)


def make_all(df: pd.DataFrame, out: Path, mc_sweep: str = "monte-carlo-k4",
             grid_sweep: str = "grid-k-pmax", joint_sweep: str = "joint-vs-seed-k4") -> list[Path]:
    mc, grid = pick(df, mc_sweep), pick(df, grid_sweep)
    # the default scheme ran in a sweep of its own on the same layouts (same draw rule and seed):
    # its rows join the Monte-Carlo figures, keyed by the same scenario
    # (the BS positions of draw d agree; the scenario's name differs), so rows are matched by draw
    joint = df[(df.sweep == joint_sweep) & (df.scheme == "joint")]
    if len(joint) and (mc.sweep == mc_sweep).any():
        layout = mc.drop_duplicates("draw").set_index("draw")
        joint = joint[joint.draw.isin(layout.index)]
        joint = joint[joint.bs_m_json.to_numpy() == layout.loc[joint.draw, "bs_m_json"].to_numpy()]
        joint = joint.assign(sweep=mc_sweep, scenario_json=layout.loc[joint.draw, "scenario_json"].to_numpy())
        mc = pd.concat([mc, joint], ignore_index=True)
    written = [
        cdf_figure(mc, out / "sweep_sbar_cdf.png"),
        gain_figure(mc, out / "sweep_gain.png"),
        vs_pmax_figure(grid, out / "sweep_sbar_vs_pmax.png"),
        vs_k_figure(grid, out / "sweep_sbar_vs_k.png"),
        runtime_figure(df, out / "sweep_runtime_vs_k.png"),
        fairness_figure(df, out / "sweep_fairness.png"),
    ]
    return [p for p in written if p is not None]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m replication.fig_sweep", description=__doc__.splitlines()[0])
    ap.add_argument("--table", type=Path, default=TABLE, help="results.parquet of a sweep folder")
    ap.add_argument("--out", type=Path, default=FIGURES, help="figure folder (default figures/)")
    ap.add_argument("--mc-sweep", default="monte-carlo-k4", help="sweep name for the CDF and gain figures")
    ap.add_argument("--grid-sweep", default="grid-k-pmax", help="sweep name for the K / P_max figures")
    args = ap.parse_args(argv)
    if not args.table.is_file():
        print(f"fig_sweep: error: no sweep table '{args.table}'; run `make sweep` (replication.run_sweep) first",
              file=sys.stderr)
        return 2
    df = pd.read_parquet(args.table)
    if not len(df):
        print(f"fig_sweep: error: the sweep table '{args.table}' has no rows", file=sys.stderr)
        return 2
    for path in make_all(df, args.out, args.mc_sweep, args.grid_sweep):
        print(f"  {path}: written")
    counts = json.dumps(df.groupby("status").size().to_dict())
    print(f"fig_sweep: {len(df)} rows ({counts}) from {args.table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
