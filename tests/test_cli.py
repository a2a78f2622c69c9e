"""The ``tpc`` command line: exit codes, one-line errors, no partial output."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import REPO_ROOT, SEED_K4, small_toml
from tpc.cli import main

SMALL = small_toml("cli-small")


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    scen = d / "small.toml"
    scen.write_text(SMALL)
    assert main(["solve", str(scen), "--out", str(d / "out"), "--quiet", "--max-iter", "10"]) == 0
    return scen, d / "out"


def test_solve_writes_a_checked_result(solved, capsys):
    scen, out = solved
    assert (out / "result.npz").is_file() and (out / "summary.json").is_file()
    assert main(["check", str(scen), str(out / "result.npz")]) == 0
    assert "FEASIBLE" in capsys.readouterr().out


def test_check_reports_a_violation_with_exit_1(solved, tmp_path, capsys):
    scen, out = solved
    data = dict(np.load(out / "result.npz"))
    data["p"] = data["p"] * 3.0  # above P_max
    bad = tmp_path / "bad.npz"
    np.savez(bad, **data)
    assert main(["check", str(scen), str(bad)]) == 1
    assert "power" in capsys.readouterr().out


def test_existing_output_folder_is_refused(solved, capsys, reliability):
    scen, out = solved
    before = (out / "result.npz").read_bytes()
    assert main(["solve", str(scen), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--overwrite" in err
    assert (out / "result.npz").read_bytes() == before
    reliability("output folder exists", "refused (exit 2) unless --overwrite; old result untouched")


@pytest.mark.parametrize("text, field", [
    (SMALL.replace("slots = 41", "slots = 0"), "slots"),
    (SMALL.replace("d_min_m = 20.0", "d_min_m = -1.0"), "d_min_m"),
    (SMALL.replace("[-40, 80, 0]]", "[-40, 80, 0], [1, 2, 0]]"), "bs_m"),
    ("", "[scenario]"),
    ("[scenario\n", "invalid TOML"),
])
def test_bad_scenarios_exit_2_with_one_line(tmp_path, capsys, text, field):
    scen = tmp_path / "bad.toml"
    scen.write_text(text)
    assert main(["solve", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_check_rejects_malformed_npz_with_exit_2(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL)
    bad = tmp_path / "bad.npz"
    np.savez(bad, q=np.zeros((3, 2, 5)))  # wrong N, and no p
    assert main(["check", str(scen), str(bad)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_help_shows_examples():
    out = subprocess.run([sys.executable, "-m", "tpc.cli", "--help"], capture_output=True, text=True, cwd=REPO_ROOT)
    assert out.returncode == 0
    assert "tpc solve replication/scenarios/seed-k4.toml" in out.stdout and "exit codes" in out.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_solve_leaves_nothing_behind(tmp_path, reliability, sig):
    """A run stopped by SIGINT/SIGTERM mid-solve writes no result folder and no temporary one;
    the stop is observed by reading progress lines, not by sleeping. The child gets the default
    SIGINT disposition, as in a terminal: a shell without job control starts background jobs
    (e.g. a CI runner's) with SIGINT ignored, and children inherit that."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "tpc.cli", "solve", str(SEED_K4), "--out", str(out)],
                            stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    for line in proc.stderr:  # the hover stage runs in this process; the candidates follow in workers
        if line.startswith("[hover] it"):
            break
    proc.send_signal(sig)
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == 130, rest
    assert "interrupted" in rest
    assert list(tmp_path.iterdir()) == []
    reliability(f"run interrupted by {signal.Signals(sig).name}", "exit 130, no result or temporary folder left")


def test_infeasible_scenario_exits_3_naming_the_stage(tmp_path, capsys, reliability):
    """Two UAVs that must swap places in a 0.5 m altitude band with 2 flying slots: no
    collision-free flight exists; the CLI says which stage and what to change, exit 3. (P_max is
    low enough for the links to be noise-limited, so the best hover has both links on and the
    swap is needed: with one link off the off UAV could simply stay.)"""
    text = (SMALL.replace("slots = 41", "slots = 5").replace("h_max_m = 200.0", "h_max_m = 100.5")
            .replace("p_max_w = 1.0", "p_max_w = 1.0e-4")
            .replace("[[0, 0, 100], [30, 0, 100]]", "[[0, 0, 100], [20, 0, 100]]")
            .replace("[[100, 0, 0], [-40, 80, 0]]", "[[20, 0, 0], [0, 0, 0]]"))
    scen = tmp_path / "swap.toml"
    scen.write_text(text)
    assert main(["solve", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "stage 'fewest slots'" in err
    suggested = int(re.search(r"slots = (\d+) is solvable", err).group(1))
    assert not (tmp_path / "o").exists()
    # and the suggested horizon really suffices
    scen.write_text(text.replace("slots = 5", f"slots = {suggested}"))
    assert main(["solve", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    reliability("infeasible scenario (no collision-free flight in half the horizon)",
                "exit 3, one line naming the stage and the remedy")
