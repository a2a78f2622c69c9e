"""The colour of each UAV, shared by the figures (:mod:`tpc.viz.plots`) and the Rerun recordings
(:mod:`tpc.viz.recording`). A module of its own, without matplotlib, so that a recording does not
import matplotlib (about a second) for a table of colours."""

from __future__ import annotations

#: RGB colours per UAV index, shared with the Rerun recordings: matplotlib's tab10 without its grey
#: (the grey of the grid and the legend frames), then seven more, each chosen to be as far as
#: possible (CIE L*a*b*) from the ones before it, of medium lightness and clearly coloured: the
#: first 16 stay distinct (tests/test_plots.py measures it); UAV 17 on repeats UAV 1.
UAV_COLOURS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (188, 189, 34), (23, 190, 207),
    (8, 4, 249), (255, 8, 232), (60, 77, 3), (1, 101, 252), (255, 7, 137), (143, 182, 123), (154, 98, 0),
)
