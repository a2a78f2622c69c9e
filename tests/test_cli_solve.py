"""``tpc solve`` (tpc.cli.solve): a checked result folder, exit codes, one-line errors, no partial output."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import CLI_SMALL_TOML as SMALL
from tests.helpers import REPO_ROOT, SEED_K4, one_line_error, tpc
from tpc.cli import main


def test_solve_writes_a_checked_result(solved, capsys):
    scen, out = solved
    assert (out / "result.npz").is_file() and (out / "summary.json").is_file()
    assert main(["check", str(scen), str(out / "result.npz")]) == 0
    assert "FEASIBLE" in capsys.readouterr().out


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


def test_no_flight_found_exits_3_naming_the_stage_and_writes_the_fallback(tmp_path, capsys, reliability):
    """Two UAVs that must swap places in a 0.5 m altitude band with 2 flying slots: no
    collision-free flight exists; the CLI says which stage and what to change, exit 3, and writes
    the stay-at-start trajectory (always feasible: it is not a proof of infeasibility that the
    method found no flight) with outcome "fallback". (P_max is low enough for the links to be
    noise-limited, so the best hover has both links on and the swap is needed: with one link off
    the off UAV could simply stay.)"""
    text = (SMALL.replace("slots = 41", "slots = 5").replace("h_max_m = 200.0", "h_max_m = 100.5")
            .replace("p_max_w = 1.0", "p_max_w = 1.0e-4")
            .replace("[[0, 0, 100], [30, 0, 100]]", "[[0, 0, 100], [20, 0, 100]]")
            .replace("[[100, 0, 0], [-40, 80, 0]]", "[[20, 0, 0], [0, 0, 0]]"))
    scen = tmp_path / "swap.toml"
    scen.write_text(text)
    assert main(["solve", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    cap = capsys.readouterr()
    err, out = cap.err.strip(), cap.out
    assert len(err.splitlines()) == 1 and "stage 'fewest slots'" in err
    suggested = int(re.search(r"slots = (\d+) is solvable", err).group(1))
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["outcome"] == "fallback" and "stage 'fewest slots'" in summary["fallback_reason"]
    assert main(["check", str(scen), str(tmp_path / "o" / "result.npz")]) == 0
    q = np.load(tmp_path / "o" / "result.npz")["q"]
    assert np.all(q == q[:, :, :1])  # every UAV stayed at its start
    # and the suggested horizon really suffices
    scen.write_text(text.replace("slots = 5", f"slots = {suggested}"))
    assert main(["solve", str(scen), "--out", str(tmp_path / "o2"), "--quiet"]) == 0
    assert json.loads((tmp_path / "o2" / "summary.json").read_text())["outcome"] == "ok"
    assert "outcome FALLBACK" in out.strip().splitlines()[-1]
    reliability("no collision-free flight found in half the horizon",
                "exit 3, one line naming the stage and the remedy, stay-at-start fallback written (checked)")


def test_scenario_settings_table_is_used_and_set_overrides_it(settings_run):
    """Item 1: the scenario file's [settings] reach the solver (sca_max_iter = 1 ran 200 before);
    ``--set`` overrides them, parsed to the field's type."""
    _, out, _ = settings_run
    summary = json.loads((out / "summary.json").read_text())
    got = summary["settings"]
    assert (got["sca_max_iter"], got["hover_max_iter"], got["extrapolate"]) == (1, 4, False)
    assert got["power_polish_below"] == "inf"  # summary.json writes non-finite floats as strings
    assert summary["stages"]["flight_sca"]["loops"][0]["iterations"] <= 1


def test_bad_scenario_settings_and_unknown_tables_exit_2(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL + "\n[settings]\nsca_max_iter = 0\n")
    one_line_error(tpc("solve", scen, "--out", tmp_path / "o"), 2, "[settings]: setting 'sca_max_iter' = 0")
    scen.write_text(SMALL + "\n[setings]\nsca_max_iter = 1\n")
    one_line_error(tpc("check", scen, tmp_path), 2, "table 'setings' is not part of a scenario file")


def test_progress_shows_objectives_per_slot_with_unit_and_change(settings_run):
    """Item 3: every rate stage prints S/slot in bit/s/Hz with the change per iteration; the flight
    stage's values are on the scale of the final S-bar, not a sum over slots."""
    _, out, proc = settings_run
    lines = proc.stderr.splitlines()
    its = [line for line in lines if re.match(r"\[(hover|flight)[^\]]*\] it ", line)]
    assert its and all("bit/s/Hz" in line for line in its), its[:3]
    assert any("(change +" in line for line in its)
    flight = [float(re.search(r"S/slot ([0-9.]+) bit/s/Hz", line).group(1))
              for line in lines if line.startswith("[flight] it")]
    final = json.loads((out / "summary.json").read_text())["final_average_sum_rate_bps_hz"]
    assert flight and all(0.2 * final < v < 2.0 * final for v in flight), (flight, final)
    assert lines[0].startswith("progress: S/slot")


def test_recording_has_its_own_overwrite_rule(tmp_path):
    """Item 9: a recording left by an earlier (e.g. interrupted) run is refused with a pointer to
    --overwrite-record, which replaces it and leaves an existing result folder alone."""
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL)
    rrd = tmp_path / "run.rrd"
    rrd.write_bytes(b"RRF2 left over by an interrupted run")  # a Rerun file's magic (tpc.io.output_claim)
    common = ("--quiet", "--scheme", "pipeline", "--set", "sca_max_iter=2", "--record", rrd)
    one_line_error(tpc("solve", scen, "--out", tmp_path / "a", *common), 2, "--overwrite-record")
    assert not (tmp_path / "a").exists()
    assert tpc("solve", scen, "--out", tmp_path / "a", *common, "--overwrite-record").returncode == 0
    assert rrd.read_bytes() != b"RRF2 left over by an interrupted run"
    before = (tmp_path / "a" / "result.npz").read_bytes()
    one_line_error(tpc("solve", scen, "--out", tmp_path / "a", *common, "--overwrite-record"), 2,
                   "output folder", "--overwrite")
    assert (tmp_path / "a" / "result.npz").read_bytes() == before
