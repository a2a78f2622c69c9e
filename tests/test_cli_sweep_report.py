"""``tpc sweep-report`` (tpc.cli.sweep_report): the summary table and figures of a sweep table."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from tpc import sweep as sw


def _report_table(rng) -> pd.DataFrame:
    """A synthetic sweep table: two sweeps on the same 4 layouts (their scenarios' names differ),
    pipeline / orthogonal / initial in one, joint in the other, under two P_max; one failed row and
    one checker-violating initial row."""
    rows = []
    for P in (0.5, 1.0):
        for d in range(4):
            layout = {"slots": 21, "p_max_w": P, "bs_m": [[d, 0, 0]]}
            for sweep, scheme in (("a", "pipeline"), ("a", "orthogonal"), ("a", "initial"), ("b", "joint")):
                status = "failed" if (scheme == "orthogonal" and d == 3 and P == 1.0) else "ok"
                rows.append({"task_id": f"{sweep}{scheme}{P}{d}", "sweep": sweep, "scheme": scheme, "status": status,
                             "K": 2, "N": 21, "p_max_w": P, "draw": d, "objective": "sum",
                             "scenario_json": json.dumps({"name": f"{sweep}/draw-{d}", **layout}),
                             "check_ok": None if status != "ok" else not (scheme == "initial" and d == 0),
                             "sbar_bps_hz": None if status != "ok" else float(rng.uniform(2, 9)),
                             "wall_time_s": float(rng.uniform(0.1, 2)), "outcome": "ok"})
    return pd.DataFrame(rows)


def test_sweep_report_writes_the_table_and_figures_for_any_reference(tmp_path, capsys):
    """Issue 27, item 5: ``tpc sweep-report DIR [--reference SCHEME]`` (replication.fig_sweep
    worked on any table but was offered nowhere and fixed its reference to the pipeline): the
    summary pairs layouts across sweeps, only usable rows count, the figures are PNGs."""
    from tpc.cli import main
    from tpc.sweep import report

    df = _report_table(np.random.default_rng(3))
    folder = tmp_path / "sweep"
    folder.mkdir()
    df.to_parquet(folder / sw.RESULTS_FILE, index=False)
    assert main(["sweep-report", str(folder), "--reference", "joint"]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines()[0].split()[:4] == ["objective", "scheme", "rows", "usable"]
    summary = pd.read_csv(folder / "report" / report.SUMMARY_CSV)
    assert list(summary.columns) == list(report.SUMMARY_COLUMNS)
    rows = summary.set_index("scheme")
    assert rows.loc["orthogonal", "rows"] == 8 and rows.loc["orthogonal", "usable"] == 7
    assert rows.loc["initial", "left_out"] == 2  # the checker-violating rows (two P_max)
    good = df[(df.status == "ok") & df.check_ok.fillna(False).astype(bool)]
    for scheme in ("pipeline", "orthogonal", "initial"):
        ref = good[good.scheme == "joint"].set_index(["p_max_w", "draw"]).sbar_bps_hz
        other = good[good.scheme == scheme].set_index(["p_max_w", "draw"]).sbar_bps_hz
        both = pd.concat([ref, other], axis=1, join="inner").dropna()
        gains = 100.0 * (both.iloc[:, 0] / both.iloc[:, 1] - 1.0)
        assert rows.loc[scheme, "paired_with_reference"] == len(gains)
        assert rows.loc[scheme, "reference_gain_median_pct"] == pytest.approx(float(np.median(gains)), rel=1e-12)
        assert rows.loc[scheme, "sbar_median_bps_hz"] == pytest.approx(float(other.median()), rel=1e-12)
    assert np.isnan(rows.loc["joint", "reference_gain_median_pct"])
    names = sorted(p.name for p in (folder / "report").iterdir())
    assert names == ["summary.csv", "sweep_gain.png", "sweep_sbar_cdf.png", "sweep_sbar_vs_pmax.png"]
    for name in names[1:]:
        assert (folder / "report" / name).read_bytes().startswith(b"\x89PNG")
    assert "reference joint" in err
    # its files are outputs too: a second report into the same folder needs --overwrite
    before = (folder / "report" / report.SUMMARY_CSV).read_bytes()
    assert main(["sweep-report", str(folder), "--reference", "pipeline"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "summary.csv" in err and "--overwrite" in err, err
    assert (folder / "report" / report.SUMMARY_CSV).read_bytes() == before
    assert main(["sweep-report", str(folder), "--reference", "pipeline", "--overwrite"]) == 0
    capsys.readouterr()
    assert (folder / "report" / report.SUMMARY_CSV).read_bytes() != before
    # the default reference is the pipeline; a table file works as well as its folder
    assert main(["sweep-report", str(folder / sw.RESULTS_FILE), "--out", str(tmp_path / "r2")]) == 0
    capsys.readouterr()
    assert pd.read_csv(tmp_path / "r2" / report.SUMMARY_CSV).set_index("scheme").loc["joint", "paired_with_reference"] == 8
    for argv, needle in ((["--reference", "seed"], "option '--reference seed'"), ([], "no results.parquet")):
        target = folder if argv else tmp_path / "r2"
        assert main(["sweep-report", str(target), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and needle in err, err
