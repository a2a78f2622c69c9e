"""Result folders written by tpc.io.results: permissions that follow the umask."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

from tests.helpers import REPO_ROOT, small_toml

SMALL = small_toml("cli-small")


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
