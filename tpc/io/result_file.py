"""Result files: the one module that reads and writes a result's arrays (``result.npz``).

The writer (:func:`save_npz_deterministic`, byte-identical for identical arrays) and the bounded
reader (:func:`read_result_arrays`: never unpickling, every array's header checked before its data
is inflated), the file name (:data:`RESULT_NPZ`), the scenario record a result carries
(:func:`scenario_json`, :func:`scenario_fingerprint`) and what a mismatch with it means, and
:func:`check_file` (read, then the exact checker). ``summary.json`` and the result folder are
:mod:`tpc.io.result_folder`'s.
"""

from __future__ import annotations

import dataclasses
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from tpc.model.checker import CheckReport, check
from tpc.core.errors import InputError
from tpc.model.scenario import Scenario
from tpc.core.durable import jsonable


def scenario_json(scenario: Scenario) -> str:
    """The scenario as canonical JSON (sorted keys): what a result records it was computed for."""
    return json.dumps(jsonable(scenario.to_dict()), sort_keys=True, separators=(",", ":"), allow_nan=False)


def scenario_fingerprint(scenario: Scenario) -> str:
    """16 hex digits of SHA-256 over :func:`scenario_json`: equal for equal scenarios."""
    import hashlib

    return hashlib.sha256(scenario_json(scenario).encode("utf-8")).hexdigest()[:16]


def save_npz_deterministic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Like ``np.savez`` (loadable by ``np.load``), but byte-identical for identical arrays: zip
    entries carry a fixed timestamp instead of the wall clock."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.ascontiguousarray(arrays[name]), allow_pickle=False)


#: File name of the arrays in a result folder (:func:`tpc.io.result_folder.write_result`).
RESULT_NPZ = "result.npz"
#: The first bytes of a zip archive (an .npz): one with members; an empty one.
ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"


def result_npz_path(path: str | Path) -> Path:
    """``path`` itself, or ``path/result.npz`` when ``path`` is a result folder."""
    path = Path(path)
    if path.is_dir():
        npz = path / RESULT_NPZ
        if not npz.is_file():
            raise InputError(f"result folder '{path}': has no {RESULT_NPZ} (is it a `tpc solve --out` folder?)")
        return npz
    if not path.is_file():
        what = ("is not a regular file" if os.path.lexists(path) else
                "does not exist (no such file or folder)")
        raise InputError(f"result '{path}': {what}; give a `tpc solve --out` folder or its {RESULT_NPZ}")
    return path


#: Largest .npy header (bytes) read from a result file.
_MAX_NPY_HEADER = 10_000
#: Largest scenario record (characters) a result file may carry.
_MAX_SCENARIO_JSON = 2_000_000


def _shapes(scenario: Scenario | None) -> dict[str, tuple[tuple[int, ...] | None, str, int]]:
    """Per key: (the shape it must have, or None: any within the model's limits; dtype kinds;
    largest item size)."""
    if scenario is None:
        return {"q": (None, "fiu", 8), "p": (None, "fiu", 8), "scenario_json": ((1,), "U", 4 * _MAX_SCENARIO_JSON)}
    K, N = scenario.K, scenario.N
    return {"q": ((3, K, N + 2), "fiu", 8), "p": ((K, N + 2), "fiu", 8), "initial_q": ((3, K, N + 2), "fiu", 8),
            "initial_p": ((K, N + 2), "fiu", 8), "start_q": ((3, K, N + 2), "fiu", 8),
            "start_p": ((K, N + 2), "fiu", 8), "scenario_json": ((1,), "U", 4 * _MAX_SCENARIO_JSON)}


def _max_elements() -> int:
    """The most elements an array of any valid scenario's result has: q at K = 64, N = 100,000."""
    from tpc.model.scenario import MAX_SLOTS, MAX_UAVS

    return 3 * MAX_UAVS * (MAX_SLOTS + 2)


def result_file_limit_bytes(scenario: Scenario | None) -> int:
    """The largest result.npz read: room for q, p and the four initial / start arrays of the
    scenario's shape (float64; of the largest valid scenario without one), the scenario record,
    and zip overhead."""
    elements = (4 * scenario.K * (scenario.N + 2)) if scenario is not None else 4 * _max_elements() // 3
    return 8 * elements * 3 + 4 * _MAX_SCENARIO_JSON + 2**20


def read_result_arrays(path: str | Path, keys: tuple[str, ...] = ("q", "p"),
                       scenario: Scenario | None = None) -> dict[str, np.ndarray]:
    """The arrays ``keys`` (``q`` and ``p`` are required) of a ``result.npz``, or of a result
    folder, never unpickling and bounded: the file's size against :func:`result_file_limit_bytes`,
    and each array's .npy header (shape, dtype) checked BEFORE its data is inflated, which is then
    read only up to the declared size. With ``scenario`` the shapes must be the scenario's (a
    deflate bomb or a header declaring 48 TB is refused from its header); without, within the
    model's limits (K <= 64, N <= 100,000). Keys other than q and p that the file lacks are left
    out. :class:`InputError` (one line saying what is wrong with the file) otherwise."""
    path = result_npz_path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
        size = path.stat().st_size
    except OSError as exc:
        raise InputError(f"result file '{path}': cannot be read ({exc.strerror or exc})") from None
    if head.startswith(_NPY_MAGIC):
        raise InputError(f"result file '{path}': is a single .npy array, not an .npz archive "
                         "with arrays 'q' and 'p'")
    if not head.startswith(ZIP_MAGIC):
        raise InputError(f"result file '{path}': is not an .npz archive (no zip signature"
                         f"{'; it is empty' if not head else ''}); expected arrays 'q' and 'p' as written by tpc solve")
    limit = result_file_limit_bytes(scenario)
    if size > limit:
        what = f"this scenario (K={scenario.K}, N={scenario.N})" if scenario is not None else "any valid scenario"
        raise InputError(f"result file '{path}': is {size} bytes, more than a result of {what} can be ({limit} bytes)")
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"result file '{path}': is a truncated or damaged .npz archive "
                         f"({_one_line(exc)})") from None
    with zf:
        members = {info.filename[:-4]: info for info in zf.infolist() if info.filename.endswith(".npy")}
        missing = [key for key in ("q", "p") if key not in members]
        if missing:
            raise InputError(f"result file '{path}': has no array '{missing[0]}' "
                             f"(found: {', '.join(sorted(members)) or 'nothing'})")
        rules = _shapes(scenario)
        arrays = {}
        for key in (k for k in keys if k in members):
            shape, kinds, itemsize = rules.get(key, (None, "fiub", 8))
            arrays[key] = _read_member(path, zf, members[key], key, shape, kinds, itemsize, scenario)
    return arrays


def _read_member(path: Path, zf: zipfile.ZipFile, info: zipfile.ZipInfo, key: str, shape: tuple[int, ...] | None,
                 kinds: str, max_itemsize: int, scenario: Scenario | None) -> np.ndarray:
    fmt = np.lib.format
    where = f"result file '{path}': array '{key}'"
    try:
        with zf.open(info) as fh:
            version = fmt.read_magic(fh)
            if version == (1, 0):
                got, fortran, dtype = fmt.read_array_header_1_0(fh, max_header_size=_MAX_NPY_HEADER)
            elif version in ((2, 0), (3, 0)):
                got, fortran, dtype = fmt.read_array_header_2_0(fh, max_header_size=_MAX_NPY_HEADER)
            else:
                raise ValueError(f"unsupported .npy format version {version}")
            got = tuple(int(n) for n in got)
            if dtype.hasobject:
                raise InputError(f"{where} holds Python objects (dtype object), which are never unpickled; "
                                 "store numbers")
            if dtype.kind not in kinds or dtype.itemsize > max_itemsize:
                raise InputError(f"{where} has dtype {dtype} with shape {got} (non-numeric); it must hold real numbers")
            count = int(np.prod(got, dtype=object)) if got else 1
            if shape is not None and got != shape:
                K, N = scenario.K, scenario.N
                symbolic = (f"(3, K, N+2) with K={K}, N={N}" if len(shape) == 3 else f"(K, N+2) with K={K}, N={N}"
                            if len(shape) == 2 else "one string")
                raise InputError(f"{where} must be a finite real array of shape {shape} = {symbolic}; "
                                 f"got shape {got}")
            if shape is None and count > _max_elements():
                raise InputError(f"{where} declares shape {got}, more elements than a result of any valid "
                                 f"scenario has ({_max_elements()})")
            nbytes = count * dtype.itemsize
            data = fh.read(nbytes)
            if len(data) != nbytes or fh.read(1):
                raise EOFError(f"{len(data)} of {nbytes} data bytes" if len(data) != nbytes else "trailing data")
    except InputError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, RuntimeError, NotImplementedError,
            SyntaxError, TypeError) as exc:
        raise InputError(f"{where} is truncated or damaged ({_one_line(exc)})") from None
    return np.frombuffer(data, dtype=dtype).reshape(got, order="F" if fortran else "C").copy()


def check_file(scenario: Scenario, path: str | Path, *, tol: float = 1e-6) -> CheckReport:
    """Load ``q`` and ``p`` from a ``result.npz`` or a result folder (bounded, no pickles:
    :func:`read_result_arrays`) and :func:`check` them. When the file records the scenario it was
    computed for and that is not ``scenario``, the report carries a warning naming the fields
    that differ (:func:`scenario_mismatch`)."""
    arrays = read_result_with_record(path, scenario)
    try:
        report = check(scenario, arrays["q"], arrays["p"], tol=tol)
    except InputError as exc:
        raise InputError(f"result file '{result_npz_path(path)}': {exc}") from None
    notes = scenario_mismatch(scenario, arrays.get("scenario_json"))
    return dataclasses.replace(report, warnings=tuple(notes)) if notes else report


def read_result_with_record(path: str | Path, scenario: Scenario) -> dict[str, np.ndarray]:
    """``q``, ``p`` and, when the file has a readable one, ``scenario_json`` (the scenario the
    result was computed for) of a result file (:func:`read_result_arrays`, shapes of
    ``scenario``). A damaged record is left out (no warning then, never a false verdict); a
    damaged ``q`` or ``p`` is an InputError."""
    try:
        return read_result_arrays(path, ("q", "p", "scenario_json"), scenario=scenario)
    except InputError as exc:
        if "scenario_json" not in str(exc):
            raise
        return read_result_arrays(path, scenario=scenario)


def scenario_mismatch(scenario: Scenario, recorded: np.ndarray | None) -> list[str]:
    """[a warning] if the result's recorded scenario (its ``scenario_json`` array) differs from
    ``scenario`` or cannot be read, else [] (also when there is no record): what ``tpc check``,
    ``tpc export`` and ``tpc plot`` print."""
    if recorded is None:
        return []
    theirs = _recorded_scenario(recorded)
    if isinstance(theirs, str):
        return [theirs]
    differ = recorded_scenario_differs(scenario, recorded)
    return [] if differ is None else [differ]


def _recorded_scenario(recorded: np.ndarray) -> dict | str:
    """The recorded scenario as a dict, or a warning saying why it cannot be read."""
    from tpc.core.durable import parse_json

    text = str(recorded.ravel()[0]) if recorded.size else ""
    try:
        theirs = parse_json(text)
    except ValueError as exc:
        why = "is nested too deeply" if "nested too deeply" in str(exc) else "is not valid JSON"
        return f"the result's scenario record {why}; cannot tell which scenario it was made for"
    if not isinstance(theirs, dict):
        return "the result's scenario record is not a table; cannot tell which scenario it was made for"
    return theirs


def recorded_scenario_differs(scenario: Scenario, recorded: np.ndarray | None) -> str | None:
    """One line naming the fields in which ``scenario`` differs from the readable recorded
    scenario ``recorded`` (a result's ``scenario_json``); None when they agree or there is no
    readable record."""
    theirs = None if recorded is None else _recorded_scenario(recorded)
    if not isinstance(theirs, dict):
        return None
    import hashlib

    ours = json.loads(scenario_json(scenario))
    differ = sorted(k for k in set(ours) | set(theirs) if ours.get(k) != theirs.get(k))
    if not differ:
        return None
    text = str(recorded.ravel()[0])
    fp = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
    return (f"the result was computed for another scenario (fingerprint {fp}, this one "
            f"{scenario_fingerprint(scenario)}): {', '.join(str(k) for k in differ[:6])}"
            f"{' ...' if len(differ) > 6 else ''} differ")


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
