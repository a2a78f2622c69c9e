"""Issue 27.3: `tpc plot` readable beyond K = 4 (tpc.viz.plots): the panels of the figure (inspected
through its axes), hover points read off a trajectory, a palette distinct to K = 16 and the GIF's
frames. (The command itself, with ``--animate``: tests/test_cli_plot.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import tiny

PANELS = {"top-down", "altitude", "power", "uav-rates", "sum-rate"}


def _lab(rgb: np.ndarray) -> np.ndarray:
    """CIE L*a*b* (D65) of sRGB colours [..., 3] in 0..1."""
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = lin @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]).T
    xyz = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def fly_hover_fly(K: int, N: int, m: int, drift_uav: int | None = None):
    """A fly-hover-fly trajectory of ``tiny(K, N)`` (not solved: straight out to half-way to the
    BS in m slots, hold, straight back) and its hover points [3, K]. ``drift_uav`` keeps moving
    1 m per slot through the hover (it never holds still)."""
    sc = tiny(K, N, spacing=60.0)
    start = sc.uav_start_m.T  # [3, K]
    hover = start.copy()
    hover[:2] += 0.5 * (sc.bs_m.T[:2] - start[:2])
    n = np.arange(N + 2)
    frac = np.minimum(np.minimum(n, N + 1 - n), m) / m  # [N+2] 0 -> 1, hold, 1 -> 0
    q = start[:, :, None] + (hover - start)[:, :, None] * frac[None, None, :]  # [3, K, N+2]
    if drift_uav is not None:
        held = (n >= m) & (n <= N + 1 - m)
        q[0, drift_uav, held] += np.arange(held.sum()) * 1.0
    p = np.zeros((K, N + 2))
    p[::2] = sc.p_max_w  # every other UAV silent
    return sc, q, p, hover


def test_palette_stays_distinct_to_16_uavs_and_is_never_grey():
    """The first 16 UAV colours differ pairwise by more than 20 CIE76 units and each has a chroma
    above 20 (the grid grey, tab10's index 7, had chroma 0 and was UAV 8's colour)."""
    from tpc.viz.plots import uav_colour

    lab = _lab(np.array([uav_colour(k) for k in range(16)]))
    dist = np.linalg.norm(lab[:, None] - lab[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    assert dist.min() > 20.0, np.unravel_index(dist.argmin(), dist.shape)
    assert np.hypot(lab[:, 1], lab[:, 2]).min() > 20.0
    assert uav_colour(16) == uav_colour(0)  # then it repeats


def test_hover_points_are_read_off_the_trajectory():
    """With m: q at slot m; without: the longest still stretch; a UAV that never holds still has
    none (NaN)."""
    from tpc.viz.plots import hover_points

    sc, q, p, hover = fly_hover_fly(3, 30, 10, drift_uav=1)
    for m in (10, None):
        found = hover_points(sc, q, m)
        assert found.shape == (3, 3)
        np.testing.assert_allclose(found[:, [0, 2]], hover[:, [0, 2]], atol=1e-9)
        assert np.isnan(found[:, 1]).all()
    still = np.repeat(sc.uav_start_m.T[:, :, None], sc.N + 2, axis=2)
    np.testing.assert_allclose(hover_points(sc, still), sc.uav_start_m.T)


@pytest.mark.parametrize("K", [2, 16])
def test_result_figure_has_the_readable_panels(K):
    """The page: a top-down x-y panel at equal aspect with K numbered BSs, starts and hover stars
    (at the hover points), altitude, a K-row power heat map, K per-UAV rate lines in K distinct
    colours beside the sum; no 3-D panel (its axes were unequal)."""
    import matplotlib.pyplot as plt

    from tpc.viz.plots import _result_page, uav_colour

    sc, q, p, hover = fly_hover_fly(K, 30, 10)
    fig = _result_page(sc, q, p, "t", 10, None)
    try:
        axes = {ax.get_label(): ax for ax in fig.axes if ax.get_label()}
        assert set(axes) >= PANELS
        assert all(ax.name != "3d" for ax in fig.axes)
        xy = axes["top-down"]
        assert xy.get_aspect() == 1.0 and xy.get_xlabel() == "x (m)" and xy.get_ylabel() == "y (m)"
        gids = {c.get_gid(): c for c in xy.collections if c.get_gid()}
        for kind in ("bs", "start", "hover"):
            assert {g for g in gids if g.startswith(kind + "-")} == {f"{kind}-{k + 1}" for k in range(K)}
        stars = np.array([gids[f"hover-{k + 1}"].get_offsets()[0] for k in range(K)])  # [K, 2]
        np.testing.assert_allclose(stars, hover[:2].T)
        numbers = [t.get_text() for t in xy.texts]
        assert all(numbers.count(str(k + 1)) == 3 for k in range(K))  # BS, start, hover
        (image,) = axes["power"].images
        assert image.get_array().shape == (K, sc.N)
        np.testing.assert_allclose(image.get_array(), p[:, 1:-1] / sc.p_max_w)
        lines = axes["uav-rates"].lines
        assert len(lines) == K
        assert len({tuple(np.round(plt.matplotlib.colors.to_rgb(ln.get_color()), 4)) for ln in lines}) == K
        assert [plt.matplotlib.colors.to_rgb(ln.get_color()) for ln in lines] == [uav_colour(k) for k in range(K)]
        assert len(axes["sum-rate"].lines) >= 1 and len(axes["altitude"].lines) >= K
        assert len(fig.legends) == 1 and len(fig.legends[0].get_texts()) == K
    finally:
        plt.close(fig)


def test_a_uav_transmitting_alone_has_its_own_line():
    """Issue 27.3: a UAV transmitting alone had its rate hidden under the aggregate curve; its
    own line is in the per-UAV panel, apart from the sum panel."""
    import matplotlib.pyplot as plt

    from tpc.viz.plots import _result_page

    sc, q, p, _ = fly_hover_fly(3, 20, 5)
    p[:] = 0.0
    p[1] = sc.p_max_w  # UAV 2 alone
    fig = _result_page(sc, q, p, "t", 5, None)
    try:
        axes = {ax.get_label(): ax for ax in fig.axes if ax.get_label()}
        per_uav = [ln.get_ydata() for ln in axes["uav-rates"].lines]
        total = axes["sum-rate"].lines[0].get_ydata()
        np.testing.assert_allclose(per_uav[1], total)
        assert np.all(per_uav[0] == 0) and np.all(per_uav[2] == 0) and np.all(per_uav[1] > 0)
    finally:
        plt.close(fig)


def test_animation_frames_follow_the_flight_and_long_horizons_are_subsampled(tmp_path):
    """Frames differ as the UAVs move; a horizon longer than max_frames shows every j-th slot and
    the last."""
    from PIL import Image, ImageChops

    from tpc.viz.plots import animation_gif

    sc, q, p, _ = fly_hover_fly(4, 60, 20)
    animation_gif(sc, q, p, "t", tmp_path / "a.gif", max_frames=20)
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == 17  # every 4th slot of 0..61 (62 / 20 frames, rounded up): 0, 4, ..., 60, and 61
        gif.seek(0)
        first = gif.convert("RGB")
        gif.seek(7)
        assert ImageChops.difference(first, gif.convert("RGB")).getbbox() is not None
