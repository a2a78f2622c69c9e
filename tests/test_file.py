"""tpc.certify.file: certificate.json, its payload, the atomic write beside a result that replaces
only the package's own certificate, the bounded read and the lines tpc check prints."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from tests.helpers import hover_at_start, tiny
from tpc.certify.file import (CERTIFICATE_JSON, certificate_lines, certificate_payload, is_certificate,
                              read_certificate, trajectory_fingerprint, write_certificate)
from tpc.certify.powers import certify_powers
from tpc.certify.trajectories import sbar_upper_bound
from tpc.core.errors import InputError, OutputError

SC = tiny(K=1, N=4)
Q, P = hover_at_start(SC)


@pytest.fixture(scope="module")
def payload():
    power = certify_powers(SC, Q, P, tol=1e-3)
    bound = sbar_upper_bound(SC, q=Q, p=P, tol=1e-2, time_limit_s=None)
    return certificate_payload(SC, Q, P, power, bound, time_limit_s=None, bound_time_limit_s=60.0)


def test_the_fingerprint_is_of_the_values_not_their_type():
    a = trajectory_fingerprint(Q, P)
    assert len(a) == 16 and int(a, 16) >= 0 and a == trajectory_fingerprint(Q.copy(), P.copy())
    assert trajectory_fingerprint(Q.astype(np.float32), P) == a  # the float64 values count
    assert trajectory_fingerprint(np.asfortranarray(Q), P) == a  # not the memory order
    moved = Q.copy()
    moved[0, 0, 2] += 1e-9
    assert trajectory_fingerprint(moved, P) != a and trajectory_fingerprint(Q, P * 0.5) != a


def test_the_payload_is_plain_json_naming_what_it_certifies(payload):
    text = json.dumps(payload, allow_nan=False)
    data = json.loads(text)
    assert is_certificate(data) and data["schema_version"] == 1
    assert data["trajectory_fingerprint"] == trajectory_fingerprint(Q, P) and data["scenario_fingerprint"]
    assert data["powers"]["slots"] == SC.N and data["sbar_bound"]["upper_bps_hz"] >= data["sbar_bound"]["achieved_bps_hz"]
    assert data["time_limit_s"] is None and data["bound_time_limit_s"] == 60.0
    assert not is_certificate({"kind": "tpc-certificate"}) and not is_certificate([1]) and not is_certificate(None)


def test_write_then_read_beside_the_result(tmp_path, payload):
    path = write_certificate(tmp_path, payload)
    assert path == tmp_path / CERTIFICATE_JSON and sorted(os.listdir(tmp_path)) == [CERTIFICATE_JSON]
    assert read_certificate(tmp_path / "result.npz") == json.loads(json.dumps(payload))
    again = dict(payload, time_limit_s=5.0)
    write_certificate(tmp_path, again)  # its own certificate is replaced
    assert read_certificate(tmp_path / "result.npz")["time_limit_s"] == 5.0
    assert read_certificate(tmp_path / "elsewhere" / "result.npz") is None


@pytest.mark.parametrize("what", ["foreign json", "not json", "a folder", "a symlink"])
def test_what_is_not_a_certificate_is_never_replaced(tmp_path, payload, what):
    path = tmp_path / CERTIFICATE_JSON
    if what == "foreign json":
        path.write_text('{"kind": "someone else"}')
    elif what == "not json":
        path.write_text("notes")
    elif what == "a folder":
        path.mkdir()
    else:
        (tmp_path / "target").write_text("x")
        path.symlink_to(tmp_path / "target")
    before = None if path.is_dir() else path.read_bytes()
    with pytest.raises(OutputError) as err:
        write_certificate(tmp_path, payload)
    assert f"'{path}'" in str(err.value) and "\n" not in str(err.value)
    assert (path.is_dir() if before is None else path.read_bytes() == before)


@pytest.mark.parametrize("text, says", [("{broken", "cannot be read"), ('{"kind": "x", "schema_version": 1}',
                                                                          "is not a tpc certificate")])
def test_a_certificate_that_cannot_be_read_is_one_line_bad_input(tmp_path, text, says):
    (tmp_path / CERTIFICATE_JSON).write_text(text)
    with pytest.raises(InputError, match=says) as err:
        read_certificate(tmp_path / "result.npz")
    assert CERTIFICATE_JSON in str(err.value) and "\n" not in str(err.value)


def test_the_lines_say_the_numbers_or_that_the_certificate_is_stale(payload):
    data = json.loads(json.dumps(payload))
    lines = certificate_lines(data, Q, P)
    pw = data["powers"]
    assert len(lines) == 2 and all(line.startswith("certificate: ") for line in lines)
    assert f"returned {pw['objective_returned_bps_hz']:.4f}" in lines[0]
    assert f"{pw['slots_within_tol']} of {pw['slots']} slots within tolerance" in lines[0]
    assert f"upper bound on the objective over every trajectory {data['sbar_bound']['upper_bps_hz']:.4f}" in lines[1]
    assert certificate_lines(data, Q, P * 0.5) == [
        "certificate: STALE, it was computed for another trajectory (rerun tpc certify)"]
    assert certificate_lines(dict(data, sbar_bound=None)) == lines[:1]
    assert certificate_lines({"powers": {"tol": 1}}) == ["certificate: unreadable fields (written by another version?)"]
