"""Figures of the sweep table (``results/sweep/results.parquet``, written by ``replication.run_sweep``):

    figures/sweep_sbar_cdf.png      CDF of S-bar over the random layouts, per scheme
    figures/sweep_gain.png          the pipeline's gain over each baseline, per layout (paired)
    figures/sweep_sbar_vs_pmax.png  S-bar versus P_max, one panel per K
    figures/sweep_sbar_vs_k.png     S-bar versus K, one panel per P_max
    figures/sweep_runtime_vs_k.png  wall time versus K, per scheme with its own computation

Only rows with ``status == "ok"`` AND a feasible checker verdict enter a statistic; the number of
rows left out (failed, timed out, or, for the layered initial trajectory, violating separation)
is written on each figure. The CDF and gain figures use the rows of the sweep ``--mc-sweep``
(default "monte-carlo-k4"), the versus-K/P_max figures those of ``--grid-sweep`` (default
"grid-k-pmax"), each falling back to the whole table when the table has no such sweep; the
run-time figure uses every row. One colour per scheme, the same in every figure
(:data:`SCHEME_COLOURS`). Nothing is solved here.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from replication.common import FIGURES, RESULTS  # noqa: E402

#: Scheme -> colour (matplotlib tab10), shared by every sweep figure.
SCHEME_COLOURS = {
    "pipeline": "#1f77b4",
    "full-horizon": "#ff7f0e",
    "trajectory-only": "#2ca02c",
    "orthogonal": "#d62728",
    "power-only": "#9467bd",
    "initial": "#7f7f7f",
    "joint": "#000000",
}
SCHEME_LABELS = {
    "pipeline": "pipeline (fly-hover-fly)",
    "full-horizon": "full-horizon SCA",
    "trajectory-only": "trajectory only (P_max)",
    "orthogonal": "TDMA on pipeline trajectory",
    "power-only": "power only (initial trajectory)",
    "initial": "layered initial, P_max",
    "joint": "joint (default scheme)",
}
ORDER = tuple(SCHEME_COLOURS)
#: Schemes whose wall time is their own computation (initial and orthogonal reuse the pipeline's).
OWN_TIME = ("pipeline", "full-horizon", "trajectory-only", "power-only")
TABLE = RESULTS / "sweep" / "results.parquet"


def _schemes(df: pd.DataFrame) -> list[str]:
    present = set(df.scheme)
    return [s for s in ORDER if s in present] + sorted(present - set(ORDER))


def _colour(scheme: str) -> str:
    return SCHEME_COLOURS.get(scheme, "#17becf")


def _label(scheme: str) -> str:
    return SCHEME_LABELS.get(scheme, scheme)


def usable(df: pd.DataFrame) -> pd.DataFrame:
    """Rows that ran and whose trajectory passed the exact checker."""
    return df[(df.status == "ok") & df.check_ok.fillna(False).astype(bool) & df.sbar_bps_hz.notna()]


def _excluded_note(df: pd.DataFrame) -> str:
    n_fail = int((df.status == "failed").sum())
    n_to = int((df.status == "timeout").sum())
    n_bad = int(((df.status == "ok") & ~df.check_ok.fillna(False).astype(bool)).sum())
    parts = [f"{n} {what}" for n, what in ((n_fail, "failed"), (n_to, "timed out"),
                                           (n_bad, "checker-violating")) if n]
    return "left out: " + (", ".join(parts) if parts else "none")


def pick(df: pd.DataFrame, sweep: str) -> pd.DataFrame:
    """Rows of one sweep, or the whole table when it has none of that sweep."""
    sub = df[df.sweep == sweep]
    return sub if len(sub) else df


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
    return path


def _note(ax, text: str) -> None:
    ax.text(0.99, 0.01, text, transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.35")


def cdf_figure(df: pd.DataFrame, path: Path) -> Path:
    good = usable(df)
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    for scheme in _schemes(df):
        x = np.sort(good[good.scheme == scheme].sbar_bps_hz.to_numpy())
        n_all = int((df.scheme == scheme).sum())
        if not len(x):
            continue
        y = np.arange(1, len(x) + 1) / len(x)
        ax.step(x, y, where="post", color=_colour(scheme), lw=1.6,
                label=f"{_label(scheme)} ({len(x)}/{n_all}, median {np.median(x):.2f})")
    ax.set_xlabel("average sum rate S-bar over the N slots (bit/s/Hz)")
    ax.set_ylabel("fraction of layouts with S-bar <= x")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left")
    layouts = df.groupby(["sweep", "scenario_json"]).ngroups
    K = sorted(df.K.unique().tolist())
    ax.set_title(f"CDF of S-bar over {layouts} random layouts (K = {', '.join(map(str, K))})", fontsize=10)
    _note(ax, _excluded_note(df))
    fig.tight_layout()
    return _save(fig, path)


def paired(df: pd.DataFrame) -> pd.DataFrame:
    """S-bar per layout (rows: sweep + scenario) and scheme (columns), usable rows only."""
    good = usable(df)
    return good.pivot_table(index=["sweep", "scenario_json"], columns="scheme", values="sbar_bps_hz",
                            aggfunc="first")


def gain_figure(df: pd.DataFrame, path: Path) -> Path:
    table = paired(df)
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    baselines = [s for s in _schemes(df) if s != "pipeline" and s in table.columns]
    data, labels, colours = [], [], []
    if "pipeline" in table.columns:
        for b in baselines:
            both = table[["pipeline", b]].dropna()
            both = both[both[b] > 0]
            if not len(both):
                continue
            data.append(100.0 * (both["pipeline"] / both[b] - 1.0).to_numpy())
            labels.append(f"vs {_label(b)}\n(n = {len(both)})")
            colours.append(_colour(b))
    if data:
        pos = np.arange(len(data))
        box = ax.boxplot(data, positions=pos, orientation="horizontal", widths=0.55, patch_artist=True,
                         showfliers=True, flierprops={"markersize": 3}, medianprops={"color": "k"})
        for patch, c in zip(box["boxes"], colours):
            patch.set_facecolor(c)
            patch.set_alpha(0.45)
        for i, d in enumerate(data):
            ax.text(np.median(d), i - 0.36, f"median {np.median(d):+.1f} %", fontsize=7, ha="center",
                    va="bottom")
        ax.set_yticks(pos, labels, fontsize=7.5)
        ax.set_ylim(len(data) - 0.4, -0.7)  # first baseline on top
        ax.axvline(0.0, color="k", lw=0.8)
    else:
        ax.text(0.5, 0.5, "no paired rows", transform=ax.transAxes, ha="center")
    ax.set_xlabel("gain of the pipeline in S-bar over the baseline, same layout (%)")
    ax.grid(alpha=0.3, axis="x")
    ax.set_title("pipeline versus each baseline, paired per layout", fontsize=10)
    _note(ax, _excluded_note(df))
    fig.tight_layout()
    return _save(fig, path)


def _summary(good: pd.DataFrame, by: list[str], value: str) -> pd.DataFrame:
    g = good.groupby(by)[value]
    return pd.DataFrame({"median": g.median(), "q25": g.quantile(0.25), "q75": g.quantile(0.75),
                         "n": g.size()}).reset_index()


def _lines(ax, good: pd.DataFrame, x: str, schemes: list[str], value: str = "sbar_bps_hz") -> None:
    for scheme in schemes:
        sub = good[good.scheme == scheme]
        if not len(sub):
            continue
        s = _summary(sub, [x], value).sort_values(x)
        ax.plot(s[x], s["median"], "-o", color=_colour(scheme), ms=3.5, lw=1.4, label=_label(scheme))
        ax.fill_between(s[x], s["q25"], s["q75"], color=_colour(scheme), alpha=0.15, lw=0)


def _panels(df: pd.DataFrame, path: Path, panel: str, x: str, title, xlabel: str, suptitle: str,
            log_x: bool = False) -> Path:
    """One panel per value of ``panel``, S-bar versus ``x`` per scheme (median and IQR)."""
    good = usable(df)
    values = sorted(df[panel].unique().tolist())
    fig, axes = plt.subplots(1, len(values), figsize=(3.4 * len(values) + 1.0, 4.0), squeeze=False, sharey=True)
    for ax, v in zip(axes[0], values):
        _lines(ax, good[good[panel] == v], x, _schemes(df))
        if log_x:
            ax.set_xscale("log")
        else:
            ax.set_xticks(sorted(df[x].unique().tolist()))
        ax.set_xlabel(xlabel)
        ax.set_title(title(v), fontsize=10)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("S-bar (bit/s/Hz), median and IQR")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle(suptitle, fontsize=11)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.text(0.99, 0.01, _excluded_note(df), ha="right", va="bottom", fontsize=7, color="0.35")
    return _save(fig, path)


def vs_pmax_figure(df: pd.DataFrame, path: Path) -> Path:
    return _panels(df, path, "K", "p_max_w", lambda K: f"K = {K}", "P_max (W)",
                   "average sum rate versus the power budget", log_x=True)


def vs_k_figure(df: pd.DataFrame, path: Path) -> Path:
    return _panels(df, path, "p_max_w", "K", lambda P: f"P_max = {P:g} W", "K (UAV-BS pairs)",
                   "average sum rate versus the number of UAV-BS pairs")


def runtime_figure(df: pd.DataFrame, path: Path) -> Path:
    good = df[(df.status == "ok") & df.wall_time_s.notna()]
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    schemes = [s for s in _schemes(df) if s in OWN_TIME]
    _lines(ax, good, "K", schemes, value="wall_time_s")
    ax.set_yscale("log")
    ax.set_xlabel("K (UAV-BS pairs)")
    ax.set_xticks(sorted(df.K.unique().tolist()))
    ax.set_ylabel("wall time (s), median and IQR")
    ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7.5, loc="upper left")
    N = sorted(df.N.unique().tolist())
    ax.set_title(f"run time of each scheme's own computation versus K\n(N = {', '.join(map(str, N))}; "
                 "one core per task)", fontsize=10)
    n_to = int(((df.status == "timeout") & df.scheme.isin(schemes)).sum())
    _note(ax, f"timed out (not shown): {n_to}; full-horizon excludes the pipeline run giving its start")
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
    return [
        cdf_figure(mc, out / "sweep_sbar_cdf.png"),
        gain_figure(mc, out / "sweep_gain.png"),
        vs_pmax_figure(grid, out / "sweep_sbar_vs_pmax.png"),
        vs_k_figure(grid, out / "sweep_sbar_vs_k.png"),
        runtime_figure(df, out / "sweep_runtime_vs_k.png"),
    ]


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
