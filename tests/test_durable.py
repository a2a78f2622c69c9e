"""tpc.core.durable: atomic writes, the one rename helper, cache keys and bounded reads."""

from __future__ import annotations

import pytest


def test_atomic_write_leaves_the_old_file_or_the_new_one(tmp_path):
    """A fill that fails half-way (or is interrupted) leaves the old content and no temporary; a
    whole write replaces it with a file of the usual permissions."""
    import os

    from tpc.core import durable

    path = tmp_path / "table.parquet"
    path.write_bytes(b"old")

    def half(tmp):
        tmp.write_bytes(b"new, half wri")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        durable.write_atomic(path, half)
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["table.parquet"]
    old = os.umask(0o022)
    try:
        durable.write_bytes_atomic(path, b"new")
    finally:
        os.umask(old)
    assert path.read_bytes() == b"new" and (path.stat().st_mode & 0o777) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.parquet"]


def test_one_rename_helper_and_one_cache_key():
    """Every atomic rename of tpc/ and replication/ goes through tpc.core.durable.replace (one
    os.replace in the code), and cache_key does not depend on key order."""
    import re

    from tests.helpers import REPO_ROOT
    from tpc.core import durable

    files = [f for folder in ("tpc", "replication") for f in sorted((REPO_ROOT / folder).rglob("*.py"))]
    calls = [(str(f.relative_to(REPO_ROOT)), n) for f in files + [REPO_ROOT / "tests" / "conftest.py"]
             for n in re.findall(r"\bos\.(?:replace|rename)\(|(?<!durable)\.(?:replace|rename)\(tmp"
                                 r"|\btmp\w*\.(?:replace|rename)\(", f.read_text())]
    assert calls == [("tpc/core/durable.py", "os.replace(")], calls
    a = durable.cache_key({"scenario": {"x": 1.0, "y": [1, 2]}, "scheme": "pipeline"})
    assert a == durable.cache_key({"scheme": "pipeline", "scenario": {"y": [1, 2], "x": 1.0}})
    assert a != durable.cache_key({"scheme": "joint", "scenario": {"y": [1, 2], "x": 1.0}})
    assert len(a) == 64 and durable.cache_key({"a": 1}, 16) == durable.cache_key({"a": 1})[:16]


def test_read_json_is_bounded_and_says_why_in_one_line(tmp_path):
    """read_json: the value; ValueError for a file above the limit (before reading it), a FIFO
    (without blocking), bad UTF-8, bad JSON and nesting past the parser's recursion."""
    import os

    from tpc.core import durable

    good = tmp_path / "a.json"
    good.write_text('{"x": [1, 2.5, null]}')
    assert durable.read_json(good) == {"x": [1, 2.5, None]}
    with pytest.raises(ValueError, match="more than the 10 read"):
        durable.read_json(good, limit=10)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        durable.read_json(fifo)
    cases = {"latin.json": b'{"x": "\xe9"}', "bad.json": b"{x: 1}", "deep.json": b"[" * 100_000 + b"]" * 100_000}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError) as err:
            durable.read_json(tmp_path / name)
        assert "\n" not in str(err.value).strip()
    with pytest.raises(OSError):
        durable.read_json(tmp_path / "missing.json")


def test_jsonable_and_canonical_json_give_plain_sorted_values():
    import json
    import math

    import numpy as np

    from tpc.core import durable

    value = {"a": np.float64(0.5), 2: np.int64(3), "arr": np.array([[1.0, np.inf]]), "flag": np.bool_(True),
             "nan": math.nan, "neg": -math.inf, "t": (1, "x")}
    plain = durable.jsonable(value)
    assert plain == {"a": 0.5, "2": 3, "arr": [[1.0, "inf"]], "flag": True, "nan": "nan", "neg": "-inf", "t": [1, "x"]}
    assert type(plain["2"]) is int and type(plain["flag"]) is bool
    text = durable.canonical_json(value)
    assert json.loads(text) == plain and list(json.loads(text)) == sorted(plain)


def test_write_file_writes_every_byte(tmp_path):
    from tpc.core import durable

    data = bytes(range(256)) * 5000  # more than one write() may take
    durable.write_file(tmp_path / "blob", data)
    assert (tmp_path / "blob").read_bytes() == data


@pytest.mark.parametrize("links", [True, False])
def test_an_exclusive_atomic_write_never_replaces(tmp_path, monkeypatch, links):
    """write_atomic(exclusive=True) creates a new file whole, and never replaces one that is there
    (FileExistsError, the file and its folder as they were), with hard links and, where the file
    system has none (link(2) fails with EPERM), by claiming the name with O_EXCL."""
    import errno
    import os

    from tpc.core.durable import write_atomic, write_file

    if not links:
        def no_link(src, dst, **kw):
            raise OSError(errno.EPERM, "Operation not permitted")
        monkeypatch.setattr(os, "link", no_link)
    new = tmp_path / "new.csv"
    write_atomic(new, lambda tmp: write_file(tmp, b"whole\n"), exclusive=True)
    assert new.read_bytes() == b"whole\n"
    theirs = tmp_path / "theirs.csv"
    theirs.write_bytes(b"someone's\n")
    with pytest.raises(FileExistsError):
        write_atomic(theirs, lambda tmp: write_file(tmp, b"tpc's\n"), exclusive=True)
    assert theirs.read_bytes() == b"someone's\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.csv", "theirs.csv"]


def test_an_exclusive_write_without_links_leaves_no_empty_claim_when_the_rename_fails(tmp_path, monkeypatch):
    """Without hard links the name is claimed with an empty file (O_EXCL) and the data renamed
    onto it; when that rename fails (here: EIO) the error is raised and neither the empty claim
    nor the temporary file is left in the folder."""
    import errno
    import os

    from tpc.core import durable

    def no_link(src, dst, **kw):
        raise OSError(errno.EPERM, "Operation not permitted")

    def broken_replace(src, dst):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(os, "link", no_link)
    monkeypatch.setattr(durable, "replace", broken_replace)
    with pytest.raises(OSError, match="Input/output"):
        durable.write_atomic(tmp_path / "out.csv", lambda tmp: durable.write_file(tmp, b"data\n"), exclusive=True)
    assert list(tmp_path.iterdir()) == []
