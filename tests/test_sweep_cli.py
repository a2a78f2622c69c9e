"""``tpc sweep`` / ``python -m tpc.sweep`` (tpc.sweep.cli): its parser and exit codes."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from tests.helpers import write_sweep
from tpc import sweep as sw


def test_add_parser_and_run_exit_codes(tmp_path, capsys):
    ap = argparse.ArgumentParser(prog="tpc")
    sub = ap.add_subparsers(dest="command")
    sw.add_parser(sub)
    args = ap.parse_args(["sweep", "s.toml", "--out", "d", "--scheduler", "tcp://127.0.0.1:1"])
    assert args.sweep == Path("s.toml") and args.out == Path("d") and args.workers is None
    assert sw.run(ap.parse_args(["sweep", "s.toml", "--out", "d", "--scheduler", "x", "--workers", "2"])) == 2
    assert "--workers applies to the embedded LocalCluster only" in capsys.readouterr().err
    bad = write_sweep(tmp_path, draws=0)
    assert sw.run(ap.parse_args(["sweep", str(bad), "--out", str(tmp_path / "o")])) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tpc sweep: error: sweep file") and "'sweep.draws'" in err and "\n" not in err
    assert not (tmp_path / "o").exists()  # nothing is created for a bad sweep file
    with pytest.raises(SystemExit) as exc:
        sw.main(["--help"])
    assert exc.value.code == 0
