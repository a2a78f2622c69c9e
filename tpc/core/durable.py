"""One I/O layer: durable atomic writes, bounded JSON and TOML reads, and cache keys.

Every file or folder tpc writes for others to read (result folders, the replication cache and its
recording, exports, the sweep's Parquet table and pipeline cache) goes through :func:`replace`: the
new content is made complete under a temporary name in the destination's folder, flushed to disk,
renamed over the destination with ``os.replace`` and the folder is fsynced, so a reader sees the
old content or the new one, never a torn one, and a crash at any instant leaves one of the two.
:func:`write_atomic` does the whole sequence for one file.

Every byte written goes through :func:`write_all`, which retries the short writes a plain
``write`` may make (a full disk, a file-size limit, a pipe) and raises the error instead of
losing the rest silently.

Every JSON file tpc reads back (``summary.json``, ``meta.json``) is read by :func:`read_json`,
bounded by :data:`MAX_JSON_BYTES`; any JSON text it parses (also a result's ``scenario_json``)
goes through :func:`parse_json`, so nesting too deep for the parser is a ``ValueError`` like any
other malformed JSON, never a ``RecursionError``. Every TOML file it reads (scenario and sweep
files) is read by :func:`read_toml_bounded`, bounded by :data:`MAX_TOML_BYTES`.

Every cache key (the replication cache's ``meta.json`` key, the sweep's task ids and pipeline
cache) is :func:`cache_key`: SHA-256 over the canonical JSON of a mapping.
"""

from __future__ import annotations

import hashlib
import json
import errno
import math
import os
import stat
import tempfile
import tomllib
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

#: Suffix of the temporary files of :func:`write_atomic` (``.NAME.XXXXXXXX.tmp`` beside NAME).
TEMP_SUFFIX = ".tmp"
#: Largest JSON file :func:`read_json` reads (bytes): far above any summary.json tpc writes.
MAX_JSON_BYTES = 64 * 2**20
#: Largest TOML file read (scenario and sweep files; a K = 64 scenario is about 10 kB): /dev/zero
#: or a huge file is refused after this many bytes instead of filling the memory.
MAX_TOML_BYTES = 4 * 2**20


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


def write_atomic(path: str | Path, fill: Callable[[Path], None], *, exclusive: bool = False) -> Path:
    """Write the file ``path`` atomically and durably; returns it.

    ``fill(tmp)`` writes the whole content to ``tmp``, an empty temporary file
    ``.NAME.XXXXXXXX.tmp`` in the same folder (``fill`` may also replace it, e.g. a writer that
    creates its own file). Then ``tmp`` is fsynced, given the permissions a new file gets under
    the umask (0644 under 022), renamed onto ``path`` and the folder is fsynced. If ``fill`` or
    any step fails, the temporary file is removed and ``path`` is untouched. ``exclusive``: ``path``
    must not exist: it is linked into place (``link(2)`` never replaces), FileExistsError if
    something appeared there meanwhile."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        fill(tmp)
        fsync_file(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp made it 0600
        if exclusive:
            _link_into_place(tmp, path)
        else:
            replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _link_into_place(tmp: Path, path: Path) -> None:
    """``tmp`` at ``path``, which must not exist (FileExistsError otherwise): a hard link, or where
    the file system has none (EPERM, ENOTSUP) the name claimed with an empty file (``O_EXCL``)
    and ``tmp`` renamed onto it; if that rename fails, the empty claim is removed again, so that no
    empty file is left where the caller's file was to be."""
    try:
        os.link(tmp, path)
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP):
            raise
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        try:
            replace(tmp, path)
        except BaseException:
            path.unlink(missing_ok=True)  # our own empty claim: O_EXCL created it just now
            raise
        return
    tmp.unlink()
    fsync_dir(path.parent)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """:func:`write_atomic` of ``data`` (every byte: :func:`write_all`)."""
    return write_atomic(path, lambda tmp: write_file(tmp, data))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`write_atomic` of ``text`` as UTF-8."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_all(fd: int, data: bytes) -> None:
    """Write every byte of ``data`` to the file descriptor ``fd``, repeating after a short write.

    A short write is what ``write(2)`` returns when a disk fills, a file-size limit
    (``ulimit -f``) is reached or a pipe's reader leaves part-way; the next write then fails,
    and that error is raised (``OSError``: ENOSPC, EFBIG, ``BrokenPipeError`` ...). (A buffered
    Python file may instead report the whole length written and drop the rest.)"""
    view = memoryview(data).cast("B")
    while view:
        n = os.write(fd, view)
        if n <= 0:  # not seen from Linux on a blocking descriptor; never loop on it
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        view = view[n:]


def write_file(path: str | Path, data: bytes) -> None:
    """Create or truncate the file ``path`` and write ``data`` to it (:func:`write_all`)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o666)
    try:
        write_all(fd, data)
    finally:
        os.close(fd)


def parse_json(text: str | bytes) -> Any:
    """``json.loads(text)``; nesting deeper than the parser's recursion limit is a ``ValueError``
    ("nested too deeply"), as any other malformed JSON is."""
    try:
        return json.loads(text)
    except RecursionError:
        raise ValueError("JSON nested too deeply") from None


def read_json(path: str | Path, limit: int = MAX_JSON_BYTES) -> Any:
    """The JSON value in the file ``path``, read bounded: ``OSError`` if it cannot be opened;
    ``ValueError`` (one line) if it is not a regular file, is larger than ``limit`` bytes, is
    not UTF-8 or not JSON, or is nested too deeply (:func:`parse_json`). Never blocks on a FIFO."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ValueError("not a regular file")
        if info.st_size > limit:
            raise ValueError(f"{info.st_size} bytes, more than the {limit} read")
        with os.fdopen(os.dup(fd), "rb") as fh:
            data = fh.read(limit + 1)
    finally:
        os.close(fd)
    if len(data) > limit:
        raise ValueError(f"more than the {limit} bytes read")
    return parse_json(data.decode("utf-8"))


def read_toml_bounded(path: Path, what: str, error: type[Exception], limit: int = MAX_TOML_BYTES) -> dict[str, Any]:
    """A TOML file as a dict, read at most ``limit`` bytes (a larger file, or an endless one like
    /dev/zero, is refused), nesting-bounded (tomllib recurses: a 5,000-deep array is refused); a
    UTF-8 byte-order mark (some Windows editors write one) is accepted. Every failure is one
    ``error(...)`` line naming ``what`` and the path."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"{what} '{path}': cannot be read ({exc.strerror or exc})") from None
    if len(raw) > limit:
        raise error(f"{what} '{path}': is larger than {limit} bytes; not a {what.split()[0]} file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{what} '{path}': is not UTF-8 text") from None
    text = text.removeprefix("\ufeff")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} '{path}': invalid TOML ({exc})".replace("\n", " ")) from None
    except RecursionError:
        raise error(f"{what} '{path}': arrays or tables nested too deeply to read") from None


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


__all__ = ["MAX_JSON_BYTES", "MAX_TOML_BYTES", "TEMP_SUFFIX", "cache_key", "canonical_json", "current_umask", "fsync_dir", "fsync_file",
           "jsonable", "parse_json", "read_json", "read_toml_bounded", "replace", "write_all", "write_atomic", "write_bytes_atomic",
           "write_file", "write_text_atomic"]
