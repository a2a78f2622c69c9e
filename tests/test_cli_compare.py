"""``tpc compare`` (tpc.cli.compare): several schemes side by side, each one's result folder, a failed
scheme as a FAILED row."""

from __future__ import annotations

import pytest

from tests.helpers import CLI_FAST as FAST
from tests.helpers import read_summary as _summary
from tpc.cli import main
from tpc.schemes import registry as schemes


def test_compare_prints_the_table_and_writes_each_folder(scenario_file, tmp_path, capsys):
    out = tmp_path / "cmp"
    names = ["pipeline", "orthogonal", "initial"]
    assert main(["compare", str(scenario_file), "--schemes", ",".join(names), "--out", str(out), *FAST]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0].split()[:2] == ["scheme", "S-bar"] and "wall s" in lines[0] and "checked" in lines[0]
    rows = {ln.split()[0]: ln for ln in lines[2:2 + len(names)]}
    assert list(rows) == names
    for name in names:
        summary = _summary(out / name)
        assert summary["scheme"] == name
        cells = rows[name].split()
        assert float(cells[1]) == pytest.approx(summary["final_average_sum_rate_bps_hz"], abs=5e-5)
        rates = [float(v) for v in cells[2:2 + 2]]  # K = 2 per-UAV average rates
        assert sum(rates) == pytest.approx(float(cells[1]), abs=2e-3)
        assert "feasible" in cells and cells[-3] == "ok"
        assert main(["check", str(scenario_file), str(out / name)]) == 0
    capsys.readouterr()
    # the folders are the package's own: a second run needs --overwrite
    assert main(["compare", str(scenario_file), "--schemes", "pipeline", "--out", str(out), *FAST]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_compare_rejects_bad_scheme_lists_in_one_line(scenario_file, capsys):
    for text, says in (("joint,nope", "unknown scheme 'nope'"), ("joint,joint", "lists a scheme twice"),
                       ("joint,", "expected comma-separated scheme names")):
        assert main(["compare", str(scenario_file), "--schemes", text]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"option '--schemes {text}'" in err[0] and says in err[0], err


def test_compare_reports_a_failed_scheme_and_goes_on(scenario_file, monkeypatch, capsys):
    from tpc.core.errors import SolverError

    def broken(scenario, settings, observer, objective):
        raise SolverError("stage 'x': injected failure")

    monkeypatch.setitem(schemes.REGISTRY, "broken", schemes.Scheme("broken", "fails on purpose", broken))
    assert main(["compare", str(scenario_file), "--schemes", "broken,pipeline", *FAST]) == 4
    out = capsys.readouterr().out
    assert "broken" in out and "FAILED" in out and "SolverError: stage 'x': injected failure" in out
    assert any(ln.startswith("pipeline") and "feasible" in ln for ln in out.splitlines())


def test_compare_table_has_a_row_per_scheme_with_its_numbers_or_its_failure():
    """tpc.cli.compare.compare_table on two solutions and a failure (no solve: the hover-at-start
    trajectory of a tiny layout, UAV 2 silent)."""
    from tests.helpers import hover_at_start, tiny
    from tpc.cli.compare import compare_table
    from tpc.model.checker import check
    from tpc.model.settings import Settings
    from tpc.model.solution import Solution

    sc = tiny(K=2, N=5)
    q, p = hover_at_start(sc, power_w=1.0)
    p[1] = 0.0
    sol = Solution(scenario=sc, settings=Settings(), scheme="pipeline", q=q, p=p, check=check(sc, q, p), stages={})
    lines = compare_table([("pipeline", sol, "runs/cmp/pipeline", 2.25), ("initial", sol, None, 0.5),
                           ("broken", None, "SolverError: stage 'x': injected", 1.5)])
    head, rule, first, second, failed, legend = lines
    assert head.split()[:2] == ["scheme", "S-bar"] and set(rule) == {"-"} and len(rule) == len(head)
    cells = first.split()
    rates = sol.objective_report.average_rates_bps_hz
    assert cells[:6] == ["pipeline", f"{sol.average_sum_rate_bps_hz:.4f}", f"{rates[0]:.3f}", "0.000", "2", "2.2"]
    assert cells[6:] == ["feasible", "ok", "->", "runs/cmp/pipeline"]
    assert second.split()[0] == "initial" and "->" not in second
    assert failed.split()[:2] == ["broken", "-"] and "FAILED after 1.5 s: SolverError: stage 'x': injected" in failed
    assert legend.startswith("S-bar: average sum rate")
