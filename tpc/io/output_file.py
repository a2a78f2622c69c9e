"""Files a user names with ``--out`` (``tpc export``, ``tpc plot``, ``tpc sweep-report``) and
standard output (issue 25: outputs that never destroy or lie).

A file a user names is an :class:`OutputFile`: a new or regular file is written atomically, a
FIFO or character device streamed into (never replaced), anything else and any path inside a
result folder (:func:`tpc.io.output_claim.is_tpc_result`) refused; standard output is written by
:func:`write_stdout`, every byte or an error.
"""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

from tpc.core.errors import OutputError
from tpc.core.durable import write_all, write_atomic, write_file
from tpc.io.output_claim import is_tpc_result


class OutputFile:
    """One file a user named with ``--out`` (``tpc export``, ``tpc plot``), checked before
    anything is computed and written by :meth:`write`. What the path is decides what happens:

    - a new path: the file is created (and missing parent folders), atomically
      (:func:`tpc.core.durable.write_atomic`: a full disk or a file-size limit leaves no file);
    - an existing regular file (also through a symbolic link): replaced atomically by the new
      content, at the path the link points to (the link stays), when ``overwrite`` (the library's
      default) or when it is empty; without ``overwrite`` (the command line without
      ``--overwrite``) a file with content is refused, so that no one's file is lost to a
      mistyped path, and a new path is created without ever replacing a file that appears there
      meanwhile;
    - a FIFO or a character device (``/dev/stdout``, ``/dev/null``, a named pipe): the content
      is streamed into it; it is never replaced, removed or created;
    - anything else is refused (OutputError, exit 2): a folder, a block device, a socket, a
      symbolic link to nothing, and a path inside a result folder (one holding a regular
      ``result.npz`` or ``summary.json``, or a tpc result folder further up), which tpc reads,
      and writes only as a whole; also the result file being read (``result``), wherever it is.

    Every failure to write (a full disk, ``ulimit -f``, a read-only or pseudo file system such
    as /sys or /proc, /dev/full) is one OutputError line naming the path; nothing half-written
    is left."""

    def __init__(self, path: str | Path, *, what: str = "output file", reading: tuple[Path, ...] = (),
                 overwrite: bool = True):
        self.path = Path(path)
        self.what = what
        self.overwrite = overwrite
        self.kind, self.target = self._classify()
        self._check_not_in_a_result(tuple(Path(os.path.realpath(r)) for r in reading))
        if self.kind == "file" and not overwrite and _has_content(self.target):
            raise self._fail("exists; pass --overwrite to replace it, or give a new path")

    def _fail(self, why: str) -> OutputError:
        return OutputError(f"{self.what} '{self.path}': {why}")

    def _classify(self) -> tuple[str, Path]:
        path = self.path
        try:
            mode = os.stat(path).st_mode
        except FileNotFoundError:
            if os.path.lexists(path):
                raise self._fail("is a symbolic link to nothing; give the file itself") from None
            return "new", Path(os.path.abspath(path))
        except NotADirectoryError:
            raise self._fail("a part of the path is a file, not a folder") from None
        except OSError as exc:
            raise self._fail(exc.strerror or str(exc)) from None
        if stat.S_ISDIR(mode):
            raise self._fail("is a folder")
        if stat.S_ISREG(mode):
            return "file", Path(os.path.realpath(path))
        if stat.S_ISFIFO(mode) or stat.S_ISCHR(mode):
            return "stream", path
        kind = "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
        raise self._fail(f"is {kind}; tpc writes a new file or replaces a regular one (or streams into a FIFO "
                         "or character device), never anything else")

    def _check_not_in_a_result(self, reading: tuple[Path, ...]) -> None:
        if self.kind == "stream":
            return
        target = Path(os.path.realpath(self.target))
        if target in reading:
            raise self._fail("is the result file being read; write it elsewhere")
        for level, folder in enumerate(target.parents):
            if level == 0 and any(_is_regular(folder / name) for name in ("result.npz", "summary.json")):
                held = True
            else:
                held = _is_regular(folder / "summary.json") and is_tpc_result(folder)[0]
            if held:
                raise self._fail(f"lies inside the result folder '{folder}', which tpc reads and writes only as "
                                 "a whole; write it beside the folder")

    def write(self, data: bytes) -> Path:
        """Write ``data`` (see the class docstring); returns the path written (the one named)."""
        try:
            if self.kind == "stream":
                self._stream(data)
            else:
                self.target.parent.mkdir(parents=True, exist_ok=True)
                if not self.overwrite and self.kind == "file" and _has_content(self.target):
                    raise self._fail("was written to since it was checked; it is not replaced")
                write_atomic(self.target, lambda tmp: write_file(tmp, data),
                             exclusive=not self.overwrite and self.kind == "new")
        except FileExistsError:
            if not self.overwrite and self.kind == "new" and os.path.lexists(self.target):
                raise self._fail("appeared since it was checked; it is not replaced") from None
            raise self._fail("a part of the path is a file, not a folder") from None
        except NotADirectoryError:
            raise self._fail("a part of the path is a file, not a folder") from None
        except OSError as exc:
            done = "what it received is incomplete" if self.kind == "stream" else "nothing was written"
            raise self._fail(f"cannot be written ({exc.strerror or exc}); {done}") from None
        return self.path

    def _stream(self, data: bytes) -> None:
        fd = os.open(self.path, os.O_WRONLY | os.O_NOCTTY | os.O_CLOEXEC)  # no O_CREAT, no O_TRUNC
        try:
            mode = os.fstat(fd).st_mode
            if not (stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)):
                raise self._fail("changed into a regular file since it was checked; it is not written")
            write_all(fd, data)
        finally:
            os.close(fd)


def _has_content(path: Path) -> bool:
    """True unless ``path`` is an empty file (or gone): what replacing it would lose."""
    try:
        return os.stat(path).st_size > 0
    except FileNotFoundError:
        return False


def _is_regular(path: Path) -> bool:
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def write_stdout(data: bytes) -> None:
    """Write ``data`` to standard output, every byte (:func:`tpc.core.durable.write_all`): a reader
    that went away is ``BrokenPipeError`` (exit 141), any other failure (a full disk, a file-size
    limit) one OutputError line (exit 2), never a silently truncated table."""
    if sys.stdout is None:  # started with standard output closed (`>&-`)
        raise OutputError("standard output: is closed; pass --out FILE")
    try:
        sys.stdout.flush()
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a file (e.g. captured in-process)
        sys.stdout.write(data.decode("utf-8"))
        sys.stdout.flush()
        return
    try:
        write_all(fd, data)
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise OutputError(f"standard output: cannot be written ({exc.strerror or exc}); what was written is "
                          "incomplete") from None


__all__ = ["OutputError", "OutputFile", "write_stdout"]
