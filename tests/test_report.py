"""Sweep reports (tpc.sweep.report): usable rows, layouts paired across sweeps, gains, the summary table."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from tests.helpers import REPO_ROOT as REPO
from tpc.sweep import report as rp


def test_sweep_report_lives_in_the_installed_package():
    """The command must work from an installed tpc: tpc/ never imports ``replication``, and
    replication.fig_sweep draws its figures with tpc.sweep.report's functions."""
    import ast

    from replication import fig_sweep
    from tpc.sweep import report

    for f in sorted((REPO / "tpc").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n == "replication" or n.startswith("replication.") for n in names), f
    assert fig_sweep.usable is report.usable and fig_sweep.SCHEME_COLOURS is report.SCHEME_COLOURS


# ---- the statistics, on a table small enough to count by hand -----------------------------------------------


def _row(sweep, scheme, layout, sbar, status="ok", check_ok=True, **more):
    return {"sweep": sweep, "scheme": scheme, "status": status, "check_ok": check_ok, "sbar_bps_hz": sbar,
            "scenario_json": json.dumps({"name": f"{sweep}/{layout}", "bs_m": [[layout, 0, 0]]}), "K": 2,
            "p_max_w": 1.0, "wall_time_s": 1.0, "outcome": "ok", **more}


def _table() -> pd.DataFrame:
    """pipeline on layouts 0-3 in sweep a; orthogonal on 0-3 in sweep b (same layouts, other names):
    layout 1's orthogonal row failed, layout 2's violates the checker."""
    rows = [_row("a", "pipeline", d, s) for d, s in enumerate((4.0, 5.0, 6.0, 8.0))]
    rows += [_row("b", "orthogonal", 0, 2.0), _row("b", "orthogonal", 1, None, status="failed", check_ok=None),
             _row("b", "orthogonal", 2, 3.0, check_ok=False), _row("b", "orthogonal", 3, 4.0, outcome="degraded")]
    return pd.DataFrame(rows)


def test_usable_rows_ran_and_passed_the_checker():
    df = _table()
    assert rp.usable(df).index.tolist() == [0, 1, 2, 3, 4, 7]
    assert rp.excluded_note(df) == "left out: 1 failed, 1 checker-violating"
    assert rp.excluded_note(df.iloc[:4]) == "left out: none"


def test_layouts_pair_across_sweeps_by_the_scenario_without_its_name():
    keyed = rp.with_layout_key(_table())
    assert keyed[rp.LAYOUT_KEY].nunique() == 4
    assert keyed[rp.LAYOUT_KEY].iloc[0] == keyed[rp.LAYOUT_KEY].iloc[4]  # a/0 and b/0: one layout
    by_sweep = rp.paired(_table())  # the replication's pairing: sweep and scenario, so nothing pairs here
    assert by_sweep.notna().sum(axis=1).max() == 1
    table = rp.paired(keyed, (rp.LAYOUT_KEY,))
    np.testing.assert_allclose(np.sort(rp.gains_pct(table, "pipeline", "orthogonal")), [100.0, 100.0])
    assert rp.gains_pct(table, "pipeline", "joint").size == 0


def test_summary_counts_rows_medians_and_the_reference_gain():
    summary = rp.summary_table(_table(), "pipeline").set_index("scheme")
    assert list(rp.summary_table(_table(), "pipeline").columns) == list(rp.SUMMARY_COLUMNS)
    pipe, orth = summary.loc["pipeline"], summary.loc["orthogonal"]
    assert (pipe.rows, pipe.usable, pipe.left_out) == (4, 4, 0)
    assert pipe.sbar_median_bps_hz == pytest.approx(5.5) and pipe.sbar_q25_bps_hz == pytest.approx(4.75)
    assert math.isnan(pipe.reference_gain_median_pct) and pipe.paired_with_reference == 0
    assert (orth.rows, orth.usable, orth.left_out, orth.degraded) == (4, 2, 2, 1)
    assert orth.sbar_median_bps_hz == pytest.approx(3.0)
    # layout 0: 4 / 2, layout 3: 8 / 4, both +100 %
    assert orth.paired_with_reference == 2 and orth.reference_gain_median_pct == pytest.approx(100.0)
    assert orth.reference_at_least_as_good == 1.0
    assert summary.objective.unique().tolist() == ["sum"]  # no objective column: the seed's sum


def test_the_default_reference_is_the_pipeline_then_joint():
    df = _table()
    assert rp.default_reference(df) == "pipeline"
    assert rp.default_reference(df[df.scheme != "pipeline"].replace({"orthogonal": "joint"})) == "joint"
    assert rp.default_reference(df[df.scheme == "orthogonal"]) == "orthogonal"
