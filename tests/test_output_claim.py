"""Claiming and replacing result folders (tpc.io.output_claim): only tpc's own files are ever replaced,
output races and file-system errors are refused before any compute (issue 12, classes 3 and 4)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from tests.helpers import CLI_SMALL_TOML as SMALL
from tpc.cli import main


def _stay_folder(path, scen):
    from tpc.schemes.pipeline import stay_at_start
    from tpc.io.result_folder import write_result
    from tpc.model.scenario import read_scenario_file
    from tpc.model.settings import Settings

    return write_result(path, stay_at_start(read_scenario_file(scen)[0], Settings(), "pipeline", "test"))


def test_overwrite_never_deletes_what_only_looks_like_a_tpc_result(tmp_path, capsys, reliability):
    """A folder with tpc's summary.json and sub-FOLDERS named result.npz/ or meta.json/ (or a link,
    a FIFO, a non-zip result.npz, a meta.json that is not JSON) is not a tpc result: --overwrite
    refuses it (exit 2) and every file in it stays; a genuine one is replaced, and a file put into
    it after the check is never deleted with the old result."""
    import tpc.io.output_claim as outputs
    from tpc.io.output_claim import is_tpc_result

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
    from tpc.io.output_claim import OutputClaim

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
