"""Signals and processes (issue 25, items 9-12): ``tpc solve`` under SIGTERM/SIGINT, delivered to
the process or to its whole process group (as ``timeout`` does) at random moments, never hangs,
always exits with the documented 130, prints no worker traceback and leaves no process and no
semaphore behind; after SIGKILL its workers die with it; a successful run with local workers
prints no worker traceback; a SIGTERM right after start is a 130 too.

Every child runs in a new session (``start_new_session``), so that every process it starts (local
workers, a fork server, the resource tracker) is found by its session id even after the child is
gone, with SIGINT and SIGTERM at their default dispositions and unblocked (a CI runner may start
jobs with SIGINT ignored). Waits are bounded safety nets, never timing assertions.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import REPO_ROOT, small_toml, write_sweep

#: a bounded wait for a child that should end (a hang fails the test instead of blocking it)
HANG_S = 120.0
#: a bounded wait for the processes of a dead child's session to go
GONE_S = 30.0

K3 = dict(slots=121, uav_start_m="[[0, 0, 100], [30, 0, 100], [60, 0, 100]]",
          bs_m="[[100, 0, 0], [-40, 80, 0], [50, -90, 0]]")
#: the same UAVs with their base stations far away: long flights, so that with LONG each hover
#: candidate keeps its worker busy for seconds (a target for SIGKILL)
FAR = dict(slots=401, uav_start_m=K3["uav_start_m"], bs_m="[[600, 0, 0], [-400, 500, 0], [300, -700, 0]]")

#: runs that start local workers: the joint scheme's hover candidates (fork), the README's
#: large-swarm settings (one candidate, the parallel flight mode's TaskRunner, fork), and the
#: candidates while a recording is open in a process that has Rerun loaded (fork server, resource
#: tracker, named semaphores in /dev/shm; `tpc solve --record` alone imports Rerun only when the
#: recording is written, so its workers fork: PRELOAD). WORKERS: how many processes besides the
#: solve itself its session has once the workers run.
VARIANTS = {
    "candidates": ("k3", ["--quiet", "--set", "candidate_workers=4"]),
    "large-swarm": ("k3", ["--quiet", "--set", "flight_mode=parallel", "--set", "hover_candidates=1",
                           "--set", "parallel_workers=2"]),
    "recording": ("k3", ["--set", "candidate_workers=4", "--record", "{tmp}/run.rrd"]),
    # max-min on one horizon: the TDMA start's branch in a worker from the start, beside the
    # scheme's solve and its candidate workers (tpc.schemes.objective_stage.solve_objective_beside)
    "max-min-beside": ("k3", ["--objective", "max-min", "--set", "objective_whole_max_slots=0",
                              "--set", "candidate_workers=4"]),
}
WORKERS = {"candidates": 3, "large-swarm": 2, "recording": 4, "max-min-beside": 1}
#: variants whose command line runs in a process that imported these modules first (as a script
#: that imported Rerun and then calls tpc would)
PRELOAD = {"recording": "rerun"}
#: settings that keep the candidates' flight SCA going longer (with FAR, seconds of CPU each)
LONG = ["--set", "sca_tol=1e-15", "--set", "sca_max_iter=10000", "--set", "detour_rounds=64"]


@pytest.fixture(scope="module")
def scenarios(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("signal-scenarios")
    out = {"k3": folder / "k3.toml", "far": folder / "far.toml"}
    out["k3"].write_text(small_toml(**K3))
    out["far"].write_text(small_toml(**FAR))
    return out


def _command(scenarios, variant: str, tmp: Path, *more: str, scenario: str | None = None) -> list[str]:
    name, extra = VARIANTS[variant]
    entry = (["-c", f"import {PRELOAD[variant]}, runpy; runpy.run_module('tpc.cli', run_name='__main__', alter_sys=True)"]
             if variant in PRELOAD else ["-m", "tpc.cli"])
    return [sys.executable, *entry, "solve", str(scenarios[scenario or name]), "--out", str(tmp / "out"),
            *[a.format(tmp=tmp) for a in extra], *more]


def _default_signals() -> None:  # in the child, before exec
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM))


def _start(cmd: list[str], tmp: Path) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=REPO_ROOT, stdin=subprocess.DEVNULL, stdout=open(tmp / "stdout", "w"),
                            stderr=open(tmp / "stderr", "w"), start_new_session=True, preexec_fn=_default_signals,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def _stat(pid: int) -> list[str] | None:
    """Fields of /proc/PID/stat after the command name (state, ppid, pgrp, session, ...)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _session(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            st = _stat(int(d))
            if st is not None and st[0] != "Z" and st[3] == str(sid):
                out.append(int(d))
    return out


def _cpu_s(pid: int) -> float:
    st = _stat(pid)
    return 0.0 if st is None else (int(st[11]) + int(st[12])) / os.sysconf("SC_CLK_TCK")


#: CPU seconds an orphan may use after its solve died before it counts as computing on
ORPHAN_CPU_S = 0.25


def _leftovers(sid: int) -> list[int]:
    """The processes of session ``sid`` still alive after a bounded wait (then killed), or that
    computed on (ORPHAN_CPU_S of CPU time) meanwhile: the solve is gone, so its workers' work is
    lost (issue 25, item 11: they computed on for the length of their task, then exited)."""
    deadline = time.monotonic() + GONE_S
    start = {p: _cpu_s(p) for p in _session(sid)}
    while (left := _session(sid)) and time.monotonic() < deadline:
        busy = [p for p in left if _cpu_s(p) - start.get(p, 0.0) > ORPHAN_CPU_S]
        if busy:
            print("computing on:", {p: _cpu_s(p) - start.get(p, 0.0) for p in busy})
            left = busy
            break
        time.sleep(0.1)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return left


def _semaphores(sid: int) -> set[str]:
    """The POSIX semaphores (/dev/shm/sem.*) that processes of session ``sid`` have open (other
    programs on the machine may have theirs)."""
    names = set()
    for pid in _session(sid):
        try:
            with open(f"/proc/{pid}/maps") as fh:
                names |= {line.rsplit("/", 1)[1].strip() for line in fh if "/dev/shm/sem." in line}
        except OSError:
            pass
    return names


def _left_in_shm(names: set[str]) -> set[str]:
    """Which of ``names`` are still in /dev/shm after a bounded wait."""
    deadline = time.monotonic() + GONE_S
    while (left := {n for n in names if os.path.exists(f"/dev/shm/{n}")}) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


def _watch(proc: subprocess.Popen, seconds: float) -> set[str]:
    """Wait ``seconds`` while collecting the semaphores the child's session has open."""
    names = set()
    end = time.monotonic() + seconds
    while True:
        names |= _semaphores(proc.pid)
        if time.monotonic() >= end:
            return names
        time.sleep(min(0.05, max(0.0, end - time.monotonic())))


def _finish(proc: subprocess.Popen) -> int:
    """The child's exit code; a child that does not end within HANG_S is killed and fails the test."""
    try:
        return proc.wait(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        pytest.fail(f"hung: no exit within {HANG_S:g} s after the signal")


def _sigcgt(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("SigCgt:"):
                    return int(line.split()[1], 16)
    except OSError:
        pass
    return 0


def _catches_sigterm(pid: int) -> bool:
    return bool(_sigcgt(pid) & (1 << (signal.SIGTERM - 1)))


def _wait_for_handler(proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + HANG_S
    while not _catches_sigterm(proc.pid):
        assert proc.poll() is None, "the child exited before installing its SIGTERM handler"
        assert time.monotonic() < deadline, "no SIGTERM handler within the safety net"
        time.sleep(0.002)


def _wait_for_workers(proc: subprocess.Popen, n: int, stderr: Path) -> None:
    """Until the child's session has ``n`` processes besides the child."""
    deadline = time.monotonic() + HANG_S
    while len(_session(proc.pid)) < 1 + n:
        assert proc.poll() is None, stderr.read_text()
        assert time.monotonic() < deadline, "the workers never started"
        time.sleep(0.005)


def _wait_for_computing(proc: subprocess.Popen, stderr: Path) -> None:
    """Until the child's workers have used some CPU time: they solve their tasks."""
    deadline = time.monotonic() + HANG_S
    while sum(_cpu_s(p) for p in _workers(proc.pid)) < 2 * ORPHAN_CPU_S:
        assert proc.poll() is None and time.monotonic() < deadline, stderr.read_text()
        time.sleep(0.02)


def _completed(tmp: Path) -> bool:
    """The run printed its last line (it wrote its result and is about to exit)."""
    return "wrote" in (tmp / "stdout").read_text()


def _run_to_end(cmd, tmp: Path) -> float:
    t0 = time.monotonic()
    proc = _start(cmd, tmp)
    assert _finish(proc) == 0, (tmp / "stderr").read_text()
    return time.monotonic() - t0


def _interrupt_trial(cmd: list[str], tmp: Path, sig: int, group: bool, delay_s: float, reliability,
                     workers: int = 0) -> None:
    """One run, signalled ``delay_s`` after its SIGTERM handler is installed (``workers`` > 0:
    after that many worker processes run): exit 130 with one
    "interrupted" line and no traceback and no result folder (or, if the run had already printed
    its result before the signal came, its normal end), no process of its session left, no semaphore left."""
    proc = _start(cmd, tmp)
    _wait_for_handler(proc)
    if workers:
        _wait_for_workers(proc, workers, tmp / "stderr")
    semaphores = _watch(proc, delay_s)
    sent_at = time.time()
    try:
        (os.killpg if group else os.kill)(proc.pid, sig)
    except ProcessLookupError:
        pass
    code = _finish(proc)
    summary = tmp / "out" / "summary.json"  # written last: the run had finished before the signal
    done_before = summary.exists() and summary.stat().st_mtime <= sent_at and _completed(tmp)
    left = _leftovers(proc.pid)
    err = (tmp / "stderr").read_text()
    where = (f"{signal.Signals(sig).name} to the {'group' if group else 'process'} {delay_s:.2f} s after "
             + (f"{workers} workers started" if workers else "the handler was installed"))
    assert code == 130 or (done_before and code in (0, -sig)), f"{where}: exit {code}\n{err}"
    assert "Traceback" not in err and "Process " not in err, f"{where}:\n{err}"
    if code == 130:
        assert "tpc: interrupted" in err.splitlines()[-1], f"{where}:\n{err}"
        out = tmp / "out"  # nothing, or (a signal after the result was in place) the whole result
        assert not out.exists() or sorted(p.name for p in out.iterdir()) == ["result.npz", "summary.json"], where
        assert not [p.name for p in tmp.iterdir() if p.name.startswith(".out")], where
    assert not left, f"{where}: processes left: {left}"
    assert not _left_in_shm(semaphores), where
    reliability("[25.9] SIGTERM/SIGINT to a solve or its process group at a random moment",
                "exit 130, no hang, no process or semaphore left" if code == 130 else "finished before the signal")


def _trials(n: int, seed: int) -> list[tuple[str, int, bool, float, bool]]:
    """(variant, signal, to the group, moment, counted from the workers' start) for n trials."""
    rnd = random.Random(seed)
    variants = list(VARIANTS)
    return [(variants[i % len(variants)], rnd.choice((signal.SIGTERM, signal.SIGINT)), rnd.random() < 0.5,
             rnd.random(), i % 2 == 1) for i in range(n)]


def _signal_trials(scenarios, tmp_path, reliability, trials) -> None:
    """Each trial's moment: from the workers' start, a fraction of a second; else a fraction of up
    to 0.7 of a whole run of the variant (timed once here, nothing asserted about it)."""
    lengths: dict[str, float] = {}
    for i, (variant, sig, group, frac, at_workers) in enumerate(trials):
        tmp = tmp_path / f"t{i}"
        tmp.mkdir()
        cmd = _command(scenarios, variant, tmp)
        if at_workers:
            _interrupt_trial(cmd, tmp, sig, group, 0.5 * frac, reliability, workers=WORKERS[variant])
            continue
        if variant not in lengths:
            ref = tmp_path / f"ref-{variant}"
            ref.mkdir()
            lengths[variant] = _run_to_end(_command(scenarios, variant, ref), ref)
        _interrupt_trial(cmd, tmp, sig, group, 0.7 * frac * lengths[variant], reliability)


def test_sigterm_to_the_group_while_workers_run(scenarios, tmp_path, reliability):
    """SIGTERM to the whole process group (as `timeout` sends it) while the local workers run,
    for each kind of local worker: exit 130, no hang, nothing left (issue 25, item 9: one idle
    candidate worker died holding multiprocessing.Pool's task-queue lock, and the pool's
    terminate waited for that lock forever)."""
    rnd = random.Random(9)
    _signal_trials(scenarios, tmp_path, reliability,
                   [(v, signal.SIGTERM, True, rnd.random(), True) for v in VARIANTS])


@pytest.mark.slow
def test_signals_at_random_moments_never_hang_and_exit_130(scenarios, tmp_path, reliability):
    """SIGTERM or SIGINT, to the process or to its group, at random moments of a run with local
    workers (seeded, so a failure can be rerun)."""
    _signal_trials(scenarios, tmp_path, reliability, _trials(12, seed=25))


def _workers(pid: int) -> list[int]:
    """The worker processes of solve ``pid``: the leaves of its session's process tree but the
    resource tracker (a fork server's workers are its children)."""
    procs = {p: (_stat(p) or ["", ""])[1] for p in _session(pid)}
    out = []
    for p in procs:
        try:
            command = open(f"/proc/{p}/cmdline").read()
        except OSError:
            continue
        if p != pid and str(p) not in procs.values() and "resource_tracker" not in command:
            out.append(p)
    return out


@pytest.mark.parametrize("variant, sig, computing, code, says", [
    ("candidates", signal.SIGKILL, True, 4, "was killed by signal SIGKILL"),
    ("candidates", signal.SIGKILL, False, 4, "was killed by signal SIGKILL"),
    ("recording", signal.SIGKILL, False, 4, "was killed by signal SIGKILL"),
    ("candidates", signal.SIGTERM, True, 130, "interrupted")])
def test_a_worker_killed_mid_task_ends_the_run(scenarios, tmp_path, reliability, variant, sig, computing, code,
                                               says):
    """One hover-candidate worker killed while it solves or just after it started (the
    out-of-memory killer; a SIGTERM to that worker alone): the run ends at once with one line and the documented exit code (4: a
    solver stage failed, nothing written; 130 for SIGTERM), the other workers are killed, nothing
    is left (issue 25, item 9: multiprocessing.Pool started a replacement worker and waited for
    the lost task forever)."""
    proc = _start(_command(scenarios, variant, tmp_path, *LONG, scenario="far"), tmp_path)
    _wait_for_workers(proc, WORKERS[variant], tmp_path / "stderr")
    if computing:
        _wait_for_computing(proc, tmp_path / "stderr")
    target = _workers(proc.pid)[0]
    command = open(f"/proc/{target}/cmdline").read().replace("\0", " ")
    os.kill(target, sig)
    got = _finish(proc)
    err = (tmp_path / "stderr").read_text()
    last = err.strip().splitlines()[-1]
    assert got == code and says in last and "Traceback" not in err, (got, command, err[-3000:])
    assert not (tmp_path / "out").exists()
    assert not _leftovers(proc.pid)
    reliability("[25.9] a hover-candidate worker killed mid-task", f"exit {code}, one line, nothing left")


@pytest.mark.parametrize("variant", ["candidates", "recording"])
def test_workers_die_with_a_sigkilled_solve(scenarios, tmp_path, reliability, variant):
    """SIGKILL of `tpc solve` while its hover-candidate workers run (settings that keep them busy
    for minutes): every process it started
    (workers; with a recording also the fork server and the resource tracker) is gone soon after,
    and no semaphore is left in /dev/shm (issue 25, item 11)."""
    proc = _start(_command(scenarios, variant, tmp_path, *LONG, scenario="far"), tmp_path)
    _wait_for_workers(proc, WORKERS[variant], tmp_path / "stderr")
    _wait_for_computing(proc, tmp_path / "stderr")
    seen, semaphores = _session(proc.pid), _watch(proc, 0.0)
    # the workers talk over pipes only: no named semaphore to leave behind (the ProcessPoolExecutor
    # the pool used before had them, with a fork server); none may be left either way
    assert not semaphores, semaphores
    proc.kill()
    proc.wait()
    left = _leftovers(proc.pid)
    assert not left, f"of {seen}, still alive: {left}"
    assert not _left_in_shm(semaphores)
    reliability("[25.11] SIGKILL of a solve while its local workers run", "every worker gone, no semaphore left")


def test_a_run_with_local_workers_prints_no_worker_traceback(scenarios, tmp_path, reliability):
    """With parallel_workers = 2 (the README's large-swarm setting) a successful run shuts its
    workers down without a traceback (issue 25, item 10: the workers inherited the CLI's SIGTERM
    handler and got SIGTERM at shutdown)."""
    for i in range(2):  # the old tracebacks depended on where a worker was when SIGTERM came
        tmp = tmp_path / f"t{i}"
        tmp.mkdir()
        _run_to_end(_command(scenarios, "large-swarm", tmp), tmp)
        err = (tmp / "stderr").read_text()
        assert "Traceback" not in err and "Process " not in err and "_Terminated" not in err, err
    reliability("[25.10] a solve with parallel_workers = 2", "no worker traceback")


def _numpy_loaded(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/maps") as fh:
            return "_multiarray_umath" in fh.read()
    except OSError:
        return True


def test_sigterm_right_after_start_exits_130(scenarios, tmp_path, reliability):
    """The SIGTERM handler is installed before the heavy imports (NumPy; the command line's
    parser imports the sweep's): a SIGTERM sent the moment it is installed ends the run with 130
    and one line, not 143 (issue 25, item 12). A poll may see the handler late, after NumPy
    loaded; the test needs one trial of a few that sees it before."""
    early = 0
    for i in range(6):
        tmp = tmp_path / f"t{i}"
        tmp.mkdir()
        proc = _start(_command(scenarios, "candidates", tmp), tmp)
        _wait_for_handler(proc)
        before_numpy = not _numpy_loaded(proc.pid)
        proc.send_signal(signal.SIGTERM)
        code = _finish(proc)
        err = (tmp / "stderr").read_text()
        assert code == 130 and "Traceback" not in err and err.strip().startswith("tpc: interrupted"), (code, err)
        assert not _leftovers(proc.pid)
        early += before_numpy
        reliability("[25.12] SIGTERM the moment the handler is installed", "exit 130, one line")
        if early >= 2:
            break
    assert early, "the SIGTERM handler was installed only after NumPy was imported"


#: the two ways to run a sweep file: `tpc sweep` and `make sweep`'s module (which lacked a SIGTERM
#: handler: it died by the signal's default action, 143 and no line)
SWEEP_ENTRIES = {"tpc-sweep": ["-m", "tpc.cli", "sweep", "{sweep}", "--out", "{out}"],
                 "make-sweep": ["-m", "replication.run_sweep", "--sweep", "{sweep}", "--out", "{out}", "--no-figures"]}


@pytest.mark.parametrize("entry", sorted(SWEEP_ENTRIES))
def test_sigterm_to_a_running_sweep_exits_130_and_keeps_its_finished_rows(tmp_path, entry):
    """A SIGTERM to a sweep once its first row is in: 130 and its one line, nothing else on stderr
    (dask's own logs of the cancelled tasks and closed connections are silenced as the embedded
    cluster shuts down), no process of its session left (the cluster's workers), and every row
    it reported is in the table."""
    from tpc.sweep import read_table

    sweep = write_sweep(tmp_path, schemes=("joint",), draws=60, grid=None)
    out = tmp_path / "out"
    args = [a.format(sweep=sweep, out=out) for a in SWEEP_ENTRIES[entry]]
    proc = _start([sys.executable, *args], tmp_path)
    deadline = time.monotonic() + HANG_S
    while "[1/60]" not in (tmp_path / "stdout").read_text():
        assert proc.poll() is None and time.monotonic() < deadline, (tmp_path / "stderr").read_text()
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    code = _finish(proc)
    err, printed = (tmp_path / "stderr").read_text(), (tmp_path / "stdout").read_text()
    assert code == 130, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted; finished rows are kept" in lines[0], err
    assert "/60] ok" in printed and "60/60]" not in printed  # stopped mid-run
    assert not _leftovers(proc.pid)
    assert len(read_table(out)) >= printed.count("/60] ok")


# ---- tpc.run.pool.LocalPool in this process ------------------------------------------------------


def _worker_state(_task) -> tuple:
    from tpc.run.pool import TaskRunner

    with TaskRunner(2) as nested:
        where = nested.where
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    return (os.getpid(), signal.getsignal(signal.SIGINT) is signal.SIG_IGN,
            signal.getsignal(signal.SIGTERM) is signal.SIG_DFL,
            bool({signal.SIGINT, signal.SIGTERM} & set(blocked)), where)


def test_local_workers_leave_ctrl_c_to_the_parent_and_start_no_workers():
    """A local worker ignores SIGINT, has SIGTERM at its default, neither blocked (whatever the
    handlers of the process that started it, here pytest's), and runs a TaskRunner's tasks
    serially (it may not start processes of its own)."""
    from tpc.run.pool import LocalPool

    with LocalPool(2) as pool:
        states = pool.map(_worker_state, [0, 1, 2])
    assert {s[1:] for s in states} == {(True, True, False, "serial")}
    assert os.getpid() not in {s[0] for s in states}


@pytest.mark.parametrize("sig, error", [(signal.SIGKILL, "WorkerLost"), (signal.SIGTERM, "WorkersInterrupted")])
def test_a_worker_that_died_between_maps_is_reported_not_waited_for(sig, error):
    """A TaskRunner's pool is reused across maps: a worker killed between two of them makes the
    next map raise (WorkerLost, a SolverError: exit 4; WorkersInterrupted, a KeyboardInterrupt:
    exit 130), with the other workers killed; never a wait for a lost task."""
    from tpc.run import pool
    from tpc.core.errors import SolverError

    runner = pool.TaskRunner(2)
    try:
        pids = {s[0] for s in runner.map(_worker_state, [0, 1])}
        os.kill(next(iter(pids)), sig)
        with pytest.raises((SolverError, KeyboardInterrupt)) as info:
            for _ in range(50):  # the pool notices the death within a map or two
                runner.map(_worker_state, [0, 1])
                time.sleep(0.1)
        assert type(info.value).__name__ == error
        assert isinstance(info.value, SolverError) == (error == "WorkerLost")
    finally:
        runner.close()
    assert not [p for p in pids if _stat(p) is not None and _stat(p)[0] != "Z"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_inside_an_import_is_raised_after_it_not_swallowed(tmp_path, monkeypatch, sig):
    """A SIGTERM or SIGINT that arrives while a module is imported is raised once the import is
    done: code that a C extension runs while it is imported may clear an exception it did not
    expect (here a module that swallows every exception stands in for it), and the signal was
    then lost: a `tpc solve` ran to its end, exit 0, after a SIGINT during its imports (one trial
    of test_signals_at_random_moments_never_hang_and_exit_130 in a clean clone)."""
    import importlib

    from tpc.cli import _Interrupted, _on_sigint, _on_sigterm, _Terminated

    name = f"swallows_{sig.name.lower()}"
    (tmp_path / f"{name}.py").write_text(
        "import os, signal, time\n"
        "try:\n"
        f"    os.kill(os.getpid(), signal.{sig.name})\n"
        "    t0 = time.monotonic()\n"
        "    while time.monotonic() - t0 < 0.5:  # the handler runs in here (Python code)\n"
        "        pass\n"
        "except BaseException:\n"
        "    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    previous = signal.signal(sig, _on_sigterm if sig == signal.SIGTERM else _on_sigint)
    try:
        with pytest.raises(_Terminated if sig == signal.SIGTERM else _Interrupted):
            importlib.import_module(name)
            time.sleep(5.0)  # the signal comes again once the import is done
        assert name in sys.modules  # the import itself ran to its end
    finally:
        signal.signal(sig, previous)
        sys.modules.pop(name, None)
