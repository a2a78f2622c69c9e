"""The UAV palette (tpc.viz.palette): matplotlib's tab10 without its grey, then seven more, 16 distinct
RGB colours shared by the figures and the recordings. (Their pairwise CIE distance: tests/test_plots.py.)"""

from __future__ import annotations

from tpc.viz.palette import UAV_COLOURS


def test_sixteen_distinct_8_bit_rgb_colours():
    assert len(UAV_COLOURS) == 16 and len(set(UAV_COLOURS)) == 16
    for colour in UAV_COLOURS:
        assert len(colour) == 3 and all(isinstance(c, int) and 0 <= c <= 255 for c in colour), colour
        assert len(set(colour)) > 1, colour  # never a grey (r = g = b)


def test_the_first_nine_are_tab10_without_its_grey():
    import matplotlib

    tab10 = [tuple(round(255 * c) for c in rgb) for rgb in matplotlib.colormaps["tab10"].colors]
    assert tab10[7] == (127, 127, 127)  # the grey left out
    assert list(UAV_COLOURS[:9]) == tab10[:7] + tab10[8:]


def test_figures_and_recordings_use_the_same_colour_per_uav():
    from tpc.viz.plots import uav_colour as figure_colour
    from tpc.viz.rerun_layout import uav_colour as recording_colour

    for k in range(40):
        rgb = UAV_COLOURS[k % 16]
        assert recording_colour(k) == rgb
        assert figure_colour(k) == tuple(c / 255.0 for c in rgb)
