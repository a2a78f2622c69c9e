"""tpc.core.storage: atomic writes, the one rename helper, cache keys and bounded reads."""

from __future__ import annotations

import pytest


def test_atomic_write_leaves_the_old_file_or_the_new_one(tmp_path):
    """A fill that fails half-way (or is interrupted) leaves the old content and no temporary; a
    whole write replaces it with a file of the usual permissions."""
    import os

    from tpc.core import storage

    path = tmp_path / "table.parquet"
    path.write_bytes(b"old")

    def half(tmp):
        tmp.write_bytes(b"new, half wri")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        storage.write_atomic(path, half)
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["table.parquet"]
    old = os.umask(0o022)
    try:
        storage.write_bytes_atomic(path, b"new")
    finally:
        os.umask(old)
    assert path.read_bytes() == b"new" and (path.stat().st_mode & 0o777) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.parquet"]


def test_one_rename_helper_and_one_cache_key():
    """Every atomic rename of tpc/ and replication/ goes through tpc.core.storage.replace (one
    os.replace in the code), and cache_key does not depend on key order."""
    import re

    from tests.helpers import REPO_ROOT
    from tpc.core import storage

    files = [f for folder in ("tpc", "replication") for f in sorted((REPO_ROOT / folder).rglob("*.py"))]
    calls = [(str(f.relative_to(REPO_ROOT)), n) for f in files + [REPO_ROOT / "tests" / "conftest.py"]
             for n in re.findall(r"\bos\.(?:replace|rename)\(|(?<!storage)\.(?:replace|rename)\(tmp"
                                 r"|\btmp\w*\.(?:replace|rename)\(", f.read_text())]
    assert calls == [("tpc/core/storage.py", "os.replace(")], calls
    a = storage.cache_key({"scenario": {"x": 1.0, "y": [1, 2]}, "scheme": "pipeline"})
    assert a == storage.cache_key({"scheme": "pipeline", "scenario": {"y": [1, 2], "x": 1.0}})
    assert a != storage.cache_key({"scheme": "joint", "scenario": {"y": [1, 2], "x": 1.0}})
    assert len(a) == 64 and storage.cache_key({"a": 1}, 16) == storage.cache_key({"a": 1})[:16]
