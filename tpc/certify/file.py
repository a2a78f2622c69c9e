"""``certificate.json`` (:mod:`tpc.certify`): its payload, the atomic write beside a result, the
bounded read and the lines ``tpc check`` prints."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from tpc.certify.powers import PowerCertificate
from tpc.certify.trajectories import SbarBound
from tpc.core.errors import InputError
from tpc.model.scenario import Scenario


CERTIFICATE_JSON = "certificate.json"
CERTIFICATE_KIND = "tpc-certificate"
CERTIFICATE_VERSION = 1


def trajectory_fingerprint(q: np.ndarray, p: np.ndarray) -> str:
    """16 hex digits of SHA-256 over the float64 bytes of q and p: which trajectory a certificate is of."""
    import hashlib

    h = hashlib.sha256()
    for a in (q, p):
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]


def certificate_payload(scenario: Scenario, q: np.ndarray, p: np.ndarray, power: PowerCertificate,
                        bound: SbarBound | None, *, time_limit_s: float | None,
                        bound_time_limit_s: float | None) -> dict[str, Any]:
    """The content of ``certificate.json`` (plain JSON values)."""
    from tpc.io.result_file import scenario_fingerprint
    from tpc.core.durable import jsonable

    return jsonable({
        "kind": CERTIFICATE_KIND,
        "schema_version": CERTIFICATE_VERSION,
        "scenario_fingerprint": scenario_fingerprint(scenario),
        "trajectory_fingerprint": trajectory_fingerprint(q, p),
        "time_limit_s": time_limit_s,
        "bound_time_limit_s": bound_time_limit_s,
        "powers": power.to_dict(),
        "sbar_bound": None if bound is None else bound.to_dict(),
    })


def is_certificate(data: Any) -> bool:
    """``data`` (read JSON) is a certificate this package wrote."""
    return isinstance(data, dict) and data.get("kind") == CERTIFICATE_KIND and isinstance(data.get("schema_version"), int)


def write_certificate(folder: Path, payload: dict[str, Any]) -> Path:
    """Write ``folder/certificate.json`` atomically; an existing file there is replaced only when it
    is a certificate of this package (OutputError otherwise)."""
    import json
    from tpc.core.errors import OutputError
    from tpc.core.durable import read_json, write_text_atomic

    path = Path(folder) / CERTIFICATE_JSON
    if os.path.lexists(path):
        if path.is_symlink() or not path.is_file():
            raise OutputError(f"certificate file '{path}': exists and is not a regular file; tpc replaces only its "
                              "own certificate.json")
        try:
            ours = is_certificate(read_json(path))
        except (OSError, ValueError):
            ours = False
        if not ours:
            raise OutputError(f"certificate file '{path}': exists and is not a tpc certificate; move it away first")
    try:
        return write_text_atomic(path, json.dumps(payload, indent=2, allow_nan=False) + "\n")
    except OSError as exc:
        raise OutputError(f"certificate file '{path}': cannot be written ({exc.strerror or exc}); nothing was "
                          "written") from None


def read_certificate(npz: Path) -> dict[str, Any] | None:
    """``certificate.json`` beside ``npz`` (None when there is none); InputError if it cannot be read
    or is not a tpc certificate."""
    from tpc.core.durable import read_json

    path = Path(npz).parent / CERTIFICATE_JSON
    if not path.is_file():
        return None
    try:
        data = read_json(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"certificate file '{path}': cannot be read ({str(exc).splitlines()[0] if str(exc) else 'not JSON'})") from None
    if not is_certificate(data):
        raise InputError(f"certificate file '{path}': is not a tpc certificate")
    return data


def certificate_lines(data: dict[str, Any], q: np.ndarray | None = None, p: np.ndarray | None = None) -> list[str]:
    """Human-readable lines of a certificate (``tpc certify`` and ``tpc check``); with q and p, a
    line saying whether it is this trajectory's."""
    out = []
    if q is not None and p is not None and data.get("trajectory_fingerprint") != trajectory_fingerprint(q, p):
        out.append("certificate: STALE, it was computed for another trajectory (rerun tpc certify)")
        return out
    pw = data.get("powers") or {}
    try:
        out.append(
            f"certificate: powers ({pw['objective']['kind']}, tol {pw['tol']:g} {pw['tol_kind']}): returned "
            f"{pw['objective_returned_bps_hz']:.4f}, per-slot global optimum <= {pw['objective_upper_bps_hz']:.4f} "
            f"bit/s/Hz (best found {pw['objective_best_bps_hz']:.4f}); {pw['slots_within_tol']} of {pw['slots']} "
            f"slots within tolerance, largest slot gap {pw['largest_slot_gap_bps_hz']:.3g}; "
            f"{pw['time_s']:.2f} s, limited by {pw['limited_by']}")
        sb = data.get("sbar_bound")
        if sb:
            gap = "n/a" if sb.get("gap") is None else f"{100 * sb['gap']:.1f}%"
            out.append(f"certificate: upper bound on the objective over every trajectory {sb['upper_bps_hz']:.4f} "
                       f"bit/s/Hz (reach-set relaxation), gap {gap} to the returned "
                       f"{sb['achieved_bps_hz']:.4f}; {sb['time_s']:.1f} s, limited by {sb['limited_by']} "
                       f"(loosest reach set: slot {sb['widest_instance_slot']})")
    except (KeyError, TypeError, ValueError):
        out.append("certificate: unreadable fields (written by another version?)")
    return out


