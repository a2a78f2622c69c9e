"""The README's examples run as written (cvxpylayers-style), so the docs cannot drift."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest

from tests.helpers import REPO_ROOT

README = (REPO_ROOT / "README.md").read_text()


def test_readme_opens_with_the_two_commands():
    first_block = re.search(r"```sh\n(.*?)```", README, re.S).group(1)
    commands = [line.split("#")[0].strip() for line in first_block.splitlines() if line.strip()]
    assert README.startswith("```sh\n") and commands == ["make replicate", "make test"]


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path):
    code = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    out = REPO_ROOT / "results" / "mine"
    shutil.rmtree(out, ignore_errors=True)
    try:
        proc = subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert float(proc.stdout.strip().splitlines()[-1]) > 10.0  # S-bar of seed-k4, bit/s/Hz
        assert (out / "result.npz").is_file()
    finally:
        shutil.rmtree(out, ignore_errors=True)


def test_readme_cli_help_lists_what_the_readme_uses():
    help_text = subprocess.run([sys.executable, "-m", "tpc.cli", "solve", "--help"], capture_output=True, text=True,
                               cwd=REPO_ROOT).stdout
    for flag in re.findall(r"tpc solve [^\n]*?(--[a-z-]+)", README):
        assert flag in help_text, flag
