"""Results taken elsewhere (issue 13 item 4): ``tpc export`` (CSV, Parquet, JSON; one row per UAV
and slot) and ``tpc plot``, run as a user runs them, checked against the result arrays and the
model's rates."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest

from tests.helpers import RTOL_SAME_FORMULA, one_line_error, small_toml, tpc
from tpc.model import rates as model
from tpc.io.export import COLUMNS, trajectory_table
from tpc.model.scenario import load_scenario


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    scen = d / "s.toml"
    scen.write_text(small_toml("export-small"))
    proc = tpc("solve", scen, "--out", d / "out", "--quiet", "--scheme", "pipeline", "--set", "sca_max_iter=5")
    assert proc.returncode == 0, proc.stderr[-2000:]
    with np.load(d / "out" / "result.npz") as z:
        q, p = z["q"], z["p"]
    return d, scen, q, p, json.loads((d / "out" / "summary.json").read_text())


def _expected_rows(scen, q, p) -> pd.DataFrame:
    sc = load_scenario(scen)
    K, T = p.shape
    rate = model.rates_bps_hz(sc, q[:, :, 1:-1], p[:, 1:-1])  # [K, N]
    rows = []
    for k in range(K):
        for n in range(T):
            rows.append({"uav": k + 1, "slot": n, "x_m": q[0, k, n], "y_m": q[1, k, n], "z_m": q[2, k, n],
                         "power_w": p[k, n], "rate_bps_hz": rate[k, n - 1] if 1 <= n <= T - 2 else np.nan})
    return pd.DataFrame(rows)


def _same(df: pd.DataFrame, expected: pd.DataFrame) -> None:
    assert list(df.columns) == list(COLUMNS)
    assert df["uav"].tolist() == expected["uav"].tolist() and df["slot"].tolist() == expected["slot"].tolist()
    for col in ("x_m", "y_m", "z_m", "power_w"):
        np.testing.assert_array_equal(df[col].to_numpy(float), expected[col].to_numpy(float))
    np.testing.assert_allclose(df["rate_bps_hz"].to_numpy(float), expected["rate_bps_hz"].to_numpy(float),
                               rtol=RTOL_SAME_FORMULA, equal_nan=True)


@pytest.mark.parametrize("fmt", ["csv", "parquet", "json"])
def test_export_writes_one_row_per_uav_and_slot(run, fmt):
    """Property: every format holds q, p exactly (UAVs 1..K, slots 0..N+1) and each UAV's own
    rate from tpc.model.rates; the decision rows' per-slot sums average to the S-bar of summary.json."""
    d, scen, q, p, summary = run
    out = d / f"table.{fmt}"
    proc = tpc("export", d / "out", "--format", fmt, "--out", out)
    assert proc.returncode == 0, proc.stderr
    df = {"csv": pd.read_csv, "parquet": pd.read_parquet, "json": lambda f: pd.DataFrame(json.loads(f.read_text()))}[fmt](out)
    _same(df, _expected_rows(scen, q, p))
    sbar = df[df["decision"]].groupby("slot")["rate_bps_hz"].sum().mean()
    assert sbar == pytest.approx(summary["final_average_sum_rate_bps_hz"], rel=1e-9)


def test_export_to_stdout_and_from_a_bare_npz(run):
    d, scen, q, p, _ = run
    text = tpc("export", d / "out").stdout  # csv on stdout by default
    _same(pd.read_csv(io.StringIO(text)), _expected_rows(scen, q, p))
    rows = json.loads(tpc("export", d / "out" / "result.npz", "--format", "json").stdout)
    assert rows[0]["uav"] == 1 and rows[0]["slot"] == 0 and rows[0]["rate_bps_hz"] is None
    bare = d / "elsewhere" / "copy.npz"
    bare.parent.mkdir()
    bare.write_bytes((d / "out" / "result.npz").read_bytes())
    one_line_error(tpc("export", bare), 2, "--scenario")
    text = tpc("export", bare, "--scenario", scen).stdout
    _same(pd.read_csv(io.StringIO(text)), _expected_rows(scen, q, p))
    one_line_error(tpc("export", d / "out", "--format", "parquet"), 2, "--out")


def test_export_refuses_a_result_of_another_scenario(run, tmp_path):
    d, _, _, _, _ = run
    other = tmp_path / "other.toml"
    other.write_text(small_toml("other", slots=21))
    one_line_error(tpc("export", d / "out" / "result.npz", "--scenario", other), 2, "shape", "'other'")


def test_trajectory_table_library_form(run):
    d, scen, q, p, _ = run
    df = trajectory_table(load_scenario(scen), q, p)
    assert len(df) == q.shape[1] * q.shape[2] and df["decision"].sum() == q.shape[1] * (q.shape[2] - 2)
    assert df["time_s"].iloc[1] == pytest.approx(load_scenario(scen).slot_s)


def test_plot_writes_the_trajectory_and_rate_figure(run):
    """``tpc plot SCENARIO RESULT --out fig.png``: a PNG of the result (folder or npz)."""
    d, scen, _, _, _ = run
    for target, name in ((d / "out", "fig.png"), (d / "out" / "result.npz", "fig-npz.png")):
        proc = tpc("plot", scen, target, "--out", d / name)
        assert proc.returncode == 0, proc.stderr
        png = (d / name).read_bytes()
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 20_000
    one_line_error(tpc("plot", scen, d / "missing", "--out", d / "x.png"), 2, "missing")


# ---- issue 25: outputs that never destroy or lie -----------------------------------------------------

import os  # noqa: E402
import resource  # noqa: E402
import socket  # noqa: E402
import stat  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

from tests.helpers import REPO_ROOT  # noqa: E402


def _stay_result(folder, slots: int):
    """A result folder of the stay-at-start trajectory (no solve: instant) and its scenario file."""
    from tpc.schemes.pipeline import stay_at_start
    from tpc.io.result_folder import write_result
    from tpc.model.scenario import read_scenario_file
    from tpc.model.settings import Settings

    folder.mkdir(parents=True, exist_ok=True)
    scen = folder / f"s{slots}.toml"
    scen.write_text(small_toml(f"stay-{slots}", slots=slots))
    write_result(folder / f"r{slots}", stay_at_start(read_scenario_file(scen)[0], Settings(), "pipeline", "test"))
    return scen, folder / f"r{slots}"


@pytest.fixture(scope="module")
def stay(tmp_path_factory):
    """(scenario, result folder) of a K = 2, N = 41 stay-at-start result (a 4 KB CSV), and of
    N = 3000 (a 300 KB CSV: more than a pipe holds)."""
    d = tmp_path_factory.mktemp("stay")
    return _stay_result(d, 41), _stay_result(d, 3000)


def _run(*args, stdout=subprocess.PIPE, fsize: int | None = None) -> subprocess.CompletedProcess:
    """``python -m tpc.cli ARGS`` with standard output ``stdout`` and, with ``fsize``, a file-size
    limit of that many bytes (``ulimit -f``)."""
    limit = None if fsize is None else (lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize)))
    return subprocess.run([sys.executable, "-m", "tpc.cli", *map(str, args)], stdout=stdout, stderr=subprocess.PIPE,
                          text=True, cwd=REPO_ROOT, timeout=300, preexec_fn=limit)


def _err_line(proc, code: int, *needles: str) -> str:
    err = proc.stderr.strip()
    assert proc.returncode == code, (proc.returncode, err[-2000:])
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def _mknod(path, kind: int, dev: tuple[int, int]) -> bool:
    try:
        os.mknod(path, kind | 0o666, os.makedev(*dev))
    except (PermissionError, OSError):
        return False
    return True


def test_export_streams_into_a_fifo_or_device_and_never_replaces_it(stay, tmp_path, reliability):
    """Issue 25.1: --out onto a character device (a mknod copy of /dev/null) or a FIFO streams
    the table into it and leaves it what it was; a socket or a block device is refused (exit 2);
    /dev/full is exit 2 (no space), /dev/full itself untouched."""
    (_, r), _ = stay
    expected = _run("export", r).stdout
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    rd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # a reader already there: the 4 KB fit in the pipe
    try:
        proc = _run("export", r, "--out", fifo)
        got = os.read(rd, 1 << 20)
    except BlockingIOError:  # nothing arrived (the FIFO was replaced)
        got = b""
    finally:
        os.close(rd)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and got == expected.encode()
    null = tmp_path / "null"
    if _mknod(null, stat.S_IFCHR, (1, 3)):
        assert _run("export", r, "--out", null).returncode == 0
        assert stat.S_ISCHR(os.lstat(null).st_mode)
    block = tmp_path / "loop"
    if _mknod(block, stat.S_IFBLK, (7, 200)):
        _err_line(_run("export", r, "--out", block), 2, "block device")
        assert stat.S_ISBLK(os.lstat(block).st_mode)
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(tmp_path / "sock"))
        _err_line(_run("export", r, "--out", tmp_path / "sock"), 2, "socket")
        assert stat.S_ISSOCK(os.lstat(tmp_path / "sock").st_mode)
    finally:
        sock.close()
    _err_line(_run("export", r, "--out", "/dev/full"), 2, "/dev/full", "No space left")
    assert stat.S_ISCHR(os.lstat("/dev/full").st_mode)
    os.symlink(tmp_path / "missing", tmp_path / "dangling")
    _err_line(_run("export", r, "--out", tmp_path / "dangling"), 2, "symbolic link")
    assert not (tmp_path / "missing").exists()
    reliability("[25.1] export --out a FIFO, a device, a socket, /dev/full",
                "FIFO and character device streamed into, never replaced; socket, block device refused (exit 2)")


def test_export_to_stdout_is_every_byte_or_an_error(stay, tmp_path, reliability):
    """Issue 25.2: standard output under a file-size limit or on a full device is exit 2 with one
    line (a plain write returned short and the table was cut silently, exit 0); a reader that left
    is exit 141, also in a shell pipeline (`| head -1`, PIPESTATUS) of a table larger than the pipe."""
    (_, r), (_, big) = stay
    whole = _run("export", r).stdout
    with open(tmp_path / "cut.csv", "w") as fh:
        _err_line(_run("export", r, stdout=fh, fsize=1024), 2, "standard output", "File too large")
    assert (tmp_path / "cut.csv").stat().st_size < len(whole)
    with open("/dev/full", "w") as fh:
        _err_line(_run("export", r, stdout=fh), 2, "standard output", "No space left")
    rd, wr = os.pipe()
    os.close(rd)  # the reader is gone before the first byte
    try:
        proc = _run("export", r, stdout=wr)
    finally:
        os.close(wr)
    assert proc.returncode == 141 and proc.stderr == "", (proc.returncode, proc.stderr)
    shell = subprocess.run(["bash", "-c", f'"{sys.executable}" -m tpc.cli export "{big}" | head -1 >/dev/null; '
                            'echo "${PIPESTATUS[0]}"'], capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)
    assert shell.stdout.split() == ["141"], (shell.stdout, shell.stderr)
    reliability("[25.2] export to stdout: full disk, ulimit -f, closed pipe",
                "exit 2 with one line (never a cut table with exit 0); closed pipe exit 141")


def test_export_and_plot_into_a_result_folder_are_refused(stay, tmp_path, reliability):
    """Issue 25.4: an output inside a result folder (its result.npz, summary.json, a new file or
    a new sub-folder in it), or over the npz being read, is exit 2 and the result is untouched."""
    (scen, r), _ = stay
    before = {p.name: p.read_bytes() for p in r.iterdir()}
    cases = [("export", r, "--out", r / "result.npz"), ("export", r, "--format", "json", "--out", r / "summary.json"),
             ("export", r, "--out", r / "table.csv"), ("export", r, "--out", r / "sub" / "t.csv"),
             ("export", r / "result.npz", "--format", "parquet", "--out", r / "result.npz"),
             ("plot", scen, r, "--out", r / "fig.png"), ("plot", scen, r, "--out", r / "deep" / "fig.png")]
    for args in cases:
        _err_line(_run(*args), 2, "result")
    assert {p.name: p.read_bytes() for p in r.iterdir()} == before
    bare = tmp_path / "copy.npz"
    bare.write_bytes(before["result.npz"])
    _err_line(_run("export", bare, "--scenario", scen, "--format", "parquet", "--out", bare), 2, "being read")
    assert bare.read_bytes() == before["result.npz"]
    assert _run("export", r, "--out", tmp_path / "beside.csv").returncode == 0
    reliability("[25.4] export / plot --out inside the result folder", "refused (exit 2), result untouched")


def test_unwritable_outputs_are_exit_2_and_leave_nothing(stay, tmp_path, reliability):
    """Issue 25.19: export and plot to /sys, /proc, /dev/full, under a file-size limit: exit 2 with
    one line naming the path (not 70); no file and no temporary is left, an old file stays."""
    (scen, r), _ = stay
    for args in (("export", r, "--out", "/sys/tpc-export.csv"), ("export", r, "--out", "/proc/tpc-export.csv"),
                 ("export", r, "--out", "/dev/full"), ("plot", scen, r, "--out", "/proc/tpc-plot.png")):
        _err_line(_run(*args), 2, str(args[-1]))
    old = tmp_path / "old.table"  # a suffix that names no format: --format decides
    old.write_text("kept\n")
    for fmt in ("csv", "parquet"):
        _err_line(_run("export", r, "--format", fmt, "--out", old, "--overwrite", fsize=1024), 2, "File too large")
    _err_line(_run("plot", scen, r, "--out", tmp_path / "fig.png", fsize=4096), 2, "File too large")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.table"] and old.read_text() == "kept\n"
    reliability("[25.19] export / plot to /sys, /proc, /dev/full, under ulimit -f",
                "exit 2, one line; no file, no temporary, an old file kept")


def test_an_existing_file_is_replaced_only_with_overwrite(stay, tmp_path, reliability):
    """The house rule (an output path never replaces a file that is not tpc's own): export, plot
    and sweep-report refuse a file with content at their output unless --overwrite is given (exit
    2, one line, the file intact), write a new path (never over a file that appeared after the
    check) or an empty file, and with --overwrite replace the file."""
    from tpc.core.errors import OutputError
    from tpc.io.output_file import OutputFile

    (scen, r), _ = stay
    mine = tmp_path / "mine.csv"
    for args in (("export", r, "--out", mine), ("export", r, "--out", tmp_path / "mine.parquet"),
                 ("plot", scen, r, "--out", tmp_path / "mine.png"), ("plot", scen, r, "--animate", tmp_path / "mine.gif")):
        target = args[-1]
        target.write_text("someone's data\n")
        _err_line(_run(*args), 2, str(target), "exists", "--overwrite")
        assert target.read_text() == "someone's data\n"
        reliability("[out] export / plot onto an existing file, no --overwrite", "refused (exit 2), the file kept")
        proc = _run(*args, "--overwrite")
        assert proc.returncode == 0 and target.read_bytes() != b"someone's data\n", proc.stderr
        target.unlink()
    # a CSV's metadata sidecar is an output too; an empty file has nothing to lose
    side = tmp_path / "side.csv"
    (tmp_path / "side.csv-metadata.json").write_text("{}\n")
    _err_line(_run("export", r, "--out", side), 2, "side.csv-metadata.json", "exists")
    assert not side.exists() and (tmp_path / "side.csv-metadata.json").read_text() == "{}\n"
    empty = tmp_path / "empty.csv"
    empty.touch()
    assert _run("export", r, "--out", empty).returncode == 0 and empty.read_text().startswith("uav,slot")
    # a file that appears between the check and the write is not replaced
    late = tmp_path / "late.csv"
    out = OutputFile(late, overwrite=False)
    late.write_text("arrived meanwhile\n")
    with pytest.raises(OutputError, match="appeared since it was checked"):
        out.write(b"tpc's table\n")
    assert late.read_text() == "arrived meanwhile\n"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    reliability("[out] an output file that appears between the check and the write", "not replaced (OutputError)")


def test_plot_needs_an_image_suffix_and_says_what_it_wrote(stay, tmp_path, reliability):
    """Issue 25.8: `plot --out noext` is exit 2 naming the suffixes (it said 'wrote noext' and
    wrote noext.png); with a suffix it prints exactly the path written, in that format."""
    (scen, r), _ = stay
    for name in ("noext", "fig.notanimage"):
        _err_line(_run("plot", scen, r, "--out", tmp_path / name), 2, "suffix", ".png")
    assert list(tmp_path.iterdir()) == []
    for name, magic in (("fig.svg", b"<?xml"), ("fig.PDF", b"%PDF"), ("fig.jpg", b"\xff\xd8")):
        proc = _run("plot", scen, r, "--out", tmp_path / name)
        assert proc.returncode == 0 and proc.stderr.strip() == f"wrote {tmp_path / name}", proc.stderr
        assert (tmp_path / name).read_bytes().startswith(magic)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.PDF", "fig.jpg", "fig.svg"]
    reliability("[25.8] plot --out without an image suffix", "refused (exit 2); otherwise prints the path written")


def test_export_format_follows_the_suffix_and_a_contradiction_is_refused(run, tmp_path):
    """Issue 27, item 2: ``--out y.parquet`` without ``--format`` writes Parquet (it wrote CSV text
    into y.parquet, exit 0); ``--format csv --out x.parquet`` is exit 2 with one line and no file."""
    d = run[0]
    assert _run("export", d / "out", "--out", tmp_path / "y.parquet").returncode == 0
    from_stdout = pd.read_csv(io.StringIO(_run("export", d / "out").stdout))
    assert len(pd.read_parquet(tmp_path / "y.parquet")) == len(from_stdout)
    assert _run("export", d / "out", "--out", tmp_path / "y.json").returncode == 0
    assert isinstance(json.loads((tmp_path / "y.json").read_text()), list)
    assert _run("export", d / "out", "--out", tmp_path / "y.CSV").returncode == 0
    assert (tmp_path / "y.CSV").read_text().startswith(",".join(COLUMNS))
    for fmt, name in (("csv", "x.parquet"), ("parquet", "x.csv"), ("json", "x.pq")):
        _err_line(_run("export", d / "out", "--format", fmt, "--out", tmp_path / name), 2, f"--format {fmt}", name)
        assert not (tmp_path / name).exists()
    assert _run("export", d / "out", "--format", "parquet", "--out", tmp_path / "z.bin").returncode == 0
    assert len(pd.read_parquet(tmp_path / "z.bin")) > 0


def test_csv_floats_read_back_as_floats_even_when_every_value_is_integral(tmp_path):
    """Issue 27, item 2: ``power_w`` parsed as int64 when every power was exactly 0 or 1 W (and so
    would the positions of a result at integral coordinates); every float is written with a point."""
    from tests.helpers import hover_at_start, tiny
    from tpc.io.export import to_text

    sc = tiny(K=2, N=4, z=150.0)
    q, p = hover_at_start(sc, power_w=1.0)
    p[1] = 0.0
    back = pd.read_csv(io.StringIO(to_text(trajectory_table(sc, q, p), "csv")))
    for col in ("time_s", "x_m", "y_m", "z_m", "power_w", "rate_bps_hz"):
        assert back[col].dtype == np.float64, (col, back[col].dtype)
    np.testing.assert_array_equal(back["power_w"].to_numpy(), p.reshape(-1))
    np.testing.assert_array_equal(back["x_m"].to_numpy(), q[0].reshape(-1))


def test_exported_tables_carry_their_provenance(run, tmp_path):
    """Issue 27, item 2: a Parquet export holds the scenario name, scheme, objective, settings and
    tpc version in its schema metadata (and pandas' attrs); a CSV file gets them in a JSON sidecar
    FILE.csv-metadata.json, written atomically beside it (a folder in its place is exit 2)."""
    import pyarrow.parquet as pq

    import tpc as tpc_package
    from tpc.io.export import csv_metadata_path

    d, _, _, _, summary = run
    assert _run("export", d / "out", "--out", tmp_path / "t.parquet").returncode == 0
    from_schema = json.loads(pq.read_schema(tmp_path / "t.parquet").metadata[b"tpc"])
    assert pd.read_parquet(tmp_path / "t.parquet").attrs["tpc"] == from_schema
    proc = _run("export", d / "out", "--out", tmp_path / "t.csv")
    assert proc.returncode == 0 and "t.csv-metadata.json" in proc.stderr
    sidecar = csv_metadata_path(tmp_path / "t.csv")
    assert sidecar.name == "t.csv-metadata.json"
    from_sidecar = json.loads(sidecar.read_text())
    for meta in (from_schema, from_sidecar):
        assert meta["scenario"] == summary["scenario"]["name"] == "export-small"
        assert meta["scheme"] == summary["scheme"] == "pipeline"
        assert meta["settings"] == summary["settings"] and meta["settings"]["sca_max_iter"] == 5
        assert meta["objective"]["kind"] == summary["objective"]["kind"] == "sum"
        assert meta["tpc_version"] == tpc_package.__version__
        assert meta["table"] == "trajectory" and meta["result"] == str((d / "out" / "result.npz").resolve())
    assert pd.read_csv(tmp_path / "t.csv").columns.tolist() == list(COLUMNS)  # the CSV itself stays plain
    per_uav = _run("export", d / "out", "--per-uav", "--out", tmp_path / "u.csv")
    assert per_uav.returncode == 0
    assert json.loads(csv_metadata_path(tmp_path / "u.csv").read_text())["table"] == "per-uav"
    csv_metadata_path(tmp_path / "blocked.csv").mkdir()
    _err_line(_run("export", d / "out", "--out", tmp_path / "blocked.csv"), 2, "metadata file", "is a folder")
    assert not (tmp_path / "blocked.csv").exists()
