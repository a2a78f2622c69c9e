"""The options ``tpc solve`` and ``tpc compare`` share (tpc.cli.options): settings and objective
from the command line, each error a line naming its option."""

from __future__ import annotations

import pytest

from tests.helpers import one_line_error, small_toml, tpc

SMALL = small_toml("cli-small")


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
