"""Figures (Agg backend): trajectories, rates and SCA convergence. One colour per UAV, the same in
every figure and recording (:data:`tpc.viz.palette.UAV_COLOURS`, distinct to K = 16); UAVs and BSs are labelled 1..K.

:func:`trajectory_figure` (the seed's Fig. 1/2), :func:`rate_figure` (Fig. 3) and
:func:`convergence_figure` (Fig. 4) are what ``make replicate`` draws; :func:`result_figure` puts a
result on one page readable to K = 16 (``tpc plot``: a top-down view at equal aspect with the
BSs, starts and hover points numbered, altitude, a power heat map, every UAV's rate beside the
sum) and :func:`animation_gif` animates it (``tpc plot --animate``); :func:`hover_points` reads
the hover points off a trajectory. Each takes a :class:`~tpc.model.scenario.Scenario`, arrays in SI
units and an output path, and returns the path. The image format follows the path's suffix
(:func:`image_format`: ``.png``, ``.pdf``, ``.svg`` or another that matplotlib writes; a path
without one is refused); the image is drawn in memory and written by
:class:`tpc.io.output_file.OutputFile` (atomically through :func:`tpc.core.durable.write_atomic`: a full disk
leaves no 0-byte image; never into a result folder).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tpc.model.checker import SILENT_RATE_BPS_HZ  # noqa: E402
from tpc.core.errors import InputError  # noqa: E402
from tpc.model.rates import rates_bps_hz  # noqa: E402
from tpc.viz.palette import UAV_COLOURS  # noqa: E402 (the palette, tpc.viz.plots.UAV_COLOURS as before)
from tpc.model.scenario import Scenario  # noqa: E402

def uav_colour(k: int) -> tuple[float, float, float]:
    """Matplotlib colour (0-1 floats) of UAV k."""
    r, g, b = UAV_COLOURS[k % len(UAV_COLOURS)]
    return (r / 255.0, g / 255.0, b / 255.0)


def image_formats() -> tuple[str, ...]:
    """The image suffixes (formats) matplotlib writes here, sorted: png, pdf, svg, ..."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def image_format(path: str | Path, what: str = "output file") -> str:
    """The image format of ``path``: its suffix, lower case, without the dot; InputError (one
    line) if it has none or one matplotlib does not write."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in image_formats():
        have = f"its suffix '.{suffix}' is not an image format" if suffix else "has no image suffix"
        raise InputError(f"{what} '{path}': {have}; the format follows the suffix: give one of "
                         f"{', '.join('.' + f for f in image_formats())} (e.g. FIG.png)")
    return suffix


def _save(fig, path: Path, *, reading: tuple[Path, ...] = (), overwrite: bool = True) -> Path:
    """Draw ``fig`` in the format of ``path``'s suffix and write it (tpc.io.output_file.OutputFile;
    ``overwrite``: an existing file with content may be replaced); the output location is checked
    before the figure is drawn. Returns ``path``."""
    from tpc.io.output_file import OutputFile

    try:
        fmt = image_format(path)
        out = OutputFile(path, what="output file", reading=reading, overwrite=overwrite)
        buf = io.BytesIO()
        try:
            meta = _metadata(fmt)
            fig.savefig(buf, format=fmt, dpi=110, **({} if meta is None else {"metadata": meta}))
        except (ValueError, RuntimeError, TypeError, OSError) as exc:  # e.g. pgf without LaTeX
            raise InputError(f"output file '{path}': matplotlib cannot write {fmt} here "
                             f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    finally:
        plt.close(fig)
    return out.write(buf.getvalue())


def _metadata(fmt: str) -> dict | None:
    """No matplotlib version in the file where the format has a field for it (the 'Software'
    entry of PNG, PDF and PostScript as before, the 'Creator' of SVG); the formats without
    metadata (JPEG, TIFF, ...) get none, which is all they accept."""
    if fmt in ("png", "pdf", "ps", "eps"):
        return {"Software": None}
    return {"Creator": None} if fmt in ("svg", "svgz") else None


def trajectory_figure(scenario: Scenario, q: np.ndarray, title: str, path: Path,
                      hover: np.ndarray | None = None, m: int | None = None,
                      hover_words: Sequence[str] | None = None) -> Path:
    """3-D trajectories with the BSs (left) and altitude versus slot (right), the seed's Fig. 1/2
    layout. q: [3, K, N+2] metres; hover: [3, K] hover points, marked with a star and given in the
    legend (labels next to the stars would overlap the axis labels); hover_words: per UAV, the word
    before its point in the legend (default "hover"; e.g. "never transmits; held at" for a UAV
    that never transmits)."""
    fig = plt.figure(figsize=(12, 5.2))
    _draw_trajectory(fig.add_subplot(1, 2, 1, projection="3d"), scenario, q, title, hover, hover_words)
    _draw_altitude(fig.add_subplot(1, 2, 2), scenario, q, m)
    fig.tight_layout()
    return _save(fig, path)


def rate_figure(scenario: Scenario, runs: Sequence[tuple[str, np.ndarray, np.ndarray]], path: Path) -> Path:
    """Per-UAV and aggregate rate (bit/s/Hz) versus slot over the whole horizon, one panel per
    (label, q [3,K,N+2], p [K,N+2]) run, on a shared y axis (the seed's Fig. 3)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(6 * len(runs), 4.4), sharey=True, squeeze=False)
    for ax, (label, q, p) in zip(axes[0], runs):
        _draw_rates(ax, scenario, label, q, p)
    axes[0][0].set_ylabel("achievable rate (bit/s/Hz)")
    axes[0][0].legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return _save(fig, path)


#: A UAV "holds still" over a slot when it moves less than this fraction of V_L T_s (1 %).
STILL_FRACTION = 0.01


def hover_points(scenario: Scenario, q: np.ndarray, m: int | None = None) -> np.ndarray:
    """The hover point of every UAV, read off a trajectory: where it holds its position.

    A result records no hover points; the fly-hover-fly structure (model §5) shows in q: a UAV
    hovers where it stays put for consecutive slots. With ``m`` (schemes ``pipeline`` and
    ``seed``: the hover occupies slots m..N+1-m) a UAV's hover point is q[:, k, m] when it holds
    that position through the hover slots; otherwise (or without ``m``: scheme ``joint``, whose
    hover slot is free) it is the longest stretch of at least two slots over which the UAV moves
    less than :data:`STILL_FRACTION` of a slot's level flight, and a UAV that never holds still
    has none.

    Parameters
    ----------
    scenario : Scenario
    q : numpy.ndarray
        [3, K, N+2] positions, metres.
    m : int, optional
        The first hover slot (summary.json's ``m``), when the scheme holds it fixed.

    Returns
    -------
    numpy.ndarray
        [3, K] hover points, metres; a column of NaN for a UAV without one.
    """
    K, n_slots = scenario.K, q.shape[2]
    still_m = STILL_FRACTION * scenario.v_level_mps * scenario.slot_s
    step_m = np.linalg.norm(np.diff(q, axis=2), axis=0)  # [K, N+1] distance flown per slot
    out = np.full((3, K), np.nan)
    for k in range(K):
        if m is not None and 1 <= m <= n_slots - 1 - m and np.all(step_m[k, m:n_slots - 1 - m] <= still_m):
            out[:, k] = q[:, k, m]
            continue
        best, run = (0, 0), 0  # (longest run of still steps, its first slot)
        for n, still in enumerate(step_m[k] <= still_m):
            run = run + 1 if still else 0
            if still and run > best[0]:
                best = (run, n - run + 1)
        if best[0] >= 1:  # at least two slots at one place
            out[:, k] = q[:, k, best[1]]
    return out


def result_figure(scenario: Scenario, q: np.ndarray, p: np.ndarray, title: str, path: Path,
                  m: int | None = None, *, hover: np.ndarray | None = None,
                  reading: tuple[Path, ...] = (), overwrite: bool = True) -> Path:
    """One result on one page (what ``tpc plot`` draws), readable to K = 16 UAVs.

    Left, the top-down x-y view at equal aspect: each UAV's path, its BS (triangle), its start =
    end (circle) and its hover point (star), each numbered 1..K, a dotted line from a hover point
    to its BS. Right, on one time axis (seconds): altitude (with the altitude band and, given
    ``m``, the hover slots), the power of every UAV as a heat map (p / P_max, one row per UAV),
    every UAV's own rate (so a UAV transmitting alone is not hidden under the sum) and the sum
    rate. One colour per UAV (:data:`tpc.viz.palette.UAV_COLOURS`), one legend with every UAV's mean rate.

    Parameters
    ----------
    scenario : Scenario
    q : numpy.ndarray
        [3, K, N+2] positions, metres.
    p : numpy.ndarray
        [K, N+2] transmit powers, watts.
    title : str
    path : Path
        The image to write; its suffix gives the format (:func:`image_format`).
    m : int, optional
        The slot the hover starts (schemes ``pipeline``, ``seed``), marked on the altitude panel.
    hover : numpy.ndarray, optional
        [3, K] hover points (e.g. ``Solution.hover.q_h``); default :func:`hover_points` of q.
    reading : tuple of Path
        Files the figure must not replace (the result it is drawn from).

    Returns
    -------
    Path
        The path written.
    """
    fig = _result_page(scenario, q, p, title, m, hover)
    return _save(fig, path, reading=reading, overwrite=overwrite)


def _result_page(scenario: Scenario, q: np.ndarray, p: np.ndarray, title: str, m: int | None,
                 hover: np.ndarray | None):
    """The figure of :func:`result_figure` (not saved); each panel's ``Axes.get_label()`` names it:
    ``top-down``, ``altitude``, ``power``, ``uav-rates``, ``sum-rate`` (the colour bar has none)."""
    hover = hover_points(scenario, q, m) if hover is None else np.asarray(hover, dtype=float)
    K = scenario.K
    fig = plt.figure(figsize=(15.5, 10.5), layout="constrained")
    grid = fig.add_gridspec(4, 2, width_ratios=(1.0, 1.25), height_ratios=(1.0, 0.55 + 0.03 * K, 1.0, 0.8))
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_alt = fig.add_subplot(grid[0, 1])
    ax_pow = fig.add_subplot(grid[1, 1], sharex=ax_alt)
    ax_rate = fig.add_subplot(grid[2, 1], sharex=ax_alt)
    ax_sum = fig.add_subplot(grid[3, 1], sharex=ax_alt)
    _draw_top_down(ax_xy, scenario, q, hover)
    t_s = np.arange(q.shape[2]) * scenario.slot_s  # [N+2] time of every slot
    for k in range(K):
        ax_alt.plot(t_s, q[2, k], color=uav_colour(k), lw=1.3)
    ax_alt.axhspan(scenario.h_min_m, scenario.h_max_m, color="0.94", zorder=0)
    if m is not None:
        for n in (m, scenario.slots + 1 - m):
            ax_alt.axvline(n * scenario.slot_s, color="0.45", ls=":", lw=1)
        ax_alt.set_title(f"altitude (band shaded); hover from slot m = {m} to {scenario.slots + 1 - m}", fontsize=10)
    else:
        ax_alt.set_title("altitude (band shaded)", fontsize=10)
    ax_alt.set_ylabel("altitude (m)")
    ax_alt.set_ylim(scenario.h_min_m - 10, scenario.h_max_m + 10)
    _draw_power_map(fig, ax_pow, scenario, p)
    r, avg = _draw_uav_rates(ax_rate, scenario, q, p)
    total = r.sum(axis=0)  # [N]
    t_dec = np.arange(1, scenario.slots + 1) * scenario.slot_s
    ax_sum.plot(t_dec, total, color="k", lw=1.6)
    ax_sum.axhline(total.mean(), color="k", ls="--", lw=0.8)
    ax_sum.set_title(f"sum rate: average (dashed) {total.mean():.3f}, peak {total.max():.3f} bit/s/Hz", fontsize=10)
    ax_sum.set_ylabel("bit/s/Hz")
    ax_sum.set_xlabel(f"time (s); slot n at n T_s, T_s = {scenario.slot_s:.4f} s")
    for ax in (ax_alt, ax_rate, ax_sum):
        ax.grid(alpha=0.3)
    for ax in (ax_alt, ax_pow, ax_rate):
        ax.tick_params(labelbottom=False)
    handles = [plt.Line2D([], [], color=uav_colour(k), lw=2.5,
                          label=f"UAV {k + 1}: mean {avg[k]:.2f}" + (" (silent)" if avg[k] < SILENT_RATE_BPS_HZ else ""))
               for k in range(K)]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(K, 8), fontsize=8,
               title="UAV k serves BS k (average rate, bit/s/Hz)", title_fontsize=8)
    fig.suptitle(title, fontsize=12)
    for ax, name in ((ax_xy, "top-down"), (ax_alt, "altitude"), (ax_pow, "power"), (ax_rate, "uav-rates"),
                     (ax_sum, "sum-rate")):
        ax.set_label(name)
    return fig


def _marker_font(K: int) -> float:
    return 8.0 if K <= 8 else 6.5


def _draw_top_down(ax, scenario: Scenario, q: np.ndarray, hover: np.ndarray) -> None:
    """x-y view at equal aspect: paths, BSs (triangles), starts (circles), hover points (stars),
    every marker numbered with its UAV; a dotted line from each hover point to its BS. The
    markers' gids are ``bs-k``, ``start-k`` and ``hover-k`` (k = 1..K)."""
    K, fs = scenario.K, _marker_font(scenario.K)
    for k in range(K):
        col = uav_colour(k)
        ax.plot(q[0, k], q[1, k], color=col, lw=1.3, zorder=2)
        bx, by = scenario.bs_m[k][:2]
        ax.scatter([bx], [by], marker="^", s=80, color=col, edgecolor="k", linewidths=0.5, zorder=4, gid=f"bs-{k + 1}")
        ax.annotate(f"{k + 1}", (bx, by), xytext=(5, -9), textcoords="offset points", fontsize=fs, color=col,
                    fontweight="bold")
        sx, sy = scenario.uav_start_m[k][:2]
        ax.scatter([sx], [sy], marker="o", s=28, color=col, edgecolor="k", linewidths=0.4, zorder=4,
                   gid=f"start-{k + 1}")
        ax.annotate(f"{k + 1}", (sx, sy), xytext=(-9, 3), textcoords="offset points", fontsize=fs - 1, color=col)
        if np.all(np.isfinite(hover[:, k])):
            hx, hy = hover[:2, k]
            ax.plot([hx, bx], [hy, by], color=col, ls=":", lw=0.9, zorder=1)
            ax.scatter([hx], [hy], marker="*", s=190, color=col, edgecolor="k", linewidths=0.5, zorder=5,
                       gid=f"hover-{k + 1}")
            ax.annotate(f"{k + 1}", (hx, hy), xytext=(6, 4), textcoords="offset points", fontsize=fs, color=col,
                        fontweight="bold")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    kinds = [plt.Line2D([], [], ls="", marker="^", ms=8, mfc="w", mec="k", label="BS k"),
             plt.Line2D([], [], ls="", marker="o", ms=5, mfc="w", mec="k", label="start = end of UAV k"),
             plt.Line2D([], [], ls="", marker="*", ms=11, mfc="w", mec="k", label="hover point of UAV k")]
    ax.legend(handles=kinds, loc="best", fontsize=8, framealpha=0.85)
    ax.set_title("top-down view (x-y, equal scale); numbers are UAV / BS indices", fontsize=10)


def _draw_power_map(fig, ax, scenario: Scenario, p: np.ndarray) -> None:
    """Power of every UAV over the decision slots as a heat map, p / P_max in [0, 1]."""
    K, N, ts = scenario.K, scenario.slots, scenario.slot_s
    image = ax.imshow(p[:, 1:-1] / scenario.p_max_w, aspect="auto", cmap="Greys", vmin=0.0, vmax=1.0,
                      interpolation="nearest", extent=(0.5 * ts, (N + 0.5) * ts, K + 0.5, 0.5))
    ax.set_yticks(range(1, K + 1), [f"UAV {k + 1}" for k in range(K)], fontsize=7 if K > 8 else 8)
    for k, label in enumerate(ax.get_yticklabels()):
        label.set_color(uav_colour(k))
    fig.colorbar(image, ax=ax, label="p / P_max", pad=0.01, fraction=0.04)
    ax.set_title(f"transmit power (P_max = {scenario.p_max_w:g} W; white = off)", fontsize=10)


def _draw_uav_rates(ax, scenario: Scenario, q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every UAV's own rate versus time over the decision slots; returns r [K, N], mean [K]."""
    r = rates_bps_hz(scenario, q[:, :, 1:-1], p[:, 1:-1])  # [K, N]
    avg = r.mean(axis=1)  # [K]
    t_dec = np.arange(1, scenario.slots + 1) * scenario.slot_s
    for k in range(scenario.K):
        ax.plot(t_dec, r[k], color=uav_colour(k), lw=1.1)
    ax.set_ylabel("bit/s/Hz")
    ax.set_title(f"rate of each UAV (smallest mean {avg.min():.3f} bit/s/Hz)", fontsize=10)
    return r, avg


def animation_gif(scenario: Scenario, q: np.ndarray, p: np.ndarray, title: str, path: Path, *,
                  hover: np.ndarray | None = None, m: int | None = None, fps: int = 8, max_frames: int = 100,
                  reading: tuple[Path, ...] = (), overwrite: bool = True) -> Path:
    """An animated GIF of the flight (``tpc plot --animate``), for readers without a display.

    Each frame is one slot: the top-down view with every UAV's path so far, its position (a
    filled circle while it transmits, hollow while silent), the BSs and hover points; beside
    it the altitude and the sum rate with a cursor at the frame's time. The static page is drawn
    once and each frame redraws only what moves (matplotlib blitting); Pillow (a matplotlib
    dependency) encodes the GIF in memory, and :class:`tpc.io.output_file.OutputFile` writes it
    (atomically; never into a result folder).

    Parameters
    ----------
    scenario : Scenario
    q, p : numpy.ndarray
        [3, K, N+2] metres, [K, N+2] watts.
    title : str
    path : Path
        A ``.gif`` file (anything else is an InputError).
    hover : numpy.ndarray, optional
        [3, K] hover points; default :func:`hover_points`.
    m : int, optional
        The first hover slot, when the scheme holds it fixed.
    fps : int
        Frames per second.
    max_frames : int
        At most this many frames: a longer horizon shows every j-th slot (and the last).
    reading : tuple of Path
        Files the animation must not replace.

    Returns
    -------
    Path
        The path written.
    """
    from PIL import Image  # Pillow: a dependency of matplotlib

    from tpc.io.output_file import OutputFile

    if Path(path).suffix.lower() != ".gif":
        raise InputError(f"animation file '{path}': must end in .gif (the animation is a GIF)")
    out = OutputFile(path, what="animation file", reading=reading, overwrite=overwrite)
    hover = hover_points(scenario, q, m) if hover is None else np.asarray(hover, dtype=float)
    K, n_slots = scenario.K, q.shape[2]
    step = max(1, int(np.ceil(n_slots / max(2, max_frames))))
    frames = list(range(0, n_slots, step))
    frames += [] if frames[-1] == n_slots - 1 else [n_slots - 1]
    t_s = np.arange(n_slots) * scenario.slot_s
    rates = rates_bps_hz(scenario, q, p)  # [K, N+2] (slots 0 and N+1 drawn too: the start = end)
    on = p > 1e-3 * scenario.p_max_w  # [K, N+2]
    fig = plt.figure(figsize=(10.5, 5.0), dpi=80, layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    ax_xy, ax_alt, ax_sum = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    fs = _marker_font(K)
    for k in range(K):
        col = uav_colour(k)
        ax_xy.plot(q[0, k], q[1, k], color=col, lw=0.6, alpha=0.25)
        bx, by = scenario.bs_m[k][:2]
        ax_xy.scatter([bx], [by], marker="^", s=60, color=col, edgecolor="k", linewidths=0.5)
        ax_xy.annotate(f"{k + 1}", (bx, by), xytext=(5, -9), textcoords="offset points", fontsize=fs, color=col)
        if np.all(np.isfinite(hover[:, k])):
            ax_xy.scatter([hover[0, k]], [hover[1, k]], marker="*", s=110, color=col, edgecolor="k",
                          linewidths=0.4, alpha=0.6)
        ax_alt.plot(t_s, q[2, k], color=col, lw=1.0)
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("y (m)")
    ax_xy.grid(alpha=0.3)
    ax_alt.axhspan(scenario.h_min_m, scenario.h_max_m, color="0.94", zorder=0)
    ax_alt.set_ylim(scenario.h_min_m - 10, scenario.h_max_m + 10)
    ax_alt.set_ylabel("altitude (m)")
    ax_sum.plot(t_s[1:-1], rates[:, 1:-1].sum(axis=0), color="k", lw=1.2)
    ax_sum.set_ylabel("sum rate (bit/s/Hz)")
    ax_sum.set_xlabel("time (s)")
    for ax in (ax_alt, ax_sum):
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    ax_xy.set_title("top-down view (x-y, equal scale); filled: transmitting, hollow: silent", fontsize=9)
    trails = [ax_xy.plot([], [], color=uav_colour(k), lw=1.6, animated=True)[0] for k in range(K)]
    dots = ax_xy.scatter(q[0, :, 0], q[1, :, 0], s=45, zorder=6, linewidths=1.4, animated=True,
                         edgecolors=[uav_colour(k) for k in range(K)])
    clock = ax_xy.text(0.02, 0.98, "", transform=ax_xy.transAxes, va="top", fontsize=9, animated=True,
                       bbox=dict(boxstyle="round", fc="w", ec="0.7", alpha=0.9))
    cursors = [ax.axvline(0.0, color="tab:red", lw=1.0, animated=True) for ax in (ax_alt, ax_sum)]
    moving = [*trails, dots, clock, *cursors]
    images = []
    try:
        fig.canvas.draw()  # the static page once; every frame redraws only the moving artists (blitting)
        fig.set_layout_engine("none")
        background = fig.canvas.copy_from_bbox(fig.bbox)
        for n in frames:
            fig.canvas.restore_region(background)
            for k in range(K):
                trails[k].set_data(q[0, k, :n + 1], q[1, k, :n + 1])
            dots.set_offsets(q[:2, :, n].T)
            dots.set_facecolors([uav_colour(k) if on[k, n] else (1.0, 1.0, 1.0) for k in range(K)])
            clock.set_text(f"slot {n} of {n_slots - 1}\nt = {t_s[n]:.1f} s")
            for c in cursors:
                c.set_xdata([t_s[n], t_s[n]])
            for artist in moving:
                fig.draw_artist(artist)
            rgba = np.asarray(fig.canvas.buffer_rgba())  # [height, width, 4] uint8
            images.append(Image.fromarray(rgba[..., :3].copy()))
    finally:
        plt.close(fig)
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    data = buf.getvalue()
    return out.write(data)


def _draw_trajectory(ax, scenario: Scenario, q: np.ndarray, title: str, hover: np.ndarray | None = None,
                     hover_words: Sequence[str] | None = None) -> None:
    """3-D paths q [3, K, N+2], the BSs (triangles), the starts (dots), hover points [3, K] (stars),
    each named in the legend by ``hover_words[k]`` (default "hover")."""
    for k in range(scenario.K):
        col = uav_colour(k)
        label = f"UAV {k + 1}"
        if hover is not None:
            word = hover_words[k] if hover_words is not None else "hover"
            label += f", {word} ({hover[0, k]:.0f}, {hover[1, k]:.0f}, {hover[2, k]:.1f}) m"
        ax.plot(q[0, k], q[1, k], q[2, k], color=col, lw=1.4, label=label)
        ax.scatter(*scenario.bs_m[k], color=col, marker="^", s=50)
        ax.text(*scenario.bs_m[k], f" BS {k + 1}", color=col, fontsize=8)
        ax.scatter(*scenario.uav_start_m[k], color=col, marker="o", s=14)
        if hover is not None:
            ax.scatter(*hover[:, k], color=col, marker="*", s=90, edgecolor="k", linewidths=0.4)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("altitude (m)", labelpad=8)
    ax.set_zlim(0.0, scenario.h_max_m * 1.05)
    ax.legend(loc="upper left", fontsize=7 if hover is not None else 8)
    ax.set_title(title, fontsize=10)


def _draw_altitude(ax2, scenario: Scenario, q: np.ndarray, m: int | None) -> None:
    """Altitude of every UAV versus slot 0..N+1, the altitude band, the hover slots m..N+1-m."""
    slots = np.arange(q.shape[2])
    for k in range(scenario.K):
        ax2.plot(slots, q[2, k], color=uav_colour(k), lw=1.4, label=f"UAV {k + 1}")
    ax2.axhspan(scenario.h_min_m, scenario.h_max_m, color="0.92", zorder=0, label="altitude band")
    if m is not None:
        ax2.axvline(m, color="0.5", ls=":", lw=1)
        ax2.axvline(scenario.slots + 1 - m, color="0.5", ls=":", lw=1)
        ax2.text(m, scenario.h_max_m * 1.01, f" hover from slot m = {m}", fontsize=8, color="0.3")
    ax2.set_xlabel(f"slot n (T_s = {scenario.slot_s:.4f} s)")
    ax2.set_ylabel("altitude (m)")
    ax2.set_ylim(scenario.h_min_m - 10, scenario.h_max_m + 10)
    ax2.legend(fontsize=8, loc="upper right")
    ax2.set_title("altitude versus slot", fontsize=10)


def _draw_rates(ax, scenario: Scenario, label: str, q: np.ndarray, p: np.ndarray) -> None:
    """Per-UAV and aggregate rate over the decision slots 1..N of q [3, K, N+2], p [K, N+2]."""
    slots = np.arange(1, scenario.slots + 1)
    r = rates_bps_hz(scenario, q[:, :, 1:-1], p[:, 1:-1])  # [K, N]
    avg = r.mean(axis=1)  # [K] who is served (model §10)
    for k in range(scenario.K):
        silent = ", silent" if avg[k] < SILENT_RATE_BPS_HZ else ""
        ax.plot(slots, r[k], color=uav_colour(k), lw=1.0, label=f"UAV {k + 1} (mean {avg[k]:.2f}{silent})")
    ax.plot(slots, r.sum(axis=0), color="k", lw=1.8, label="aggregate")
    ax.set_title(f"{label}: average {r.sum(axis=0).mean():.3f}, peak {r.sum(axis=0).max():.3f}, "
                 f"smallest UAV mean {avg.min():.3f}", fontsize=10)
    ax.set_xlabel("slot n")
    ax.grid(alpha=0.3)


def convergence_figure(stages: Sequence[tuple[str, list[float], list[float | None]]], path: Path) -> Path:
    """True objective and surrogate value per SCA iteration, one panel per (stage, true, surrogate);
    objectives are sums over the stage's slots in bit/s/Hz."""
    fig, axes = plt.subplots(1, len(stages), figsize=(4.6 * len(stages), 3.8), squeeze=False)
    for ax, (name, true, sur) in zip(axes[0], stages):
        it = np.arange(len(true))
        ax.plot(it, true, "o-", ms=3, color="k", label="true objective")
        s_it = [i for i, v in enumerate(sur) if v is not None]
        ax.plot(s_it, [sur[i] for i in s_it], "x--", ms=4, color="tab:red", label="surrogate (at its optimum)")
        ax.set_xlabel("SCA iteration")
        ax.set_ylabel("sum over slots of S (bit/s/Hz)")
        ax.set_title(name, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return _save(fig, path)
