"""Results taken elsewhere (issue 13 item 4): ``tpc export`` (CSV, Parquet, JSON; one row per UAV
and slot) and ``tpc plot``, run as a user runs them, checked against the result arrays and the
model's rates."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest

from tests.helpers import RTOL_SAME_FORMULA, small_toml
from tests.test_cli import one_line_error, tpc
from tpc import model
from tpc.export import COLUMNS, trajectory_table
from tpc.scenario import load_scenario


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    scen = d / "s.toml"
    scen.write_text(small_toml("export-small"))
    proc = tpc("solve", scen, "--out", d / "out", "--quiet", "--scheme", "pipeline", "--set", "sca_max_iter=5")
    assert proc.returncode == 0, proc.stderr[-2000:]
    with np.load(d / "out" / "result.npz") as z:
        q, p = z["q"], z["p"]
    return d, scen, q, p, json.loads((d / "out" / "summary.json").read_text())


def _expected_rows(scen, q, p) -> pd.DataFrame:
    sc = load_scenario(scen)
    K, T = p.shape
    rate = model.rates_bps_hz(sc, q[:, :, 1:-1], p[:, 1:-1])  # [K, N]
    rows = []
    for k in range(K):
        for n in range(T):
            rows.append({"uav": k + 1, "slot": n, "x_m": q[0, k, n], "y_m": q[1, k, n], "z_m": q[2, k, n],
                         "power_w": p[k, n], "rate_bps_hz": rate[k, n - 1] if 1 <= n <= T - 2 else np.nan})
    return pd.DataFrame(rows)


def _same(df: pd.DataFrame, expected: pd.DataFrame) -> None:
    assert list(df.columns) == list(COLUMNS)
    assert df["uav"].tolist() == expected["uav"].tolist() and df["slot"].tolist() == expected["slot"].tolist()
    for col in ("x_m", "y_m", "z_m", "power_w"):
        np.testing.assert_array_equal(df[col].to_numpy(float), expected[col].to_numpy(float))
    np.testing.assert_allclose(df["rate_bps_hz"].to_numpy(float), expected["rate_bps_hz"].to_numpy(float),
                               rtol=RTOL_SAME_FORMULA, equal_nan=True)


@pytest.mark.parametrize("fmt", ["csv", "parquet", "json"])
def test_export_writes_one_row_per_uav_and_slot(run, fmt):
    """Property: every format holds q, p exactly (UAVs 1..K, slots 0..N+1) and each UAV's own
    rate from tpc.model; the decision rows' per-slot sums average to the S-bar of summary.json."""
    d, scen, q, p, summary = run
    out = d / f"table.{fmt}"
    proc = tpc("export", d / "out", "--format", fmt, "--out", out)
    assert proc.returncode == 0, proc.stderr
    df = {"csv": pd.read_csv, "parquet": pd.read_parquet, "json": lambda f: pd.DataFrame(json.loads(f.read_text()))}[fmt](out)
    _same(df, _expected_rows(scen, q, p))
    sbar = df[df["decision"]].groupby("slot")["rate_bps_hz"].sum().mean()
    assert sbar == pytest.approx(summary["final_average_sum_rate_bps_hz"], rel=1e-9)


def test_export_to_stdout_and_from_a_bare_npz(run):
    d, scen, q, p, _ = run
    text = tpc("export", d / "out").stdout  # csv on stdout by default
    _same(pd.read_csv(io.StringIO(text)), _expected_rows(scen, q, p))
    rows = json.loads(tpc("export", d / "out" / "result.npz", "--format", "json").stdout)
    assert rows[0]["uav"] == 1 and rows[0]["slot"] == 0 and rows[0]["rate_bps_hz"] is None
    bare = d / "elsewhere" / "copy.npz"
    bare.parent.mkdir()
    bare.write_bytes((d / "out" / "result.npz").read_bytes())
    one_line_error(tpc("export", bare), 2, "--scenario")
    text = tpc("export", bare, "--scenario", scen).stdout
    _same(pd.read_csv(io.StringIO(text)), _expected_rows(scen, q, p))
    one_line_error(tpc("export", d / "out", "--format", "parquet"), 2, "--out")


def test_export_refuses_a_result_of_another_scenario(run, tmp_path):
    d, _, _, _, _ = run
    other = tmp_path / "other.toml"
    other.write_text(small_toml("other", slots=21))
    one_line_error(tpc("export", d / "out" / "result.npz", "--scenario", other), 2, "shape", "'other'")


def test_trajectory_table_library_form(run):
    d, scen, q, p, _ = run
    df = trajectory_table(load_scenario(scen), q, p)
    assert len(df) == q.shape[1] * q.shape[2] and df["decision"].sum() == q.shape[1] * (q.shape[2] - 2)
    assert df["time_s"].iloc[1] == pytest.approx(load_scenario(scen).slot_s)


def test_plot_writes_the_trajectory_and_rate_figure(run):
    """``tpc plot SCENARIO RESULT --out fig.png``: a PNG of the result (folder or npz)."""
    d, scen, _, _, _ = run
    for target, name in ((d / "out", "fig.png"), (d / "out" / "result.npz", "fig-npz.png")):
        proc = tpc("plot", scen, target, "--out", d / name)
        assert proc.returncode == 0, proc.stderr
        png = (d / name).read_bytes()
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 20_000
    one_line_error(tpc("plot", scen, d / "missing", "--out", d / "x.png"), 2, "missing")
