"""The options ``tpc solve`` and ``tpc compare`` share (tpc.cli.options): settings and objective
from the command line, each error a line naming its option."""

from __future__ import annotations

import pytest

from tests.helpers import CLI_SMALL_TOML as SMALL
from tests.helpers import one_line_error, tpc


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


# ---- the options turned into settings and an objective, in-process (tpc.cli.options) ----------------------


def _args(*argv: str):
    import argparse

    from tpc.cli import options

    parser = argparse.ArgumentParser(prog="tpc solve")
    options.solver_options(parser)
    return parser.parse_args(list(argv))


def test_settings_are_the_files_then_the_preset_then_the_flags():
    from tpc.cli.options import solver_settings
    from tpc.model.settings import PRESETS, Settings

    name, values = next((n, v) for n, v in PRESETS.items() if "sca_max_iter" not in v and v)
    field, value = next(iter(values.items()))
    file_settings = Settings(sca_max_iter=7, hover_max_iter=9)
    got = solver_settings(_args("--preset", name, "--max-iter", "3", "--set", "hover_max_iter=4"), file_settings)
    assert (got.sca_max_iter, got.hover_max_iter, getattr(got, field)) == (3, 4, value)
    assert solver_settings(_args(), file_settings) == file_settings
    assert solver_settings(_args("--tol", "0.001"), None).sca_tol == 0.001


@pytest.mark.parametrize("argv, needle", [
    (("--preset", "fastest"), "option '--preset fastest': preset 'fastest' is not a preset"),
    (("--set", "sca_max_iter=3", "--set", "sca_max_iter=4"),
     "option '--set sca_max_iter=4': setting 'sca_max_iter' is already given by '--set sca_max_iter=3'"),
    (("--tol", "0.5", "--set", "sca_tol=0.1"), "setting 'sca_tol' is already given by '--tol 0.5'"),
])
def test_a_bad_or_repeated_setting_names_its_flag(argv, needle):
    from tpc.cli.options import solver_settings
    from tpc.core.errors import SettingsError

    with pytest.raises(SettingsError) as err:
        solver_settings(_args(*argv), None)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_the_objective_is_the_files_with_the_flags_on_top():
    from tpc.cli.options import objective
    from tpc.model.objective import Objective

    assert objective(_args(), None, 2) == Objective()
    base = Objective(kind="weighted", weights=(2.0, 1.0))
    assert objective(_args(), base, 2) == base
    got = objective(_args("--objective", "max-min", "--min-rates", "0.5,0"), base, 2)
    assert (got.kind, got.weights, got.min_rates_bps_hz) == ("max-min", (2.0, 1.0), (0.5, 0.0))
    assert objective(_args("--objective", "sum"), base, 2).weights is None  # sum drops the file's weights
    assert objective(_args("--objective", "weighted", "--weights", "1,3"), None, 2).weights == (1.0, 3.0)
    assert objective(_args("--weights", "1,3"), base, 2).weights == (1.0, 3.0)  # the file's kind, new weights


@pytest.mark.parametrize("argv, needle", [
    (("--objective", "fairest"), "option '--objective fairest': not an objective (known: "),
    (("--weights", "1,2,3"), "option '--weights 1,2,3': expected 2 comma-separated numbers (one per UAV), got 3"),
    (("--min-rates", "1,x"), "option '--min-rates 1,x': expected 2 comma-separated numbers"),
    (("--objective", "weighted", "--weights", "1,-1"), "objective.weights: every weight must be > 0"),
    (("--weights", "1,3"), "objective.weights: 'sum' takes no weights"),
])
def test_a_bad_objective_option_is_one_line_naming_it(argv, needle):
    from tpc.cli.options import objective
    from tpc.core.errors import InputError

    with pytest.raises(InputError) as err:
        objective(_args(*argv), None, 2)
    assert str(err.value).startswith(needle) and "\n" not in str(err.value), str(err.value)
