"""replication.sweep_numbers: the price-of-fairness numbers and figure over the fairness sweep,
on a small synthetic table whose answers are known."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from replication import fig_sweep, sweep_numbers


def _row(draw, scheme, objective, sbar, min_rate, silent, value, status="ok", ok=True, sweep="fairness-k4"):
    return {"sweep": sweep, "draw": draw, "scheme": scheme, "objective": objective, "status": status,
            "check_ok": ok, "sbar_bps_hz": sbar, "min_rate_bps_hz": min_rate, "silent_uavs": silent,
            "objective_value": value}


def _table():
    rows = []
    for d in range(3):
        rows.append(_row(d, "joint", "sum", 10.0, 0.0 if d < 2 else 1.0, 1 if d < 2 else 0, 10.0))
        rows.append(_row(d, "joint", "max-min", 9.0, 2.0 + d, 0, 2.0 + d))
        rows.append(_row(d, "orthogonal", "max-min", 8.0, 2.0, 0, 2.0))
    rows.append(_row(3, "joint", "max-min", 1.0, 1.0, 0, 1.0, status="failed", ok=None))
    rows.append(_row(0, "joint", "sum", 9.0, 0.0, 1, 9.0, sweep="joint-vs-seed-k4"))
    return pd.DataFrame(rows)


def test_fairness_counts_costs_and_wins():
    f = sweep_numbers.fairness(_table())
    by = {(r["objective"], r["scheme"]): r for r in f["table"]}
    s, m, t = by["sum", "joint"], by["max-min", "joint"], by["max-min", "orthogonal"]
    assert s["rows"] == 3 and s["layouts_with_silent"] == 2 and s["silent_uavs"] == 2
    assert s["sbar_cost_median"] == 0.0
    assert m["rows"] == 3 and m["not_ok"] == 1  # the failed row is counted, not used
    assert m["sbar_cost_median"] == pytest.approx(0.1) and m["sbar_cost_max"] == pytest.approx(0.1)
    assert m["mean_min_rate"] == pytest.approx(3.0) and m["median_min_rate"] == pytest.approx(3.0)
    assert t["sbar_cost_median"] == pytest.approx(0.2)
    # max-min of the default against TDMA: ties on draw 0 (2.0 = 2.0), wins on 1 and 2
    assert f["vs_tdma"] == [{"objective": "max-min", "pairs": 3, "default_wins": 2, "ties": 1, "tdma_wins": 0}]
    # draw 0's sum row against the joint-vs-seed-k4 row: 10 / 9 - 1
    assert f["sum_vs_joint_sweep"]["pairs"] == 1
    assert f["sum_vs_joint_sweep"]["largest_gain"] == pytest.approx(1 / 9)
    text = sweep_numbers.fairness_markdown({"available": True, "fairness": f})
    assert "| max-min | default | 3 | 9.000 | 10.0% / 10.0% | 3.000 / 3.000 | 0 | 0 |" in text
    assert "higher than TDMA's (under the same objective) by more than 0.1% on 2 of 3 layouts, within 0.1% on 1" in text


def test_max_min_rows_say_whether_they_ran_with_the_jump():
    """The fairness table counts the default's max-min rows by the objective_jump they ran with
    (settings_json): today's default, another value, or none (rows older than the setting)."""
    import json

    from tpc.model.settings import Settings

    df = _table()
    now = Settings().objective_jump
    jumps = {0: {"objective_jump": now}, 1: {"objective_jump": now + 0.01}, 2: {}}
    df["settings_json"] = [json.dumps(jumps.get(r.draw, {})) if (r.objective, r.scheme) == ("max-min", "joint")
                           else "{}" for r in df.itertuples()]
    j = sweep_numbers.fairness(df)["max_min_jump"]
    assert j == {"rows": 3, "at_default": 1, "other": 1, "predate": 1, "default": now}  # the failed row is not used
    text = sweep_numbers.fairness_markdown({"available": True, "fairness": sweep_numbers.fairness(df)})
    assert f"Of the default's 3 max-min rows, 1 ran with the max-min jump at today's default (`objective_jump` = {now:g}" in text
    assert sweep_numbers.fairness(_table())["max_min_jump"]["predate"] == 3  # no settings recorded at all


def test_no_fairness_rows_says_not_run(tmp_path):
    df = _table()
    df = df[df["sweep"] != "fairness-k4"]
    assert sweep_numbers.fairness(df) is None
    assert "has not been run" in sweep_numbers.fairness_markdown({"available": True, "fairness": None})
    assert fig_sweep.fairness_figure(df, tmp_path / "f.png") is None and not (tmp_path / "f.png").exists()


def test_fairness_figure_is_drawn_from_the_usable_rows(tmp_path):
    path = fig_sweep.fairness_figure(_table(), tmp_path / "f.png")
    assert path == tmp_path / "f.png" and path.stat().st_size > 1000
    assert not math.isnan(sweep_numbers.fairness(_table())["table"][0]["mean_sbar"])
