"""Figures (Agg backend): trajectories, rates and SCA convergence. One colour per UAV, the same in
every figure and recording (:data:`UAV_COLOURS`)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tpc.model import rates_bps_hz  # noqa: E402
from tpc.scenario import Scenario  # noqa: E402

#: RGB colours per UAV index (matplotlib's tab10), shared with the Rerun recordings.
UAV_COLOURS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)


def uav_colour(k: int) -> tuple[float, float, float]:
    """Matplotlib colour (0-1 floats) of UAV k."""
    r, g, b = UAV_COLOURS[k % len(UAV_COLOURS)]
    return (r / 255.0, g / 255.0, b / 255.0)


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
    return path


def trajectory_figure(scenario: Scenario, q: np.ndarray, title: str, path: Path,
                      hover: np.ndarray | None = None, m: int | None = None) -> Path:
    """3-D trajectories with the BSs (left) and altitude versus slot (right), the seed's Fig. 1/2
    layout. q: [3, K, N+2] metres; hover: [3, K] hover points to annotate."""
    fig = plt.figure(figsize=(12, 5.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for k in range(scenario.K):
        col = uav_colour(k)
        ax.plot(q[0, k], q[1, k], q[2, k], color=col, lw=1.4, label=f"UAV {k + 1}")
        ax.scatter(*scenario.bs_m[k], color=col, marker="^", s=50)
        ax.text(*scenario.bs_m[k], f" BS {k + 1}", color=col, fontsize=8)
        ax.scatter(*scenario.uav_start_m[k], color=col, marker="o", s=14)
        if hover is not None:
            ax.scatter(*hover[:, k], color=col, marker="*", s=90, edgecolor="k", linewidths=0.4)
            ax.text(*hover[:, k], f"  ({hover[0, k]:.0f}, {hover[1, k]:.0f}, {hover[2, k]:.1f})",
                    color=col, fontsize=7)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("altitude (m)")
    ax.set_zlim(0.0, scenario.h_max_m * 1.05)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title, fontsize=10)
    ax2 = fig.add_subplot(1, 2, 2)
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
    fig.tight_layout()
    return _save(fig, path)


def rate_figure(scenario: Scenario, runs: Sequence[tuple[str, np.ndarray, np.ndarray]], path: Path) -> Path:
    """Per-UAV and aggregate rate (bit/s/Hz) versus slot over the whole horizon, one panel per
    (label, q [3,K,N+2], p [K,N+2]) run, on a shared y axis (the seed's Fig. 3)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(6 * len(runs), 4.4), sharey=True, squeeze=False)
    slots = np.arange(1, scenario.slots + 1)
    for ax, (label, q, p) in zip(axes[0], runs):
        r = rates_bps_hz(scenario, q[:, :, 1:-1], p[:, 1:-1])  # [K, N]
        for k in range(scenario.K):
            ax.plot(slots, r[k], color=uav_colour(k), lw=1.0, label=f"UAV {k + 1}")
        ax.plot(slots, r.sum(axis=0), color="k", lw=1.8, label="aggregate")
        ax.set_title(f"{label}: average {r.sum(axis=0).mean():.3f}, peak {r.sum(axis=0).max():.3f}", fontsize=10)
        ax.set_xlabel("slot n")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("achievable rate (bit/s/Hz)")
    axes[0][0].legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return _save(fig, path)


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
