"""``tpc check`` (tpc.cli.check): the exact checker's verdict on a result folder or npz, exit 0 / 1 / 2."""

from __future__ import annotations

import re

import numpy as np

from tests.helpers import CLI_SMALL_TOML as SMALL
from tests.helpers import tpc
from tpc.cli import main


def test_check_reports_a_violation_with_exit_1(solved, tmp_path, capsys):
    scen, out = solved
    data = dict(np.load(out / "result.npz"))
    data["p"] = data["p"] * 3.0  # above P_max
    bad = tmp_path / "bad.npz"
    np.savez(bad, **data)
    assert main(["check", str(scen), str(bad)]) == 1
    assert "power" in capsys.readouterr().out


def test_check_rejects_malformed_npz_with_exit_2(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL)
    bad = tmp_path / "bad.npz"
    np.savez(bad, q=np.zeros((3, 2, 5)))  # wrong N, and no p
    assert main(["check", str(scen), str(bad)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_check_accepts_a_result_folder_and_explains_its_arguments(settings_run):
    """Item 4: ``tpc check SCEN DIR`` as well as ``tpc check SCEN DIR/result.npz``; item 11: both
    arguments have help text."""
    scen, out, _ = settings_run
    for target in (out, out / "result.npz"):
        proc = tpc("check", scen, target)
        assert proc.returncode == 0 and "FEASIBLE" in proc.stdout, proc.stderr
    help_text = tpc("check", "--help").stdout
    assert re.search(r"scenario\s+scenario TOML file", help_text), help_text
    assert re.search(r"result\s+result folder", help_text), help_text
