"""The ``tpc`` command line: exit codes, one-line errors, no partial output."""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
from pathlib import Path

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


# ---- issue 13: the conventions a user expects, each run as a user runs it ---------------------------

def tpc(*args: str, cwd=REPO_ROOT, timeout: float = 300, module: str = "tpc.cli") -> subprocess.CompletedProcess:
    """``python -m tpc.cli ARGS`` (or ``-m tpc``) in the repository, as a user types it."""
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def one_line_error(proc: subprocess.CompletedProcess, code: int, *needles: str) -> str:
    err = proc.stderr.strip()
    assert proc.returncode == code, (proc.returncode, proc.stdout[-500:], err[-2000:])
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def test_version_everywhere():
    """Item 2: ``tpc --version``, ``python -m tpc --version`` and ``tpc.__version__`` agree with
    the package metadata."""
    from importlib import metadata

    import tpc as package

    assert package.__version__ == metadata.version("tpc")
    for module in ("tpc.cli", "tpc"):
        out = tpc("--version", module=module)
        assert out.returncode == 0 and out.stdout.strip() == f"tpc {package.__version__}", out
    assert tpc("--help", module="tpc").stdout == tpc("--help").stdout


#: Importing every module of the package tpc.cli in a fresh interpreter, then ``tpc --version``:
#: the tpc modules and whether NumPy is loaded, after each.
_CLI_IMPORTS = """
import json, pkgutil, importlib, sys
import tpc.cli
names = [m.name for m in pkgutil.iter_modules(tpc.cli.__path__)]
for name in names:
    importlib.import_module("tpc.cli." + name)
after_import = (sorted(m for m in sys.modules if m.startswith("tpc")), "numpy" in sys.modules)
try:
    tpc.cli.main(["--version"])
except SystemExit:
    pass
after_version = sorted(m for m in sys.modules if m.startswith("tpc") or m in ("clarabel", "cvxpy", "scs"))
print(json.dumps([names, after_import, after_version]))
"""


def test_the_cli_package_imports_no_numpy_and_no_solver_before_a_command_runs():
    """Issue 28: tpc/cli/ is a package, one module per command. Importing every one of its modules
    loads no NumPy and no tpc module but the command line's own and tpc.core's errors and exit codes
    (so the SIGTERM handler, installed first in main, comes before any heavy import: test_signals);
    ``tpc --version`` then imports no solver module (tpc.conic, tpc.algorithms, the schemes that
    solve, Clarabel, CVXPY, SCS)."""
    out = subprocess.run([sys.executable, "-c", _CLI_IMPORTS], capture_output=True, text=True, cwd=REPO_ROOT,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    names, (imported, numpy_loaded), after_version = json.loads(out.stdout.splitlines()[-1])
    assert {"__main__", "solve", "compare", "check", "export", "plot", "settings"} <= set(names), names
    assert not numpy_loaded
    assert {m for m in imported if not m.startswith("tpc.cli")} == {"tpc", "tpc.core", "tpc.core.errors",
                                                                    "tpc.core.exits"}, imported
    solver = [m for m in after_version if m in ("clarabel", "cvxpy", "scs")
              or m.startswith(("tpc.conic", "tpc.algorithms", "tpc.schemes.pipeline", "tpc.schemes.joint",
                               "tpc.schemes.objective_stage"))]
    assert not solver, solver


def test_settings_command_lists_every_field_with_default_range_and_unit():
    """Item 1: ``tpc settings`` prints every Settings field, its default, range and unit (from
    the one table tpc.model.setting_specs.SPECS); ``--toml`` a [settings] table that loads as the defaults."""
    import tomllib

    from tpc.model.setting_specs import SPECS
    from tpc.model.settings import Settings, defaults

    out = tpc("settings")
    assert out.returncode == 0, out.stderr
    rows = {line.split()[0]: line.split() for line in out.stdout.splitlines() if line and not line.startswith(" ")}
    for name, default in defaults().items():
        assert name in rows, name
        assert SPECS[name].range_text() in out.stdout
        if SPECS[name].unit:
            assert rows[name][-1] == SPECS[name].unit, rows[name]
    toml = tpc("settings", "--toml").stdout
    uncommented = "\n".join(line.split("#")[1].strip() if line.startswith("# ") else line.split("#")[0]
                            for line in toml.splitlines())
    table = tomllib.loads(uncommented)["settings"]
    assert Settings(**table) == Settings() and set(table) == set(SPECS)


@pytest.fixture(scope="module")
def settings_run(tmp_path_factory):
    """One solve with a [settings] table in the scenario and a --set on top (the cheap scheme)."""
    d = tmp_path_factory.mktemp("settings-run")
    scen = d / "s.toml"
    scen.write_text(SMALL + "\n[settings]\nsca_max_iter = 1\nhover_max_iter = 3\nextrapolate = false\n")
    proc = tpc("solve", scen, "--out", d / "out", "--scheme", "pipeline", "--set", "hover_max_iter=4",
               "--set", "power_polish_below=inf")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return scen, d / "out", proc


def test_scenario_settings_table_is_used_and_set_overrides_it(settings_run):
    """Item 1: the scenario file's [settings] reach the solver (sca_max_iter = 1 ran 200 before);
    ``--set`` overrides them, parsed to the field's type."""
    _, out, _ = settings_run
    summary = json.loads((out / "summary.json").read_text())
    got = summary["settings"]
    assert (got["sca_max_iter"], got["hover_max_iter"], got["extrapolate"]) == (1, 4, False)
    assert got["power_polish_below"] == "inf"  # summary.json writes non-finite floats as strings
    assert summary["stages"]["flight_sca"]["loops"][0]["iterations"] <= 1


@pytest.mark.parametrize("args, needles", [
    (["--set", "sca_max_iter=0"], ["option '--set sca_max_iter=0'", "setting 'sca_max_iter' = 0"]),
    (["--set", "sca_max_iter=lots"], ["option '--set sca_max_iter=lots'", "must be an integer"]),
    (["--set", "extrapolate=yes"], ["option '--set extrapolate=yes'", "true or false"]),
    (["--set", "warp=9"], ["option '--set warp=9'", "'warp' is not a setting"]),
    (["--set", "sca_max_iter"], ["option '--set sca_max_iter'", "NAME=VALUE"]),
    (["--max-iter", "0"], ["option '--max-iter 0'", "'sca_max_iter'"]),
    (["--tol", "2"], ["option '--tol 2'", "'sca_tol'"]),
    (["--max-iter", "5", "--set", "sca_max_iter=6"], ["already given by '--max-iter 5'"]),
])
def test_bad_settings_on_the_command_line_name_the_flag(tmp_path, args, needles):
    """Item 1: one line, exit 2, naming the flag as typed and the setting; nothing written."""
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL)
    one_line_error(tpc("solve", scen, "--out", tmp_path / "o", *args), 2, *needles)
    assert not (tmp_path / "o").exists()


def test_bad_scenario_settings_and_unknown_tables_exit_2(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL + "\n[settings]\nsca_max_iter = 0\n")
    one_line_error(tpc("solve", scen, "--out", tmp_path / "o"), 2, "[settings]: setting 'sca_max_iter' = 0")
    scen.write_text(SMALL + "\n[setings]\nsca_max_iter = 1\n")
    one_line_error(tpc("check", scen, tmp_path), 2, "table 'setings' is not part of a scenario file")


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


def test_result_folder_follows_the_umask(settings_run):
    """Item 8: the folder is 0755 under umask 022 (mkdtemp's 0700 before), like its files."""
    _, out, _ = settings_run
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~_umask()
    for f in out.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~_umask()


def test_result_folder_follows_a_strict_umask_too(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL)
    proc = subprocess.run(["sh", "-c", f'umask 077 && "{sys.executable}" -m tpc.cli solve "{scen}" --out '
                           f'"{tmp_path / "o"}" --quiet --scheme pipeline --set sca_max_iter=2'],
                          capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_IMODE((tmp_path / "o").stat().st_mode) == 0o700
    assert stat.S_IMODE((tmp_path / "o" / "summary.json").stat().st_mode) == 0o600


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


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
    rrd.write_bytes(b"RRF2 left over by an interrupted run")  # a Rerun file's magic (tpc.io.outputs)
    common = ("--quiet", "--scheme", "pipeline", "--set", "sca_max_iter=2", "--record", rrd)
    one_line_error(tpc("solve", scen, "--out", tmp_path / "a", *common), 2, "--overwrite-record")
    assert not (tmp_path / "a").exists()
    assert tpc("solve", scen, "--out", tmp_path / "a", *common, "--overwrite-record").returncode == 0
    assert rrd.read_bytes() != b"RRF2 left over by an interrupted run"
    before = (tmp_path / "a" / "result.npz").read_bytes()
    one_line_error(tpc("solve", scen, "--out", tmp_path / "a", *common, "--overwrite-record"), 2,
                   "output folder", "--overwrite")
    assert (tmp_path / "a" / "result.npz").read_bytes() == before



# ---- the exit-code table (issue 12): one test per code and command ------------------------------------------

SWAP = (SMALL.replace("slots = 41", "slots = 5").replace("h_max_m = 200.0", "h_max_m = 100.5")
        .replace("p_max_w = 1.0", "p_max_w = 1.0e-4")
        .replace("[[0, 0, 100], [30, 0, 100]]", "[[0, 0, 100], [20, 0, 100]]")
        .replace("[[100, 0, 0], [-40, 80, 0]]", "[[20, 0, 0], [0, 0, 0]]"))


def _fake_sweep_rows(monkeypatch, rows):
    """run_sweep with run_tasks replaced: the rows below are what the tasks 'returned'."""
    from tpc.sweep import driver

    def fake(sweep, todo, table, *args, **kwargs):
        for task, (status, outcome) in zip(todo, rows * len(todo)):
            table.put({"task_id": task.task_id, "scheme": task.scheme, "status": status, "outcome": outcome,
                       "error": None if status == "ok" else "injected"})

    monkeypatch.setattr(driver, "run_tasks", fake)


def _raise(monkeypatch, target, name, exc):
    def boom(*args, **kwargs):
        raise exc

    monkeypatch.setattr(target, name, boom)


EXIT_CASES = [(0, "solve"), (0, "check"), (0, "sweep"), (1, "check"), (1, "sweep"), (2, "solve"), (2, "check"),
              (2, "sweep"), (3, "solve"), (4, "solve"), (5, "solve"), (5, "sweep"), (70, "solve"), (70, "check"),
              (70, "sweep"), (130, "solve"), (130, "check"), (130, "sweep")]


@pytest.mark.parametrize("code, command", EXIT_CASES, ids=[f"{c}-{m}" for c, m in EXIT_CASES])
def test_exit_code_table(tmp_path, capsys, monkeypatch, solved, reliability, code, command):
    """Each code of the README's table, from each command that can give it; every non-zero code
    comes with exactly one stderr line and no traceback."""
    import tpc.io.result_file
    import tpc.schemes.pipeline
    from tpc import sweep as sw
    from tpc.core.errors import SolverError

    scen, out = solved
    sweep_file = tmp_path / "w.toml"
    (tmp_path / "s.toml").write_text(SMALL.replace("slots = 41", "slots = 11"))
    sweep_file.write_text('[sweep]\nname = "codes"\nbase = "s.toml"\nschemes = ["pipeline", "initial"]\n')
    argv = {"solve": ["solve", str(scen), "--out", str(tmp_path / "o"), "--quiet", "--scheme", "pipeline"],
            "check": ["check", str(scen), str(out / "result.npz")],
            "sweep": ["sweep", str(sweep_file), "--out", str(tmp_path / "o")]}[command]
    if (code, command) == (1, "check"):
        data = dict(np.load(out / "result.npz"))
        data["p"] = data["p"] * 3.0
        np.savez(tmp_path / "bad.npz", **data)
        argv[2] = str(tmp_path / "bad.npz")
    elif code == 2:
        (tmp_path / "broken.toml").write_text("[scenario\n")
        if command == "sweep":
            argv[1] = str(tmp_path / "broken.toml")
        elif command == "check":
            np.savez(tmp_path / "bad.npz", q=np.zeros((3, 2, 5)))
            argv[2] = str(tmp_path / "bad.npz")
        else:
            argv[1] = str(tmp_path / "broken.toml")
    elif code == 3:
        (tmp_path / "swap.toml").write_text(SWAP)
        argv[1] = str(tmp_path / "swap.toml")
    elif code == 4:
        _raise(monkeypatch, tpc.schemes.pipeline, "solve", SolverError("stage 'flight': injected, nothing usable"))
    elif (code, command) == (5, "solve"):
        from tests.test_faults import FailStage
        from tpc.conic import step_solver

        monkeypatch.setattr(step_solver, "_run_attempt", FailStage("solver_error", "flight"))
    elif command == "sweep" and code in (0, 1, 5):
        _fake_sweep_rows(monkeypatch, {0: [("ok", "ok")], 1: [("ok", "ok"), ("failed", None)],
                                       5: [("ok", "ok"), ("ok", "degraded")]}[code])
    elif code in (70, 130):
        exc = RuntimeError("injected") if code == 70 else KeyboardInterrupt()
        target, name = {"solve": (tpc.schemes.pipeline, "solve"), "check": (tpc.io.result_file, "check_file"),
                        "sweep": (sw.driver, "run_sweep")}[command]
        _raise(monkeypatch, target, name, exc)
    assert main(argv) == code
    err = capsys.readouterr().err.strip()
    if code not in (0, 1, 5):
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    if code == 4:
        assert not (tmp_path / "o").exists()
    if code in (3, 5) and command == "solve":
        assert (tmp_path / "o" / "result.npz").is_file()
    reliability(f"[12.5] exit code {code}", f"given by {command} as the README table says")


def test_readme_exit_code_table_is_the_one_the_code_follows():
    from tpc.core import exits

    readme = (REPO_ROOT / "README.md").read_text()
    table = readme.split("### Exit codes", 1)[1].split("\n\n", 2)[2]
    codes = [int(m) for m in re.findall(r"^\| (\d+) \|", table, re.M)]
    assert codes == [c for c, _ in exits.TABLE] == [0, 1, 2, 3, 4, 5, 70, 130, 141]
    help_text = subprocess.run([sys.executable, "-m", "tpc.cli", "--help"], capture_output=True, text=True,
                               cwd=REPO_ROOT).stdout
    for code, _ in exits.TABLE:
        assert re.search(rf"^\s+{code}\s", help_text, re.M), code


_LONG_SOLVE = """
import sys, time
import numpy as np
from tpc.model.block import Block
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings
from tpc.conic.step_solver import solve_rate_step
K, M = 24, 40  # one rate step of ~5-10 s: 24 (24 - 1) 40 interference cones
rng = np.random.default_rng(1)
starts = [[30.0 * (k % 5), 30.0 * (k // 5), 100.0] for k in range(K)]
bss = np.column_stack([rng.uniform(0, 800, K), rng.uniform(0, 800, K), np.zeros(K)]).tolist()
sc = Scenario(name="long", slots=2 * M + 1, h_min_m=100.0, h_max_m=200.0, v_level_mps=20.0, v_ascend_mps=5.0,
              v_descend_mps=5.0, d_min_m=20.0, p_max_w=1.0, bandwidth_hz=1e7, noise_psd_dbm_per_hz=-160.0,
              gain_1m_db=-50.0, uav_start_m=starts, bs_m=bss)
start = sc.uav_start_m.T.copy()
q = np.repeat(start[:, :, None], M, axis=2)
q[2] += 1.0
print("solving", flush=True)
t0 = time.perf_counter()
try:
    info = solve_rate_step(Block(scenario=sc, M=M, left=start, right=start), q, np.ones((K, M)), Settings()).info
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
print(f"done {time.perf_counter() - t0:.3f} {info.solver_iterations}", flush=True)
"""


@pytest.mark.slow
def test_sigint_stops_a_long_clarabel_solve_within_an_interior_point_iteration(reliability):
    """Ctrl-C during one long Clarabel solve (tpc.core.interrupt): the process stops after about one
    interior-point iteration, not at the end of the solve. Measured as a ratio to the same
    solve run to completion (no absolute time is asserted: the machine may be loaded): the
    stop comes well before the remaining solve time, and within a few iterations' time."""
    import time

    def start():
        proc = subprocess.Popen([sys.executable, "-c", _LONG_SOLVE], cwd=REPO_ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        assert proc.stdout.readline().strip() == "solving"
        return proc

    full = start()
    out, err = full.communicate(timeout=600)
    seconds, iterations = out.split()[1:3]
    total, per_iteration = float(seconds), float(seconds) / int(iterations)
    proc = start()
    wait = 0.3 * total
    time.sleep(wait)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=600)
    latency = time.perf_counter() - t0
    assert proc.returncode == 130 and "interrupted" in out, (out, err)
    assert latency < 0.5 * (total - wait), (latency, total)
    assert latency < 5 * per_iteration + 1.0, (latency, per_iteration)
    reliability("[12] SIGINT during a long Clarabel solve (K = 24, 40 slots)", "stops within about one interior-point iteration")


# ---- issue 25.5: --overwrite counts only regular files of tpc's content --------------------------------

def _stay_folder(path, scen):
    from tpc.schemes.pipeline import stay_at_start
    from tpc.io.results import write_result
    from tpc.model.scenario import read_scenario_file
    from tpc.model.settings import Settings

    return write_result(path, stay_at_start(read_scenario_file(scen)[0], Settings(), "pipeline", "test"))


def test_overwrite_never_deletes_what_only_looks_like_a_tpc_result(tmp_path, capsys, reliability):
    """A folder with tpc's summary.json and sub-FOLDERS named result.npz/ or meta.json/ (or a link,
    a FIFO, a non-zip result.npz, a meta.json that is not JSON) is not a tpc result: --overwrite
    refuses it (exit 2) and every file in it stays; a genuine one is replaced, and a file put into
    it after the check is never deleted with the old result."""
    import tpc.io.outputs as outputs
    from tpc.io.outputs import is_tpc_result

    scen = tmp_path / "s.toml"
    scen.write_text(SMALL.replace("slots = 41", "slots = 11"))
    genuine = _stay_folder(tmp_path / "genuine", scen)
    summary = (genuine / "summary.json").read_bytes()
    assert is_tpc_result(genuine) == (True, "")

    def fake(name: str, make) -> object:
        folder = tmp_path / name
        folder.mkdir()
        (folder / "summary.json").write_bytes(summary)
        make(folder)
        return folder

    def sub_folder(entry):
        def make(folder):
            (folder / entry).mkdir()
            (folder / entry / "precious.txt").write_text("mine\n")
        return make

    fakes = {"dir-npz": sub_folder("result.npz"), "dir-meta": sub_folder("meta.json"),
             "link-npz": lambda f: os.symlink(tmp_path / "elsewhere.npz", f / "result.npz"),
             "fifo-meta": lambda f: os.mkfifo(f / "meta.json"),
             "text-npz": lambda f: (f / "result.npz").write_text("not a zip\n"),
             "bad-meta": lambda f: (f / "meta.json").write_text("{not json")}
    (tmp_path / "elsewhere.npz").write_bytes((genuine / "result.npz").read_bytes())
    for name, make in fakes.items():
        folder = fake(name, make)
        before = sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))
        ok, why = is_tpc_result(folder)
        assert not ok, name
        assert main(["solve", str(scen), "--out", str(folder), "--overwrite", "--quiet", "--max-iter", "2"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "not a tpc result" in err, err
        assert sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) == before, name
    assert (tmp_path / "dir-npz" / "result.npz" / "precious.txt").read_text() == "mine\n"
    assert (tmp_path / "elsewhere.npz").is_file()
    # a stale temporary holding an 'old' folder with a sub-folder is not tpc's either
    stale = tmp_path / ".genuine.old-999999999-x"
    (stale / "old" / "result.npz").mkdir(parents=True)
    (stale / "old" / "result.npz" / "precious.txt").write_text("mine\n")
    assert not outputs._only_tpc_files(stale)
    # a user file that appears between the check and the replacement survives it
    real_replace = outputs.replace

    def sneaky(src, dst):
        real_replace(src, dst)
        if Path(dst).name == "old":
            (Path(dst) / "late.txt").write_text("mine\n")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(outputs, "replace", sneaky)
        assert main(["solve", str(scen), "--out", str(genuine), "--overwrite", "--quiet", "--max-iter", "2"]) == 0
    capsys.readouterr()
    left = [p for p in tmp_path.glob(".genuine.old-*/old/late.txt")]
    assert len(left) == 1 and left[0].read_text() == "mine\n"
    assert is_tpc_result(genuine)[0]
    reliability("[25.5] --overwrite of a folder with sub-folders / links / FIFOs named like tpc's files",
                "refused (exit 2), nothing deleted; only tpc's regular files are ever removed")


def test_messages_name_the_file_the_unit_and_the_thing(tmp_path, capsys):
    """Issue 27, item 4, on the command line: a misspelt field is one line naming the file with a
    suggestion; a unit slip is one warning line and the solve goes on; ``tpc check``'s columns
    say relative and metres; a result path that does not exist is not called a "result file"."""
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL.replace("slots = 41", "slot = 41"))
    assert main(["solve", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"scenario file '{scen}'" in err and "did you mean 'slots'?" in err, err
    scen.write_text(SMALL.replace("slots = 41", "slots = 9").replace("bandwidth_hz = 1.0e7", "bandwidth_hz = 10.0"))
    assert main(["solve", str(scen), "--out", str(tmp_path / "o"), "--quiet", "--set", "sca_max_iter=2",
                 "--set", "hover_candidates=1"]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert warned == [f"tpc: warning: scenario file '{scen}': scenario field 'bandwidth_hz' = 10.0 is below "
                      "1000 Hz: the field is in Hz (10 MHz is 1.0e7); solving as given"], warned
    assert main(["check", str(scen), str(tmp_path / "o")]) == 0
    table = capsys.readouterr().out.splitlines()
    assert "worst residual [relative]" in table[0]
    (clearance,) = [line for line in table if line.startswith("continuous_clearance")]
    assert "[m]" in clearance
    for missing in (tmp_path / "nope", tmp_path / "nope.npz"):
        assert main(["export", str(missing)]) == 2
        err = capsys.readouterr().err.strip()
        assert "result file" not in err and f"result '{missing}': does not exist (no such file or folder)" in err, err
    (tmp_path / "empty").mkdir()
    assert main(["export", str(tmp_path / "empty")]) == 2
    assert f"result folder '{tmp_path / 'empty'}': has no result.npz" in capsys.readouterr().err
