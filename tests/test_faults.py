"""Fault injection: every bad solver status at a chosen iteration ends in a correct result or a
clear error, never a silent wrong answer (issue 7); a run with a failed stage says so (issue 12,
class 1); output races, replacing what is not a tpc result, and file-system errors after the
compute (issue 12, classes 3 and 4).

Each test class is tallied by the ``reliability`` fixture into RELIABILITY.md.
"""

from __future__ import annotations

import json

import pytest

from tpc.conic import step_solver
from tests.helpers import tiny
from tpc.core.records import Outcome
from tpc.model.checker import check
from tpc.schemes.pipeline import solve
from tpc.model.settings import Settings

FAST = Settings(sca_max_iter=8, hover_max_iter=8)
BAD = [s for s, d in step_solver.STATUS_POLICY.items() if d != "accept"]


def scenario():
    return tiny(K=2, N=41, z=100.0, uav_start_m=[[0.0, 0.0, 100.0], [30.0, 0.0, 100.0]],
                bs_m=[[120.0, 20.0, 0.0], [-60.0, 90.0, 0.0]])


class Injector:
    """Replaces the solver's answer at the n-th subproblem (1-based) and, with ``every_attempt``,
    also at all its retries; otherwise the real solver runs."""

    def __init__(self, status: str, at_call: int, every_attempt: bool = False, corrupt: bool = False):
        self.status, self.at, self.every, self.corrupt = status, at_call, every_attempt, corrupt
        self.calls = 0
        self.injected = 0
        self.real = step_solver._run_attempt
        self.hit = False

    def __call__(self, job, attempt):
        if attempt == step_solver.SOLVE_ATTEMPTS[0]:
            self.calls += 1
            self.hit = self.calls == self.at
        if self.hit and (attempt == step_solver.SOLVE_ATTEMPTS[0] or self.every):
            self.injected += 1
            if self.corrupt:  # a real solve whose point is then damaged, reported as inaccurate
                res = self.real(job, attempt)
                res.x = res.x + 5.0
                res.status = "optimal_inaccurate"
                return res
            return step_solver.Attempt(self.status, detail="injected")
        return self.real(job, attempt)


@pytest.mark.parametrize("status", BAD)
def test_bad_status_is_retried_and_logged(monkeypatch, reliability, status):
    """A bad status on the first attempt of the 3rd subproblem is retried with the next attempt;
    the run succeeds, passes the checker, and the retry is logged in the stage history."""
    inj = Injector(status, at_call=3)
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
    sol = solve(scenario(), FAST, scheme="pipeline")
    assert inj.injected == 1
    assert check(sol.scenario, sol.q, sol.p).ok
    logged = [r for st in sol.stages.values() for lp in st.loops for rec in lp.history for r in rec.retries]
    assert logged and logged[0]["status"] == status and logged[0]["attempt"] == "clarabel"
    reliability(f"solver status '{status}' on one attempt", "retried, run checked feasible, retry logged")


@pytest.mark.parametrize("status", BAD)
def test_failure_on_every_attempt_keeps_the_last_feasible_iterate(monkeypatch, reliability, status):
    """Every attempt fails at the flight stage's 2nd subproblem: the stage stops with
    'solver_failed', keeps its last feasible iterate, and the assembled result still passes."""
    sc = scenario()
    clean = solve(sc, FAST, scheme="pipeline")
    calls_before_flight = sum(lp.iterations for name in ("hover", "fewest_slots") for lp in clean.stages[name].loops)
    inj = Injector(status, at_call=calls_before_flight + 2, every_attempt=True)
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
    sol = solve(sc, FAST, scheme="pipeline")
    flight = sol.stages["flight_sca"].loops[0]
    assert flight.outcome is Outcome.SOLVER_FAILED
    assert status in flight.reason and "iteration 2" in flight.reason
    assert flight.iterations == 2 and flight.history[-1].accepted is False
    assert len(flight.history[-1].retries) == len(step_solver.SOLVE_ATTEMPTS)
    assert check(sc, sol.q, sol.p).ok
    # the kept iterate is iteration 1's (the last accepted one), not the failed step's
    from tpc.algorithms.sca import block_objective
    from tpc.algorithms.slots import leg_block
    block = leg_block(sc, sol.hover.q_h, sol.m)
    assert block_objective(block, flight.q, flight.p) == pytest.approx(flight.history[1].true_objective, rel=1e-12)
    reliability(f"solver status '{status}' on every attempt", "stage stops 'solver_failed', last feasible iterate kept")


def test_inaccurate_point_that_breaks_a_constraint_is_rejected(monkeypatch, reliability):
    """'optimal_inaccurate' with a point that violates the constraints: the exact check rejects it
    and the stage keeps its previous iterate (outcome 'rejected_iterate')."""
    sc = scenario()
    clean = solve(sc, FAST, scheme="pipeline")
    calls_before_flight = sum(lp.iterations for name in ("hover", "fewest_slots") for lp in clean.stages[name].loops)
    inj = Injector("optimal_inaccurate", at_call=calls_before_flight + 1, corrupt=True)
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
    sol = solve(sc, FAST, scheme="pipeline")
    flight = sol.stages["flight_sca"].loops[0]
    assert flight.outcome is Outcome.REJECTED
    assert check(sc, sol.q, sol.p).ok
    reliability("'optimal_inaccurate' with a constraint-violating point", "rejected by the exact check, previous iterate kept")


# ---- issue 12, class 1: a degraded solve is never reported as a success ---------------------------------


class FailStage:
    """Every attempt of every rate step of one stage returns ``status``: 'hover' (one free slot)
    or 'flight' (more); FPP-SCA steps and the other stage run for real."""

    def __init__(self, status: str, stage: str):
        self.status, self.stage = status, stage
        self.real = step_solver._run_attempt
        self.injected = 0

    def __call__(self, job, attempt):
        if job.kind == "rate" and (job.block.M == 1) == (self.stage == "hover"):
            self.injected += 1
            return step_solver.Attempt(self.status, detail="injected")
        return self.real(job, attempt)


@pytest.mark.parametrize("stage, stage_key", [("hover", "hover"), ("flight", "flight_sca")])
@pytest.mark.parametrize("status", BAD)
def test_degraded_solve_says_so_in_summary_last_line_and_exit_code(monkeypatch, tmp_path, capsys, reliability,
                                                                   status, stage, stage_key):
    """Every attempt of a stage's convex steps fails: the run still returns a checked trajectory
    (the stage keeps its last feasible iterate), but summary.json says outcome "degraded" naming
    the stage, the last stdout line says DEGRADED also under --quiet, and the exit code is 5."""
    from tpc.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text(scenario().to_toml())
    inj = FailStage(status, stage)
    monkeypatch.setattr(step_solver, "_run_attempt", inj)
    code = main(["solve", str(scen), "--out", str(tmp_path / "out"), "--quiet", "--scheme", "pipeline",
                 "--max-iter", "8"])
    out = capsys.readouterr().out.strip().splitlines()
    assert inj.injected >= len(step_solver.SOLVE_ATTEMPTS)
    assert code == 5, out
    assert "outcome DEGRADED" in out[-1] and stage_key in out[-1]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["outcome"] == "degraded" and stage_key in summary["failed_stages"]
    assert any(f["outcome"] == "solver_failed" and status in f["reason"] for f in summary["failures"])
    monkeypatch.undo()
    assert main(["check", str(scen), str(tmp_path / "out" / "result.npz")]) == 0
    reliability(f"[12.1] solver status '{status}' on every attempt of the {stage} stage (CLI)",
                "result written and checked; summary outcome 'degraded' naming the stage; last line DEGRADED; exit 5")


def test_clean_solve_says_ok(tmp_path, capsys, reliability):
    from tpc.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text(scenario().to_toml())
    assert main(["solve", str(scen), "--out", str(tmp_path / "out"), "--quiet", "--scheme", "pipeline"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.endswith("outcome ok")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["outcome"] == "ok" and summary["failed_stages"] == [] and summary["failures"] == []
    reliability("[12.1] a clean solve", "summary outcome 'ok', last line 'outcome ok', exit 0")


def test_rejected_iterate_makes_the_library_solution_degraded(monkeypatch, reliability):
    """'optimal_inaccurate' with a constraint-violating point: the stage's outcome is
    'rejected_iterate' and Solution.outcome is degraded (not only the CLI knows)."""
    sc = scenario()
    clean = solve(sc, FAST, scheme="pipeline")
    assert clean.outcome.outcome == "ok"
    calls_before_flight = sum(lp.iterations for name in ("hover", "fewest_slots") for lp in clean.stages[name].loops)
    monkeypatch.setattr(step_solver, "_run_attempt", Injector("optimal_inaccurate", at_call=calls_before_flight + 1,
                                                         corrupt=True))
    sol = solve(sc, FAST, scheme="pipeline")
    assert sol.outcome.outcome == "degraded" and sol.outcome.failed_stages == ["flight_sca"]
    assert sol.outcome.failures[0]["outcome"] == "rejected_iterate"
    reliability("[12.1] a solver point that breaks a constraint (library)", "Solution.outcome 'degraded', stage named")


# ---- issue 12, classes 3 and 4: output races, data loss, file-system errors after the compute -----------


@pytest.fixture
def small_scenario_file(tmp_path):
    from tests.helpers import small_toml

    path = tmp_path / "s.toml"
    path.write_text(small_toml("out-test", slots=21))
    return path


@pytest.fixture
def no_solve(monkeypatch):
    """Fails the test if a solve starts: output problems must be found before any compute."""
    import tpc.schemes.pipeline

    def refuse(*args, **kwargs):
        raise AssertionError("a solve started although the output cannot be written")

    monkeypatch.setattr(tpc.schemes.pipeline, "solve", refuse)


def _solve_cli(scen, out, *more):
    from tpc.cli import main

    return main(["solve", str(scen), "--out", str(out), "--quiet", "--scheme", "pipeline", "--max-iter", "3", *more])


def _tree(path):
    """{relative path: link target, bytes, or None (folder)} of everything under path."""
    import os

    out = {}
    for p in sorted(path.rglob("*")):
        rel = str(p.relative_to(path))
        out[rel] = ("->" + os.readlink(p)) if p.is_symlink() else None if p.is_dir() else p.read_bytes()
    return out


def _not_a_result(kind, tmp_path):
    """A path that is not a tpc result folder; returns (path, what must survive)."""
    p = tmp_path / "target"
    if kind == "file":
        p.write_text("my notes")
    elif kind == "user folder":
        p.mkdir()
        (p / "thesis.tex").write_text("chapter 1")
        (p / "data").mkdir()
        (p / "data" / "x.csv").write_text("1,2")
    elif kind == "summary without schema_version":
        p.mkdir()
        (p / "summary.json").write_text('{"mine": true}')
    elif kind == "tpc result plus a user file":
        p.mkdir()
        (p / "summary.json").write_text('{"schema_version": 1}')
        (p / "result.npz").write_bytes(b"")
        (p / "notes.txt").write_text("keep me")
    elif kind == "symlink to a folder":
        real = tmp_path / "real"
        real.mkdir()
        (real / "keep.txt").write_text("keep")
        p.symlink_to(real)
    elif kind == "dangling symlink":
        p.symlink_to(tmp_path / "nowhere")
    return p


NOT_RESULTS = ["file", "user folder", "summary without schema_version", "tpc result plus a user file",
               "symlink to a folder", "dangling symlink"]


@pytest.mark.parametrize("kind", NOT_RESULTS)
@pytest.mark.parametrize("overwrite", [False, True])
def test_overwrite_replaces_only_a_tpc_result_folder(tmp_path, small_scenario_file, capsys, no_solve, reliability,
                                                     kind, overwrite):
    """--out at something that is not a tpc result folder: refused before solving (exit 2, one
    line), with or without --overwrite, and nothing of it is touched."""
    target = _not_a_result(kind, tmp_path)
    before = _tree(tmp_path)
    code = _solve_cli(small_scenario_file, target, *(["--overwrite"] if overwrite else []))
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert _tree(tmp_path) == before
    reliability("[12.3] --out at a file, user folder, foreign summary, symlink (with/without --overwrite)",
                "refused before solving (exit 2, one line); nothing touched")


def test_overwrite_replaces_a_tpc_result_folder(tmp_path, small_scenario_file, reliability):
    out = tmp_path / "r"
    assert _solve_cli(small_scenario_file, out) == 0
    first = json.loads((out / "summary.json").read_text())["wall_time_s"]
    assert _solve_cli(small_scenario_file, out) == 2  # exists
    assert _solve_cli(small_scenario_file, out, "--overwrite") == 0
    assert json.loads((out / "summary.json").read_text())["wall_time_s"] != first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r", "s.toml"]  # no lock, no temporary left
    reliability("[12.3] --overwrite on a tpc result folder", "replaced atomically; no lock or temporary left")


@pytest.mark.parametrize("where", ["inside", "is the folder", "deep inside"])
def test_recording_inside_the_output_folder_is_refused(tmp_path, small_scenario_file, capsys, no_solve,
                                                       reliability, where):
    out = tmp_path / "r5"
    rec = {"inside": out / "x.rrd", "is the folder": out, "deep inside": out / "a" / "b.rrd"}[where]
    code = _solve_cli(small_scenario_file, out, "--record", str(rec), "--overwrite")
    err = capsys.readouterr().err.strip()
    assert code == 2 and "inside the output folder" in err and len(err.splitlines()) == 1
    assert not out.exists()
    reliability("[12.3] --record inside the --out folder", "refused before solving (exit 2)")


@pytest.mark.parametrize("content", [b"not a recording", b"\x00\x01binary"])
def test_existing_non_recording_is_not_overwritten(tmp_path, small_scenario_file, capsys, no_solve,
                                                   reliability, content):
    rec = tmp_path / "run.rrd"
    rec.write_bytes(content)
    assert _solve_cli(small_scenario_file, tmp_path / "r", "--record", str(rec), "--overwrite") == 2
    assert rec.read_bytes() == content and "not a Rerun recording" in capsys.readouterr().err
    reliability("[12.3] --record --overwrite at a file that is not a recording", "refused (exit 2), file untouched")


def test_a_second_concurrent_claim_is_refused(tmp_path, reliability):
    from tpc.core.errors import OutputExistsError
    from tpc.io.outputs import OutputClaim

    with OutputClaim(tmp_path / "r", overwrite=True):
        for overwrite in (False, True):
            with pytest.raises(OutputExistsError, match="another tpc run is writing it"):
                OutputClaim(tmp_path / "r", overwrite=overwrite)
            reliability("[12.3] a second run claims the same --out while the first runs",
                        "refused at once (exit 2), before solving")
    with OutputClaim(tmp_path / "r"):  # released: free again
        pass


@pytest.mark.parametrize("overwrite", [False, True])
def test_two_concurrent_solves_never_both_succeed_silently(tmp_path, small_scenario_file, reliability, overwrite):
    """Two `tpc solve --out r` started together: without --overwrite exactly one writes r and the
    other exits 2; with --overwrite either one is refused or they ran one after the other (the
    later then replaced the earlier on purpose). Never a silent replacement."""
    import subprocess
    import sys

    from tests.helpers import REPO_ROOT

    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "tpc.cli", "solve", str(small_scenario_file), "--out", str(out), "--quiet",
           "--scheme", "pipeline"] + (["--overwrite"] if overwrite else [])
    procs = [subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    if overwrite:
        assert codes in ([0, 0], [0, 2]), results
    else:
        assert codes == [0, 2], results
    loser = [r for r in results if r[0] == 2]
    for _, _, err in loser:
        assert ("another tpc run is writing it" in err or "exists" in err) and len(err.strip().splitlines()) == 1
    assert json.loads((out / "summary.json").read_text())["outcome"] == "ok"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r", "s.toml"]
    reliability("[12.3] two tpc solve --out r at once", f"one wins, the other exits 2 ({'with' if overwrite else 'without'} --overwrite)")


def test_stale_partials_of_dead_runs_are_cleaned(tmp_path, small_scenario_file, reliability):
    """A SIGKILLed run leaves `.NAME.partial-PID-*`: the next run on NAME removes those whose PID
    is dead (and legacy ones without a PID older than itself), and never one holding foreign files
    or belonging to a live process."""
    import os
    import subprocess

    dead = subprocess.Popen(["true"])
    dead.wait()
    def partial(name, files=("result.npz", "summary.json")):
        d = tmp_path / name
        d.mkdir()
        for f in files:
            (d / f).write_text("x")
        return d

    stale = [partial(f".r.partial-{dead.pid}-abcd1234"), partial(f".r.old-{dead.pid}-zz"),
             partial(".r.partial-legacy_x")]
    os.utime(stale[2], (1e9, 1e9))  # a legacy name without a PID, from 2001
    kept = [partial(f".r.partial-{dead.pid}-foreign", ("result.npz", "thesis.tex")),
            partial(f".r.partial-{os.getpid()}-live"), partial(f".other.partial-{dead.pid}-x")]
    assert _solve_cli(small_scenario_file, tmp_path / "r") == 0
    assert not any(d.exists() for d in stale)
    assert all(d.exists() for d in kept)
    reliability("[12.3] stale .NAME.partial-* of a killed run", "removed by the next run on NAME; foreign or live ones kept")


def test_sigkill_mid_run_leaves_nothing_the_next_run_does_not_clean(tmp_path, small_scenario_file, reliability):
    """SIGKILL at random points of a solve (before, during and after writing): afterwards the
    next run on the same --out succeeds and leaves only the result folder."""
    import signal
    import subprocess
    import sys
    import time

    from tests.helpers import REPO_ROOT

    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "tpc.cli", "solve", str(small_scenario_file), "--out", str(out), "--quiet",
           "--scheme", "pipeline", "--overwrite"]
    for delay in (0.5, 1.5, 2.5, 4.0):
        proc = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        reliability("[12.3] SIGKILL at 0.5-4 s into a solve", "next run on the same --out cleans up and succeeds")
    assert _solve_cli(small_scenario_file, out, "--overwrite") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r", "s.toml"]


def _bad_output(kind, tmp_path):
    if kind == "under a file":
        (tmp_path / "afile").write_text("x")
        return tmp_path / "afile" / "sub"
    if kind == "deep under a file":
        (tmp_path / "afile").write_text("x")
        return tmp_path / "afile" / "a" / "b"
    if kind == "300-character name":
        return tmp_path / ("n" * 300)
    if kind == "name leaving no room for the temporary":
        return tmp_path / ("n" * 240)
    if kind == "root":
        return Path("/")
    if kind == "dot":
        return Path(".")
    if kind == "read-only parent":
        import os

        if os.geteuid() == 0:  # root writes anywhere a permission bit allows; sysfs refuses even root
            return Path("/sys/tpc-out-test")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        return ro / "out"
    raise AssertionError(kind)


from pathlib import Path  # noqa: E402

BAD_OUTPUTS = ["under a file", "deep under a file", "300-character name", "name leaving no room for the temporary",
               "root", "dot", "read-only parent"]


@pytest.mark.parametrize("kind", BAD_OUTPUTS)
def test_unwritable_output_is_refused_before_solving(tmp_path, small_scenario_file, capsys, no_solve,
                                                     reliability, kind):
    """Output locations that cannot be written: one line, exit 2, and no compute spent (the
    solve is never called)."""
    target = _bad_output(kind, tmp_path)
    code = _solve_cli(small_scenario_file, target)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    reliability("[12.4] --out under a file, read-only, 300-char name, '/', '.'", "refused before solving (exit 2, one line)")


@pytest.mark.parametrize("kind", ["under a file", "300-character name", "read-only parent"])
def test_unwritable_recording_is_refused_before_solving(tmp_path, small_scenario_file, capsys, no_solve,
                                                        reliability, kind):
    target = _bad_output(kind, tmp_path).with_suffix(".rrd") if kind != "300-character name" else tmp_path / ("n" * 300)
    code = _solve_cli(small_scenario_file, tmp_path / "r", "--record", str(target))
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "recording" in err, err
    assert not (tmp_path / "r").exists()
    reliability("[12.4] --record under a file, read-only, 300-char name", "refused before solving (exit 2, one line)")


def _descendants(pid: int) -> list[int]:
    import os

    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [1.5, 3.0, 6.0])
def test_sweep_workers_and_tasks_die_with_a_sigkilled_driver(tmp_path, reliability, delay_s):
    """SIGKILL of `tpc sweep` while its LocalCluster starts or runs hanging tasks: every worker
    and task process is gone soon after (PR_SET_PDEATHSIG in the workers via tpc.sweep.preload,
    and in each task process, which also checks that its worker is still its parent). The hanging
tasks are tests/sweep_faults.py's ``_test-hang``."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from tests import sweep_faults
    from tests.helpers import REPO_ROOT, SEED_K4
    from tpc import sweep as sw

    (tmp_path / "base.toml").write_text(SEED_K4.read_text())
    (tmp_path / "w.toml").write_text('[sweep]\nname = "orphans"\nbase = "base.toml"\n'
                                     'schemes = ["_test-hang"]\ndraws = 1\ntimeout_s = 600\n'
                                     '[grid]\np_max_w = [1.0, 2.0, 3.0, 4.0]\n')
    env = {**os.environ, sw.SCHEME_MODULES_ENV: sweep_faults.MODULE}
    proc = subprocess.Popen([sys.executable, "-m", "tpc.sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o"),
                             "--workers", "4"], cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:
        if "to run" in line:
            break
    time.sleep(delay_s)
    seen = _descendants(proc.pid)
    proc.kill()
    proc.wait()
    proc.stdout.close()
    deadline = time.monotonic() + 60  # a safety net, not a timing assertion
    while time.monotonic() < deadline and any(_alive(p) for p in seen):
        time.sleep(0.2)
    left = [p for p in seen if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, left
    reliability("[12.6] SIGKILL of a sweep driver while its workers start or run", "no worker or task process outlives it")
