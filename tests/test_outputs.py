"""Claiming and replacing result folders (tpc.io.outputs): only tpc's own files are ever replaced,
output races and file-system errors are refused before any compute (issue 12, classes 3 and 4)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.helpers import small_toml
from tpc.cli import main

SMALL = small_toml("cli-small")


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
