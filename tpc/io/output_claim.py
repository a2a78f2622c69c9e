"""Claiming and writing a result folder safely (issue 12, classes 3 and 4).

Before any compute, :class:`OutputClaim` checks that the result folder (and a recording) can be
written and takes an exclusive claim on it, so no solve is lost to a file-system error afterwards
and two runs cannot both write the same folder:

- the claim is an ``flock`` on ``PARENT/.NAME.lock``, created in the result's parent folder (which
  also proves that the parent exists, is a folder and is writable); the kernel releases it when
  the process dies, even by SIGKILL; a second run on the same folder is refused at once;
- an existing path is replaced (``--overwrite``) only when it is recognisably a tpc result folder:
  a folder holding ``summary.json`` with a ``schema_version`` and nothing but the files tpc
  writes; a file, a symbolic link, or a folder with anything else in it is refused;
- a recording may not lie inside the result folder (the folder is replaced as a whole), and an
  existing one is replaced only when it is a Rerun file (``RRF`` magic) or empty;
- the name must leave room for the temporary sibling ``.NAME.partial-PID-XXXX`` within the file
  system's name limit; ``/``, ``.`` and ``..`` are refused;
- stale temporaries ``.NAME.partial-*`` / ``.NAME.old-*`` left by a killed run (their PID is
  dead, or, without one, they predate this process) are removed once the claim is held, and only
  if they hold nothing but tpc's own files.

The result itself is written into ``.NAME.partial-PID-XXXX`` and renamed into place
(:meth:`OutputClaim.commit`, with :func:`tpc.core.durable.replace`), so readers see no result or a
whole one; of the replaced folder only tpc's own regular files are deleted.

A file a user names for ``tpc export`` or ``tpc plot`` is written by :mod:`tpc.io.output_file`.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import shutil
import stat
import tempfile
import time
from pathlib import Path
from typing import Callable

from tpc.core.errors import OutputError, OutputExistsError
from tpc.core.durable import fsync_dir, fsync_file, read_json, replace

#: The files a tpc result folder holds (tpc.io.result_folder.write_result; meta.json: the replication cache
#: key, replication/common.py; certificate.json: tpc certify, tpc.certify); a folder with anything
#: else is never deleted.
RESULT_FILES = frozenset({"result.npz", "summary.json", "meta.json", "certificate.json"})
#: A Rerun recording starts with these bytes (RRF2 for rerun-sdk 0.41).
RRD_MAGIC = b"RRF"
_TEMP_KINDS = ("partial", "old")
_PROCESS_START = time.time()


def _oserror(what: str, path: Path, exc: OSError) -> OutputError:
    return OutputError(f"{what} '{path}': {exc.strerror or exc}")


def is_tpc_result(path: Path) -> tuple[bool, str]:
    """(True, "") if ``path`` is a folder tpc wrote, else (False, why not).

    It is one when it holds nothing but :data:`RESULT_FILES`, each a regular file (not a folder,
    link or device of that name) with tpc's content: ``summary.json`` (required) a JSON object
    with an integer ``schema_version``, ``meta.json`` and ``certificate.json`` JSON objects (read bounded,
    :func:`tpc.core.durable.read_json`), ``result.npz`` a zip archive."""
    from tpc.io.result_file import RESULT_NPZ, ZIP_MAGIC

    if path.is_symlink():
        return False, "is a symbolic link"
    if not path.is_dir():
        return False, "is not a folder"
    try:
        names = sorted(p.name for p in path.iterdir())
    except OSError as exc:
        return False, f"cannot be listed ({exc.strerror or exc})"
    if "summary.json" not in names:
        return False, "has no summary.json"
    foreign = [n for n in names if n not in RESULT_FILES]
    if foreign:
        return False, f"holds files tpc did not write ({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''})"
    for name in names:
        try:
            regular = stat.S_ISREG(os.lstat(path / name).st_mode)
        except OSError as exc:
            return False, f"has a {name} that cannot be read ({exc.strerror or exc})"
        if not regular:
            return False, f"has a {name} that is not a regular file (a folder, link or device)"
    for name in ("summary.json", "meta.json", "certificate.json"):
        if name not in names:
            continue
        try:
            data = read_json(path / name)
        except (OSError, ValueError) as exc:
            return False, f"has a {name} that is not tpc's ({str(exc).splitlines()[0] if str(exc) else 'not JSON'})"
        if not isinstance(data, dict):
            return False, f"has a {name} that is not tpc's (not a JSON object)"
        if name == "summary.json" and not isinstance(data.get("schema_version"), int):
            return False, "has a summary.json without a schema_version"
    if RESULT_NPZ in names:
        try:
            with open(path / RESULT_NPZ, "rb") as fh:
                head = fh.read(4)
        except OSError as exc:
            return False, f"has a {RESULT_NPZ} that cannot be read ({exc.strerror or exc})"
        if not head.startswith(ZIP_MAGIC):
            return False, f"has a {RESULT_NPZ} that is not an npz archive"
    return True, ""


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def _process_start(pid: int) -> float | None:
    """When process ``pid`` started (Linux: its /proc entry), None if unknown."""
    try:
        return os.stat(f"/proc/{pid}").st_ctime
    except OSError:
        return None


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class OutputClaim:
    """An exclusive claim on a result folder (and optionally a recording), from before the solve
    until the result is committed. Use as a context manager; see the module docstring."""

    def __init__(self, out_dir: str | Path, *, overwrite: bool = False, record: str | Path | None = None,
                 overwrite_record: bool | None = None):
        self.out = Path(os.path.abspath(os.fspath(out_dir)))
        self.overwrite = overwrite
        self.overwrite_record = overwrite if overwrite_record is None else overwrite_record
        self.record = None if record is None else Path(os.path.abspath(os.fspath(record)))
        self._lock_fd: int | None = None
        self._lock_path: Path | None = None
        self.removed_stale: list[str] = []
        try:
            self._check_and_lock()
        except BaseException:
            self.release()
            raise

    # ---- checks -------------------------------------------------------------------------------
    def _check_and_lock(self) -> None:
        out = self.out
        if out.name in ("", ".", "..") or out == out.parent:
            raise OutputError(f"output folder '{out}': is a root or relative marker, not a folder name")
        name_bytes = len(os.fsencode(out.name))
        parent = out.parent
        self._make_parent(parent, "output folder", out)
        room = _name_max(parent) - len(".partial-") - 1 - 24  # ".NAME.partial-PID-XXXXXXXX"
        if name_bytes > room:
            raise OutputError(f"output folder '{out}': the name is {name_bytes} bytes; at most {room} fit "
                              f"(the file system allows {_name_max(parent)} per name, tpc adds a temporary suffix)")
        self._lock(parent / f".{out.name}.lock")
        self._check_existing()
        if self.record is not None:
            self._check_record()
        self._clean_stale()

    def _make_parent(self, parent: Path, what: str, path: Path) -> None:
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(f"{what} '{path}': a part of the path is a file, not a folder") from None
        except NotADirectoryError:
            raise OutputError(f"{what} '{path}': a part of the path is a file, not a folder") from None
        except OSError as exc:
            raise _oserror(what, path, exc) from None
        if not parent.is_dir():
            raise OutputError(f"{what} '{path}': its parent '{parent}' is not a folder")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"{what} '{path}': its parent folder '{parent}' is not writable")

    def _lock(self, lock_path: Path) -> None:
        for _ in range(5):
            try:
                fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise _oserror("output folder", self.out, exc) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputExistsError(f"output folder '{self.out}': another tpc run is writing it "
                                            f"(lock {lock_path.name}); wait for it or choose another --out") from None
                raise _oserror("output folder", self.out, exc) from None
            try:  # the lock file may have been removed and recreated by a run that just finished
                same = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._lock_fd, self._lock_path = fd, lock_path
                return
            os.close(fd)
        raise OutputError(f"output folder '{self.out}': could not take the lock {lock_path.name}")

    def _check_existing(self) -> None:
        out = self.out
        if out.is_symlink():
            raise OutputExistsError(f"output folder '{out}' is a symbolic link; tpc writes, and replaces, only "
                                    "real folders: give the path it points to, or another --out")
        if not out.exists():
            return
        if not self.overwrite:
            raise OutputExistsError(f"output folder '{out}' exists; pass --overwrite to replace it")
        ok, why = is_tpc_result(out)
        if not ok:
            raise OutputExistsError(f"output folder '{out}' exists and {why}, so it is not a tpc result "
                                    "folder; --overwrite replaces only those: remove it yourself or choose "
                                    "another --out")

    def _check_record(self) -> None:
        rec = self.record
        if rec == self.out or self.out in rec.parents:
            raise OutputError(f"recording '{rec}': lies inside the output folder '{self.out}', which is "
                              "written as a whole; put it beside the folder")
        if rec.name in ("", ".", ".."):
            raise OutputError(f"recording '{rec}': is not a file name")
        self._make_parent(rec.parent, "recording", rec)
        if len(os.fsencode(rec.name)) > _name_max(rec.parent):
            raise OutputError(f"recording '{rec}': the name is {len(os.fsencode(rec.name))} bytes, longer than "
                              f"the file system allows ({_name_max(rec.parent)})")
        if rec.is_symlink():
            raise OutputError(f"recording '{rec}': is a symbolic link; give the file itself")
        existed = rec.exists()
        if existed:
            if not self.overwrite_record:
                raise OutputExistsError(f"recording '{rec}' exists (from an earlier or interrupted run); pass "
                                        "--overwrite-record to replace it (the result folder is not touched)")
            if not rec.is_file():
                raise OutputExistsError(f"recording '{rec}' exists and is not a file; it is not replaced")
            try:
                with open(rec, "rb") as fh:
                    head = fh.read(len(RRD_MAGIC))
            except OSError as exc:
                raise _oserror("recording", rec, exc) from None
            if head and head != RRD_MAGIC:
                raise OutputExistsError(f"recording '{rec}' exists and is not a Rerun recording; "
                                        "--overwrite replaces only those")
        try:  # a real probe: permission bits do not stop root, a read-only file system does
            fd = os.open(rec, os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_CLOEXEC, 0o644)
            os.close(fd)
            if not existed:
                rec.unlink()
        except OSError as exc:
            raise _oserror("recording", rec, exc) from None

    # ---- stale temporaries ----------------------------------------------------------------------
    def _clean_stale(self) -> None:
        pattern = re.compile(rf"^\.{re.escape(self.out.name)}\.({'|'.join(_TEMP_KINDS)})-(?:(\d+)-)?[^/]*$")
        try:
            entries = list(self.out.parent.iterdir())
        except OSError:
            return
        for entry in entries:
            m = pattern.match(entry.name)
            if m is None or entry.is_symlink() or not entry.is_dir():
                continue
            pid = int(m.group(2)) if m.group(2) else None
            if pid == os.getpid():
                continue
            try:
                mtime = entry.stat().st_mtime
            except OSError:
                continue
            if pid is None:
                stale = mtime < _PROCESS_START
            elif not _pid_alive(pid):
                stale = True
            else:  # alive: stale only if that PID now belongs to a process younger than the folder
                started = _process_start(pid)
                stale = started is not None and mtime < started - 1.0
            if stale:
                if _only_tpc_files(entry):
                    shutil.rmtree(entry, ignore_errors=True)
                    self.removed_stale.append(entry.name)

    # ---- writing ----------------------------------------------------------------------------------
    def commit(self, fill: Callable[[Path], None]) -> Path:
        """Write the result: ``fill(tmp)`` fills a fresh temporary sibling, which then replaces the
        result folder atomically (an existing one was checked to be a tpc result). Returns the
        folder."""
        out = self.out
        if self._lock_fd is None:
            raise OutputError(f"output folder '{out}': the claim was released")
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-{os.getpid()}-", dir=out.parent))
        except OSError as exc:
            raise _oserror("output folder", out, exc) from None
        try:
            fill(tmp)
            for f in tmp.iterdir():
                fsync_file(f)
            fsync_dir(tmp)
            if out.exists() or out.is_symlink():
                self._check_existing()  # still a tpc result (it may have changed during the solve)
                trash = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-{os.getpid()}-", dir=out.parent))
                replace(out, trash / "old")
                replace(tmp, out)
                _remove_replaced(trash)
            else:
                replace(tmp, out)
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise _oserror("output folder", out, exc) from None
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return out

    def release(self) -> None:
        """Drop the claim (and its lock file)."""
        if self._lock_fd is not None:
            try:
                if self._lock_path is not None:
                    self._lock_path.unlink(missing_ok=True)
            except OSError:
                pass
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> "OutputClaim":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _remove_replaced(trash: Path) -> None:
    """Delete the replaced result ``trash/old``: only its regular files named in
    :data:`RESULT_FILES`; anything else (put there after it was checked) stays, with the folder."""
    old = trash / "old"
    try:
        for entry in old.iterdir():
            if entry.name in RESULT_FILES and stat.S_ISREG(os.lstat(entry).st_mode):
                entry.unlink()
        old.rmdir()
        trash.rmdir()
    except OSError:
        pass


def _only_regular_result_files(folder: Path) -> bool:
    """Every entry of ``folder`` is a regular file named in :data:`RESULT_FILES`."""
    return all(entry.name in RESULT_FILES and stat.S_ISREG(os.lstat(entry).st_mode) for entry in folder.iterdir())


def _only_tpc_files(folder: Path) -> bool:
    """A temporary folder holds only result files (regular files named in
    :data:`RESULT_FILES`), or an 'old' subfolder holding only those."""
    try:
        for entry in folder.iterdir():
            mode = os.lstat(entry).st_mode
            if stat.S_ISDIR(mode):
                if entry.name != "old" or not _only_regular_result_files(entry):
                    return False
            elif entry.name not in RESULT_FILES or not stat.S_ISREG(mode):
                return False
    except OSError:
        return False
    return True


__all__ = ["OutputClaim", "OutputError", "is_tpc_result", "RESULT_FILES", "RRD_MAGIC"]
