"""Sweep reports (tpc.sweep.report): usable rows, layouts paired across sweeps, gains, the summary table."""

from __future__ import annotations

from tests.helpers import REPO_ROOT as REPO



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
