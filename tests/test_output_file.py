"""Files a user names with ``--out`` (tpc.io.output_file): a new or regular file is written
atomically, a FIFO or character device streamed into and never replaced, anything else and any
path inside a result folder refused in one line naming the path; standard output gets every byte."""

from __future__ import annotations

import os
import socket
import threading

import pytest

from tpc.core.errors import OutputError
from tpc.io.output_file import OutputFile, write_stdout


def test_a_new_file_is_created_with_its_folders_and_an_old_one_replaced(tmp_path):
    path = tmp_path / "a" / "b" / "table.csv"
    out = OutputFile(path)
    assert out.kind == "new" and not path.exists()  # nothing is written before write()
    assert out.write(b"x,y\n1,2\n") == path and path.read_bytes() == b"x,y\n1,2\n"
    assert OutputFile(path).kind == "file"
    OutputFile(path).write(b"new\n")
    assert path.read_bytes() == b"new\n" and sorted(p.name for p in path.parent.iterdir()) == ["table.csv"]


def test_a_link_to_a_file_keeps_the_link_and_replaces_what_it_points_to(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    assert OutputFile(link).write(b"new\n") == link
    assert link.is_symlink() and real.read_text() == "new\n"


@pytest.mark.parametrize("make, needle", [
    (lambda p: p.mkdir(), "is a folder"),
    (lambda p: p.symlink_to(p.parent / "nowhere"), "is a symbolic link to nothing"),
])
def test_what_is_not_a_file_is_refused_naming_the_path(tmp_path, make, needle):
    path = tmp_path / "target"
    make(path)
    with pytest.raises(OutputError) as err:
        OutputFile(path, what="figure")
    assert str(err.value).startswith(f"figure '{path}': {needle}") and "\n" not in str(err.value)


def test_a_path_under_a_file_and_a_socket_are_refused(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match="a part of the path is a file, not a folder"):
        OutputFile(tmp_path / "afile" / "out.csv")
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(tmp_path / "s"))
        with pytest.raises(OutputError, match="is a socket"):
            OutputFile(tmp_path / "s")
    finally:
        sock.close()


def test_nothing_is_written_into_a_result_folder_or_over_the_file_being_read(tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "result.npz").write_bytes(b"PK")
    for inside in (folder / "table.csv", folder / "result.npz"):
        with pytest.raises(OutputError, match="lies inside the result folder"):
            OutputFile(inside)
    read = tmp_path / "input.npz"
    read.write_bytes(b"PK")
    with pytest.raises(OutputError, match="is the result file being read"):
        OutputFile(read, reading=(read,))
    assert OutputFile(tmp_path / "beside.csv", reading=(read,)).kind == "new"


def test_a_fifo_is_streamed_into_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    out = OutputFile(fifo)
    assert out.kind == "stream"
    out.write(b"streamed\n")
    reader.join(timeout=60)
    assert got == [b"streamed\n"] and fifo.is_fifo()


def test_a_character_device_is_written_and_never_replaced():
    out = OutputFile("/dev/null")
    assert out.kind == "stream" and out.write(b"gone") == out.path
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")


def test_a_full_device_is_one_line_saying_the_output_is_incomplete():
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    with pytest.raises(OutputError) as err:
        OutputFile("/dev/full").write(b"x" * 100_000)
    assert str(err.value).startswith("output file '/dev/full': cannot be written") and "incomplete" in str(err.value)


def test_standard_output_gets_every_byte_or_a_line_naming_it(capsys, monkeypatch):
    write_stdout("tabelle ä\n".encode())
    assert capsys.readouterr().out == "tabelle ä\n"
    monkeypatch.setattr("sys.stdout", None)
    with pytest.raises(OutputError, match="standard output: is closed; pass --out FILE"):
        write_stdout(b"x")
