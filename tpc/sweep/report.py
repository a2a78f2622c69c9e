"""The report of a sweep table: a summary per scheme and the figures (``tpc sweep-report DIR``).

    tpc sweep-report DIR [--reference SCHEME] [--out FOLDER]

``DIR`` is a sweep's output folder (its ``results.parquet`` and the parts not merged yet,
:func:`tpc.sweep.read_table`) or a sweep table file itself. Written to ``FOLDER`` (default
``DIR/report``), each file atomically through :class:`tpc.io.output_file.OutputFile`:

    summary.csv                one row per (objective, scheme): :data:`SUMMARY_COLUMNS`
    sweep_sbar_cdf.png         CDF of S-bar over the layouts, per scheme
    sweep_gain.png             the reference scheme's gain over each other scheme, per layout (paired)
    sweep_sbar_vs_pmax.png     S-bar versus P_max, one panel per K       (when P_max varies)
    sweep_sbar_vs_k.png        S-bar versus K, one panel per P_max       (when K varies)
    sweep_runtime_vs_k.png     wall time versus K, per scheme with its own computation (when K varies)

Only rows with ``status == "ok"`` AND a feasible checker verdict enter a statistic (:func:`usable`);
the number of rows left out (failed, timed out, or checker-violating: the layered ``initial``
trajectory may break the separation) is written on each figure and in ``summary.csv``. One colour
per scheme, the same in every figure (:data:`SCHEME_COLOURS`; another scheme gets a colour of its
own). Nothing is solved here. The replication's sweep figures (``replication/fig_sweep.py``) are
these functions on the replication's table.

The figure functions return a matplotlib Figure; :func:`write_report` draws and writes them. The
report pairs layouts across sweeps (the same scenario but for its name, :data:`LAYOUT_KEY`); with
several objectives (``[sweep] objectives``) ``summary.csv`` has a block per objective and the
figures show the ``sum`` rows (S-bar).
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from tpc.schemes import registry  # noqa: E402  (report.schemes is a function here)
from tpc.core.errors import InputError  # noqa: E402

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
#: Colours of schemes not in :data:`SCHEME_COLOURS` (plug-in schemes), in order of their names.
EXTRA_COLOURS = ("#17becf", "#bcbd22", "#e377c2", "#8c564b", "#aec7e8", "#ffbb78")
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
#: Schemes whose wall time is their own computation (the registry's, :func:`tpc.schemes.registry.own_time`:
#: initial and orthogonal reuse the pipeline's).
OWN_TIME = registry.own_time()
#: Columns a table needs for a report.
REQUIRED_COLUMNS = ("sweep", "scheme", "status", "check_ok", "sbar_bps_hz", "scenario_json", "K", "p_max_w")
#: Columns of ``summary.csv`` (:func:`summary_table`).
SUMMARY_COLUMNS = ("objective", "scheme", "rows", "usable", "left_out", "sbar_median_bps_hz", "sbar_q25_bps_hz",
                   "sbar_q75_bps_hz", "paired_with_reference", "reference_gain_median_pct",
                   "reference_at_least_as_good", "degraded", "wall_time_median_s")
SUMMARY_CSV = "summary.csv"


def schemes(df: pd.DataFrame) -> list[str]:
    """The schemes of ``df``: the known ones in :data:`ORDER`, then the others by name."""
    present = set(df.scheme)
    return [s for s in ORDER if s in present] + sorted(present - set(ORDER))


def colour(scheme: str, df: pd.DataFrame | None = None) -> str:
    """The colour of ``scheme``; a plug-in scheme's is its place among the table's others."""
    if scheme in SCHEME_COLOURS:
        return SCHEME_COLOURS[scheme]
    others = [] if df is None else [s for s in schemes(df) if s not in SCHEME_COLOURS]
    i = others.index(scheme) if scheme in others else 0
    return EXTRA_COLOURS[i % len(EXTRA_COLOURS)]


def label(scheme: str) -> str:
    return SCHEME_LABELS.get(scheme, scheme)


def _ok_check(df: pd.DataFrame) -> pd.Series:
    return df.check_ok.fillna(False).astype(bool)


def usable(df: pd.DataFrame) -> pd.DataFrame:
    """Rows that ran and whose trajectory passed the exact checker."""
    return df[(df.status == "ok") & _ok_check(df) & df.sbar_bps_hz.notna()]


def excluded_note(df: pd.DataFrame) -> str:
    """``left out: 2 failed, 1 timed out, 4 checker-violating`` (or ``none``)."""
    n_fail = int((df.status == "failed").sum())
    n_to = int((df.status == "timeout").sum())
    n_bad = int(((df.status == "ok") & ~_ok_check(df)).sum())
    parts = [f"{n} {what}" for n, what in ((n_fail, "failed"), (n_to, "timed out"),
                                           (n_bad, "checker-violating")) if n]
    return "left out: " + (", ".join(parts) if parts else "none")


#: The columns that identify one layout in :func:`paired` and :func:`cdf_figure` (the
#: replication's); :func:`write_report` pairs by :data:`LAYOUT_KEY` instead.
SWEEP_LAYOUT = ("sweep", "scenario_json")
#: Column :func:`with_layout_key` adds: the scenario without its name, so that the same layout in
#: two sweeps (e.g. a scheme run in a sweep of its own on the same draws) pairs.
LAYOUT_KEY = "layout_key"


def with_layout_key(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with the column :data:`LAYOUT_KEY`: ``scenario_json`` without the scenario's name."""
    import json

    def key(text):
        if not isinstance(text, str):
            return text
        table = json.loads(text)
        table.pop("name", None) if isinstance(table, dict) else None
        return json.dumps(table, sort_keys=True)

    return df.assign(**{LAYOUT_KEY: [key(t) for t in df.scenario_json.tolist()]})


def paired(df: pd.DataFrame, index: tuple[str, ...] = SWEEP_LAYOUT) -> pd.DataFrame:
    """S-bar per layout (rows: ``index``, default sweep + scenario) and scheme (columns), usable
    rows only."""
    good = usable(df)
    return good.pivot_table(index=list(index), columns="scheme", values="sbar_bps_hz", aggfunc="first")


def _note(ax, text: str) -> None:
    ax.text(0.99, 0.01, text, transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.35")


def cdf_figure(df: pd.DataFrame, index: tuple[str, ...] = SWEEP_LAYOUT):
    """CDF of S-bar over the layouts (counted by ``index``), one step line per scheme (usable rows)."""
    good = usable(df)
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    for scheme in schemes(df):
        x = np.sort(good[good.scheme == scheme].sbar_bps_hz.to_numpy())
        n_all = int((df.scheme == scheme).sum())
        if not len(x):
            continue
        y = np.arange(1, len(x) + 1) / len(x)
        ax.step(x, y, where="post", color=colour(scheme, df), lw=1.6,
                label=f"{label(scheme)} ({len(x)}/{n_all}, median {np.median(x):.2f})")
    ax.set_xlabel("average sum rate S-bar over the N slots (bit/s/Hz)")
    ax.set_ylabel("fraction of layouts with S-bar <= x")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left")
    layouts = df.groupby(list(index)).ngroups
    K = sorted(df.K.unique().tolist())
    ax.set_title(f"CDF of S-bar over {layouts} random layouts (K = {', '.join(map(str, K))})", fontsize=10)
    _note(ax, excluded_note(df))
    fig.tight_layout()
    return fig


def gains_pct(table: pd.DataFrame, reference: str, other: str) -> np.ndarray:
    """100 (S-bar_reference / S-bar_other - 1) over the layouts where both are usable and the
    other's S-bar is > 0 (``table``: :func:`paired`)."""
    if reference not in table.columns or other not in table.columns:
        return np.zeros(0)
    both = table[[reference, other]].dropna()
    both = both[both[other] > 0]
    return 100.0 * (both[reference] / both[other] - 1.0).to_numpy()


def gain_figure(df: pd.DataFrame, reference: str = "pipeline", index: tuple[str, ...] = SWEEP_LAYOUT):
    """Box plots of the reference scheme's gain in S-bar over each other scheme, same layout
    (:func:`paired` by ``index``)."""
    table = paired(df, index)
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    baselines = [s for s in schemes(df) if s != reference and s in table.columns]
    data, labels, colours = [], [], []
    if reference in table.columns:
        for b in baselines:
            gains = gains_pct(table, reference, b)
            if not len(gains):
                continue
            data.append(gains)
            labels.append(f"vs {label(b)}\n(n = {len(gains)})")
            colours.append(colour(b, df))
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
    name = "the pipeline" if reference == "pipeline" else reference
    ax.set_xlabel(f"gain of {name} in S-bar over the baseline, same layout (%)")
    ax.grid(alpha=0.3, axis="x")
    ax.set_title(f"{reference} versus each baseline, paired per layout", fontsize=10)
    _note(ax, excluded_note(df))
    fig.tight_layout()
    return fig


def _quartiles(good: pd.DataFrame, by: list[str], value: str) -> pd.DataFrame:
    g = good.groupby(by)[value]
    return pd.DataFrame({"median": g.median(), "q25": g.quantile(0.25), "q75": g.quantile(0.75),
                         "n": g.size()}).reset_index()


def _lines(ax, good: pd.DataFrame, x: str, names: list[str], df: pd.DataFrame, value: str = "sbar_bps_hz") -> None:
    for scheme in names:
        sub = good[good.scheme == scheme]
        if not len(sub):
            continue
        s = _quartiles(sub, [x], value).sort_values(x)
        ax.plot(s[x], s["median"], "-o", color=colour(scheme, df), ms=3.5, lw=1.4, label=label(scheme))
        ax.fill_between(s[x], s["q25"], s["q75"], color=colour(scheme, df), alpha=0.15, lw=0)


def _panels(df: pd.DataFrame, panel: str, x: str, title, xlabel: str, suptitle: str, log_x: bool = False):
    """One panel per value of ``panel``, S-bar versus ``x`` per scheme (median and IQR)."""
    good = usable(df)
    values = sorted(df[panel].unique().tolist())
    fig, axes = plt.subplots(1, len(values), figsize=(3.4 * len(values) + 1.0, 4.0), squeeze=False, sharey=True)
    for ax, v in zip(axes[0], values):
        _lines(ax, good[good[panel] == v], x, schemes(df), df)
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
    fig.text(0.99, 0.01, excluded_note(df), ha="right", va="bottom", fontsize=7, color="0.35")
    return fig


def vs_pmax_figure(df: pd.DataFrame):
    return _panels(df, "K", "p_max_w", lambda K: f"K = {K}", "P_max (W)",
                   "average sum rate versus the power budget", log_x=True)


def vs_k_figure(df: pd.DataFrame):
    return _panels(df, "p_max_w", "K", lambda P: f"P_max = {P:g} W", "K (UAV-BS pairs)",
                   "average sum rate versus the number of UAV-BS pairs")


def runtime_figure(df: pd.DataFrame, own_time: tuple[str, ...] = OWN_TIME):
    """Wall time versus K of the schemes whose time is their own computation (median and IQR)."""
    good = df[(df.status == "ok") & df.wall_time_s.notna()]
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    names = [s for s in schemes(df) if s in own_time]
    _lines(ax, good, "K", names, df, value="wall_time_s")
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
    n_to = int(((df.status == "timeout") & df.scheme.isin(names)).sum())
    _note(ax, f"timed out (not shown): {n_to}; full-horizon excludes the pipeline run giving its start")
    fig.tight_layout()
    return fig


def default_reference(df: pd.DataFrame) -> str:
    """``pipeline`` if the table has it, else ``joint``, else its first scheme."""
    names = schemes(df)
    return next((s for s in ("pipeline", "joint") if s in names), names[0] if names else "pipeline")


def _objectives(df: pd.DataFrame) -> pd.Series:
    if "objective" not in df.columns:
        return pd.Series("sum", index=df.index)
    return df["objective"].fillna("sum")


def summary_table(df: pd.DataFrame, reference: str) -> pd.DataFrame:
    """One row per (objective, scheme): rows, usable rows, those left out, S-bar median and
    quartiles, and against ``reference`` on the same layouts: how many pairs, the median gain of
    the reference in percent and the share of pairs where the reference is at least as good
    (layouts paired by :data:`LAYOUT_KEY`, across sweeps); degraded rows (``outcome``) and the
    median wall time."""
    df = with_layout_key(df.assign(objective=_objectives(df)))
    out = []
    for objective in sorted(df.objective.unique()):
        sub = df[df.objective == objective]
        table = paired(sub, (LAYOUT_KEY,))
        good = usable(sub)
        for scheme in schemes(sub):
            rows = sub[sub.scheme == scheme]
            sbar = good[good.scheme == scheme].sbar_bps_hz
            gains = gains_pct(table, reference, scheme) if scheme != reference else np.zeros(0)
            wall = rows[(rows.status == "ok")].wall_time_s.dropna() if "wall_time_s" in rows else pd.Series([])
            out.append({
                "objective": objective, "scheme": scheme, "rows": len(rows), "usable": len(sbar),
                "left_out": len(rows) - len(sbar),
                "sbar_median_bps_hz": float(sbar.median()) if len(sbar) else math.nan,
                "sbar_q25_bps_hz": float(sbar.quantile(0.25)) if len(sbar) else math.nan,
                "sbar_q75_bps_hz": float(sbar.quantile(0.75)) if len(sbar) else math.nan,
                "paired_with_reference": len(gains),
                "reference_gain_median_pct": float(np.median(gains)) if len(gains) else math.nan,
                "reference_at_least_as_good": float(np.mean(gains >= 0.0)) if len(gains) else math.nan,
                "degraded": int((rows.outcome == "degraded").sum()) if "outcome" in rows else 0,
                "wall_time_median_s": float(wall.median()) if len(wall) else math.nan,
            })
    return pd.DataFrame(out, columns=list(SUMMARY_COLUMNS))


def format_summary(summary: pd.DataFrame, reference: str) -> str:
    """``summary`` as an aligned text table (what ``tpc sweep-report`` prints)."""
    def num(v, fmt):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

    head = (f"{'objective':<12} {'scheme':<16} {'rows':>5} {'usable':>6}  {'S-bar median [IQR] bit/s/Hz':<30}"
            f" {'gain of ' + reference + ' %':>22} {'ref >= it':>9} {'wall s':>8}")
    lines = [head]
    for r in summary.itertuples(index=False):
        iqr = f"{num(r.sbar_median_bps_hz, '.4f')} [{num(r.sbar_q25_bps_hz, '.3f')}, {num(r.sbar_q75_bps_hz, '.3f')}]"
        share = "-" if math.isnan(r.reference_at_least_as_good) else (
            f"{round(r.reference_at_least_as_good * r.paired_with_reference)}/{r.paired_with_reference}")
        lines.append(f"{r.objective:<12} {r.scheme:<16} {r.rows:>5} {r.usable:>6}  {iqr:<30}"
                     f" {num(r.reference_gain_median_pct, '+.2f'):>22} {share:>9} {num(r.wall_time_median_s, '.3g'):>8}")
    return "\n".join(lines)


@dataclasses.dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote: the summary table and every file, in order."""

    summary: pd.DataFrame
    reference: str
    rows: int
    files: tuple[Path, ...]


def read_sweep_table(source: str | Path) -> pd.DataFrame:
    """The sweep table of a sweep folder (:func:`tpc.sweep.read_table`, parts included) or of a
    Parquet file; one :class:`InputError` line when it is neither, has no rows or lacks a
    column a report needs (:data:`REQUIRED_COLUMNS`)."""
    from tpc.sweep.table import PARTS_DIR, RESULTS_FILE, read_table

    source = Path(source)
    try:
        if source.is_dir():
            if not (source / RESULTS_FILE).is_file() and not (source / PARTS_DIR).is_dir():
                raise InputError(f"sweep folder '{source}': has no {RESULTS_FILE} (is it a `tpc sweep --out` folder?)")
            df = read_table(source)
        elif source.is_file():
            df = pd.read_parquet(io.BytesIO(source.read_bytes()))
        else:
            raise InputError(f"sweep table '{source}': does not exist (give a `tpc sweep --out` folder or its "
                             f"{RESULTS_FILE})")
    except InputError:
        raise
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise InputError(f"sweep table '{source}': cannot be read as Parquet "
                         f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"sweep table '{source}': has no column '{missing[0]}'; not a `tpc sweep` table")
    if not len(df):
        raise InputError(f"sweep table '{source}': has no rows yet")
    return df


def write_report(source: str | Path, out: str | Path | None = None, reference: str | None = None, *,
                 overwrite: bool = True) -> Report:
    """Read the sweep table of ``source`` (:func:`read_sweep_table`) and write ``summary.csv`` and
    the figures (module docstring) into ``out`` (default ``source/report``, or beside a table
    file), each checked before anything is drawn and written atomically
    (:class:`tpc.io.output_file.OutputFile`: a regular file is replaced, nothing inside a result
    folder; ``overwrite``: a file with content may be replaced, as ``tpc sweep-report --overwrite``).
    ``reference``: the scheme the gains are measured for (default
    :func:`default_reference`); one that has no row is an :class:`InputError`."""
    from tpc.io.export import to_text
    from tpc.io.output_file import OutputFile

    source = Path(source)
    df = read_sweep_table(source)
    names = schemes(df)
    reference = default_reference(df) if reference is None else reference
    if reference not in names:
        raise InputError(f"option '--reference {reference}': the table has no rows of scheme '{reference}' "
                         f"(its schemes: {', '.join(names)})")
    folder = Path(out) if out is not None else (source if source.is_dir() else source.parent) / "report"
    kinds = _objectives(df)
    drawn = with_layout_key(df[kinds == ("sum" if (kinds == "sum").any() else sorted(kinds.unique())[0])])
    key = (LAYOUT_KEY,)
    figures = [("sweep_sbar_cdf.png", lambda: cdf_figure(drawn, key)),
               ("sweep_gain.png", lambda: gain_figure(drawn, reference, key))]
    if drawn.p_max_w.nunique() > 1:
        figures.append(("sweep_sbar_vs_pmax.png", lambda: vs_pmax_figure(drawn)))
    if drawn.K.nunique() > 1:
        figures.append(("sweep_sbar_vs_k.png", lambda: vs_k_figure(drawn)))
        if "wall_time_s" in drawn.columns and "N" in drawn.columns:
            figures.append(("sweep_runtime_vs_k.png", lambda: runtime_figure(drawn)))
    if folder.exists() and not folder.is_dir():
        raise InputError(f"report folder '{folder}': is not a folder")
    targets = [OutputFile(folder / name, what="report file", overwrite=overwrite) for name in [SUMMARY_CSV] + [n for n, _ in figures]]
    summary = summary_table(df, reference)
    written = [targets[0].write(to_text(summary, "csv").encode("utf-8"))]
    for target, (_, draw) in zip(targets[1:], figures):
        fig = draw()
        try:
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
        finally:
            plt.close(fig)
        written.append(target.write(buf.getvalue()))
    return Report(summary=summary, reference=reference, rows=len(df), files=tuple(written))


__all__ = ["EXTRA_COLOURS", "LAYOUT_KEY", "ORDER", "OWN_TIME", "REQUIRED_COLUMNS", "Report", "SCHEME_COLOURS", "SCHEME_LABELS",
           "SUMMARY_COLUMNS", "SUMMARY_CSV", "SWEEP_LAYOUT", "cdf_figure", "colour", "default_reference", "excluded_note",
           "format_summary", "gain_figure", "gains_pct", "label", "paired", "read_sweep_table", "runtime_figure",
           "schemes", "summary_table", "usable", "vs_k_figure", "vs_pmax_figure", "with_layout_key", "write_report"]
