"""``tpc plot``: a result's figure (``--out``) and its animated GIF (``--animate``)."""

from __future__ import annotations

import sys

from tpc.cli.common import reading, warn
from tpc.core import exits
from tpc.core.errors import InputError


def cmd_plot(args) -> int:
    from tpc.model.checker import check
    from tpc.io.output_file import OutputFile
    from tpc.viz.plots import animation_gif, image_format, result_figure
    from tpc.io.result_folder import load_result
    from tpc.model.scenario import load_scenario

    if args.out is None and args.animate is None:
        raise InputError("plot: nothing to write; pass --out FIG.png, --animate RUN.gif or both")
    if args.out is not None:
        image_format(args.out)  # before anything is read or drawn
    if args.animate is not None and args.animate.suffix.lower() != ".gif":
        raise InputError(f"animation file '{args.animate}': must end in .gif (the animation is a GIF)")
    result = load_result(args.result, load_scenario(args.scenario))
    for path, what in ((args.out, "output file"), (args.animate, "animation file")):
        if path is not None:  # checked before drawing; written by result_figure / animation_gif
            OutputFile(path, what=what, reading=reading(result), overwrite=args.overwrite)
    warn("plot", result.warnings)
    summary = result.summary or {}
    sc = result.scenario
    m = summary.get("m") if summary.get("scheme") in ("pipeline", "seed") else None
    m = m if isinstance(m, int) and not isinstance(m, bool) and 1 <= m <= sc.N else None  # a slot, or unmarked
    sbar = check(sc, result.q, result.p).average_sum_rate_bps_hz
    title = args.title or f"{sc.name}: K = {sc.K}, N = {sc.N}, S-bar {sbar:.4f} bit/s/Hz"
    if args.out is not None:
        written = result_figure(sc, result.q, result.p, title, args.out, m=m, reading=reading(result),
                                overwrite=args.overwrite)
        print(exits.safe_text(f"wrote {written}"), file=sys.stderr)
    if args.animate is not None:
        written = animation_gif(sc, result.q, result.p, title, args.animate, m=m, reading=reading(result),
                                overwrite=args.overwrite)
        print(exits.safe_text(f"wrote {written}"), file=sys.stderr)
    return 0
