"""One I/O layer: durable atomic writes and cache keys.

Every file or folder tpc writes for others to read (result folders, the replication cache and its
recording, exports, the sweep's Parquet table and pipeline cache) goes through :func:`replace`: the
new content is made complete under a temporary name in the destination's folder, flushed to disk,
renamed over the destination with ``os.replace`` and the folder is fsynced, so a reader sees the
old content or the new one, never a torn one, and a crash at any instant leaves one of the two.
:func:`write_atomic` does the whole sequence for one file.

Every cache key (the replication cache's ``meta.json`` key, the sweep's task ids and pipeline
cache) is :func:`cache_key`: SHA-256 over the canonical JSON of a mapping.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

#: Suffix of the temporary files of :func:`write_atomic` (``.NAME.XXXXXXXX.tmp`` beside NAME).
TEMP_SUFFIX = ".tmp"


def fsync_dir(path: str | Path) -> None:
    """fsync a folder (so a rename in it is durable); best effort, errors ignored."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_file(path: str | Path) -> None:
    """fsync one file's content to disk (raises OSError)."""
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def replace(src: str | Path, dst: str | Path) -> None:
    """Rename ``src`` over ``dst`` atomically (``os.replace``: same file system) and fsync the
    destination folder, so the rename survives a crash. ``src`` must already be on disk (fsynced)."""
    os.replace(src, dst)
    fsync_dir(Path(dst).parent)


def current_umask() -> int:
    """The process's umask (read from /proc on Linux, else set and restored at once)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path: str | Path, fill: Callable[[Path], None]) -> Path:
    """Write the file ``path`` atomically and durably; returns it.

    ``fill(tmp)`` writes the whole content to ``tmp``, an empty temporary file
    ``.NAME.XXXXXXXX.tmp`` in the same folder (``fill`` may also replace it, e.g. a writer that
    creates its own file). Then ``tmp`` is fsynced, given the permissions a new file gets under
    the umask (0644 under 022), renamed onto ``path`` and the folder is fsynced. If ``fill`` or
    any step fails, the temporary file is removed and ``path`` is untouched."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        fill(tmp)
        fsync_file(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp made it 0600
        replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """:func:`write_atomic` of ``data``."""
    return write_atomic(path, lambda tmp: tmp.write_bytes(data))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`write_atomic` of ``text`` as UTF-8."""
    return write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def jsonable(value: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays to Python, non-finite floats to strings."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def canonical_json(payload: Any) -> str:
    """The JSON text :func:`cache_key` hashes: :func:`jsonable` values, keys sorted."""
    return json.dumps(jsonable(payload), sort_keys=True, allow_nan=False)


def cache_key(payload: Mapping[str, Any], length: int | None = None) -> str:
    """SHA-256 (hex; its first ``length`` digits if given) of :func:`canonical_json` of
    ``payload``: equal for equal content, whatever the key order."""
    digest = hashlib.sha256(canonical_json(dict(payload)).encode("utf-8")).hexdigest()
    return digest if length is None else digest[:length]


__all__ = ["TEMP_SUFFIX", "cache_key", "canonical_json", "current_umask", "fsync_dir", "fsync_file", "jsonable",
           "replace", "write_atomic", "write_bytes_atomic", "write_text_atomic"]
