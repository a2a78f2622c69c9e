"""The ``tpc`` command line as a whole (tpc.cli: the parser, main, the signal handlers): help, version,
imports at start-up, the exit-code table. Each command's own tests are in tests/test_cli_<command>.py."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import CLI_SMALL_TOML as SMALL
from tests.helpers import REPO_ROOT, tpc
from tpc.cli import main


def test_help_shows_examples():
    out = subprocess.run([sys.executable, "-m", "tpc.cli", "--help"], capture_output=True, text=True, cwd=REPO_ROOT)
    assert out.returncode == 0
    assert "tpc solve replication/scenarios/seed-k4.toml" in out.stdout and "exit codes" in out.stdout


# ---- issue 13: the conventions a user expects, each run as a user runs it ---------------------------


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
        from tests.helpers import FailStage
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
