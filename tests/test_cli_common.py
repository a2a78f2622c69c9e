"""What the commands that read a result share (tpc.cli.common): its warnings, one escaped stderr line
each, and the files it reads (which no output may replace)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from tpc.cli.common import reading, warn


def test_each_warning_is_one_stderr_line_naming_the_command_and_escaped(capsys):
    warn("export", ["computed for another scenario (p_max_w)", "name \x1b[31mred\x1b[0m\rback"])
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.splitlines() == ["tpc export: warning: computed for another scenario (p_max_w)",
                                    "tpc export: warning: name \\x1b[31mred\\x1b[0m\\rback"]
    warn("plot", [])
    assert capsys.readouterr().err == ""


def test_a_result_is_read_from_its_npz_and_the_summary_beside_it(tmp_path):
    npz = tmp_path / "r" / "result.npz"
    assert reading(SimpleNamespace(npz=npz)) == (npz, tmp_path / "r" / "summary.json")
    bare = Path("copy.npz")
    assert reading(SimpleNamespace(npz=bare)) == (bare, Path("summary.json"))


def test_plot_and_export_refuse_to_write_over_what_they_read(tmp_path, capsys):
    """The files of :func:`reading` are what ``--out`` may not be, even outside a result folder."""
    import tomllib

    from tests.helpers import small_toml
    from tpc.cli import main
    from tpc.io.result_folder import write_result
    from tpc.model.scenario import scenario_from_dict
    from tpc.model.settings import Settings
    from tpc.schemes.pipeline import stay_at_start

    sc = scenario_from_dict(tomllib.loads(small_toml("common", slots=11))["scenario"])
    folder = write_result(tmp_path / "r", stay_at_start(sc, Settings(), "pipeline", ""))
    bare = tmp_path / "bare.npz"
    bare.write_bytes((folder / "result.npz").read_bytes())
    (tmp_path / "s.toml").write_text(sc.to_toml())
    before = bare.read_bytes()
    for argv in (["export", str(bare), "--scenario", str(tmp_path / "s.toml"), "--out", str(bare), "--format", "csv"],
                 ["plot", str(tmp_path / "s.toml"), str(bare), "--out", str(tmp_path / "bare.npz.png")]):
        code = main(argv)
        err = capsys.readouterr().err.strip()
        if argv[0] == "export":
            assert code == 2 and "is the result file being read" in err and len(err.splitlines()) == 1, err
        else:
            assert code == 0, err  # another file beside it is fine
    assert bare.read_bytes() == before
