"""The README's examples run as written (cvxpylayers-style), so the docs cannot drift."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import REPO_ROOT

README = (REPO_ROOT / "README.md").read_text()
COOKBOOK = README.split("\n## Cookbook\n", 1)[1].split("\n## ", 1)[0]
BIN = Path(sys.executable).parent


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, re.S)


def _commands(block: str) -> list[str]:
    """The command lines of an sh block, comments and a trailing ``&`` removed."""
    out = []
    for line in block.splitlines():
        line = line.split("  #")[0].strip()
        if line and not line.startswith("#"):
            out.append(line.removesuffix("&").strip())
    return out


def test_readme_opens_with_the_title_then_the_two_commands():
    """The title first, then (nothing but a blank line between) the first ```sh block: exactly
    `make replicate` and `make test`."""
    lines = README.splitlines()
    assert lines[0].startswith("# tpc: ") and lines[1] == "" and lines[2] == "```sh"
    first_block = _blocks(README, "sh")[0]
    commands = [line.split("#")[0].strip() for line in first_block.splitlines() if line.strip()]
    assert commands == ["make replicate", "make test"]


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path):
    """The Library example, run in a scratch folder that has the repository's scenario files: the
    results/mine it writes is the scratch folder's, never a user's in the repository."""
    (code,) = [b for b in _blocks(README, "python") if "load_scenario" in b]  # the Library example
    (tmp_path / "replication").mkdir()
    (tmp_path / "replication" / "scenarios").symlink_to(REPO_ROOT / "replication" / "scenarios")
    mine = REPO_ROOT / "results" / "mine"
    before = sorted(p.name for p in mine.iterdir()) if mine.is_dir() else None
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert float(proc.stdout.strip().splitlines()[-1]) > 10.0  # S-bar of seed-k4, bit/s/Hz
    assert (tmp_path / "results" / "mine" / "result.npz").is_file()
    assert (sorted(p.name for p in mine.iterdir()) if mine.is_dir() else None) == before  # untouched


def test_readme_cli_help_lists_what_the_readme_uses():
    help_text = subprocess.run([sys.executable, "-m", "tpc.cli", "solve", "--help"], capture_output=True, text=True,
                               cwd=REPO_ROOT).stdout
    for flag in re.findall(r"tpc solve [^\n]*?(--[a-z-]+)", README):
        assert flag in help_text, flag


def test_cookbook_runs_as_written(tmp_path):
    """Issue 13: the cookbook's own layout, setting, export, plot, recording and sweep-report
    commands, run in order as a user pastes them (in a scratch copy of the working directory,
    with the repository's replication/ beside it), and its pandas snippet; the recording is
    verified headless instead of opening the viewer."""
    (layout,) = _blocks(COOKBOOK, "toml")
    (tmp_path / "my-layout.toml").write_text(layout)
    (tmp_path / "replication").symlink_to(REPO_ROOT / "replication")  # the committed sweep table, read only
    ran = []
    for block in _blocks(COOKBOOK, "sh"):
        for command in _commands(block):
            argv = shlex.split(command)
            if argv[0] != ".venv/bin/tpc" or argv[1] == "sweep":
                continue  # the viewer and the cluster: checked below
            proc = subprocess.run([sys.executable, "-m", "tpc", *argv[1:]], cwd=tmp_path, capture_output=True,
                                  text=True, timeout=600)
            assert proc.returncode == 0, (command, proc.stderr[-2000:])
            ran.append(argv[1])
    assert sorted(set(ran)) == ["check", "compare", "export", "plot", "settings", "solve", "sweep-report"], ran
    for scheme in ("joint", "pipeline", "orthogonal"):  # tpc compare --out: one result folder per scheme
        assert json.loads((tmp_path / "results" / "my-layout-compare" / scheme / "summary.json").read_text())[
            "scheme"] == scheme
    report = (tmp_path / "results" / "sweep-report" / "summary.csv").read_text().splitlines()
    assert report[0].startswith("objective,scheme,rows,usable") and any(",joint," in row for row in report)
    summary = json.loads((tmp_path / "results" / "my-layout" / "summary.json").read_text())
    assert summary["scenario"]["name"] == "my-layout" and summary["check"]["ok"]
    quick = json.loads((tmp_path / "results" / "my-layout-quick" / "summary.json").read_text())
    assert (quick["settings"]["sca_max_iter"], quick["settings"]["hover_candidates"]) == (20, 1)
    assert (tmp_path / "results" / "my-layout.png").read_bytes().startswith(b"\x89PNG")
    assert (tmp_path / "results" / "my-layout.gif").read_bytes().startswith(b"GIF89a")  # plot --animate
    (snippet,) = _blocks(COOKBOOK, "python")
    proc = subprocess.run([sys.executable, "-c", snippet], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) == pytest.approx(summary["final_average_sum_rate_bps_hz"], rel=1e-9)
    rrd = tmp_path / "results" / "my-layout.rrd"
    verify = subprocess.run([str(BIN / "rerun"), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr


def test_cookbook_cluster_commands_exist():
    """The sweep-on-a-cluster recipe: the dask CLI and the flags it uses exist, and the sweep
    file it names loads."""
    from tpc.sweep import load_sweep

    (block,) = [b for b in _blocks(COOKBOOK, "sh") if "dask scheduler" in b]
    commands = _commands(block)
    for command in commands:
        argv = shlex.split(command)
        if argv[0].endswith("/dask"):
            help_text = subprocess.run([str(BIN / "dask"), argv[1], "--help"], capture_output=True, text=True,
                                       timeout=120).stdout
        else:
            assert argv[:2] == [".venv/bin/tpc", "sweep"]
            help_text = subprocess.run([sys.executable, "-m", "tpc", "sweep", "--help"], capture_output=True,
                                       text=True, cwd=REPO_ROOT, timeout=120).stdout
            load_sweep(REPO_ROOT / argv[2])
        for flag in (a for a in argv if a.startswith("--")):
            assert flag in help_text, (command, flag)
