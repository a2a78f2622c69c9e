"""The exact checker (tpc/model/checker.py): one trajectory per kind of violation, input errors."""

from __future__ import annotations

import io
import json
import math
import zipfile

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from helpers import CHECK_TOL, hover_at_start, seed_k4, tiny
from tpc.model import rates as model
from tpc.model.checker import CLEARANCE_KEY, RESIDUAL_KEYS, CheckReport, check, require_feasible, segment_clearance_m
from tpc.core.errors import CheckFailedError, InputError
from tpc.io.result_file import check_file

SQRT3_2 = math.sqrt(3.0) / 2.0


def flagged(report: CheckReport) -> set[str]:
    """Items the report fails, cross-checked between failures(), the residuals and ok."""
    items = set(report.failed_items())
    lines = report.failures()
    assert len(lines) == len(items)
    assert {line.split(":")[0] for line in lines} == items
    assert all("\n" not in line for line in lines)
    assert report.ok == (not items)
    return items


# ---- feasible ----------------------------------------------------------------------------------

def test_hover_at_start_passes():
    sc = tiny(K=3, N=5)
    q, p = hover_at_start(sc)
    r = check(sc, q, p)
    assert r.ok and flagged(r) == set()
    assert r.failures() == []
    assert r.min_separation_m == pytest.approx(100.0)
    assert r.continuous_clearance_m == pytest.approx(100.0)
    assert r.continuous_clearance_required_m == pytest.approx(SQRT3_2 * 20.0)
    assert r.residuals["endpoints"] == 0.0
    assert set(r.residuals) == set(RESIDUAL_KEYS)
    assert r.worst_violation == max(r.residuals.values())
    assert r.rates_bps_hz.shape == (3, 5) and r.sum_rate_bps_hz.shape == (5,)
    np.testing.assert_allclose(r.sum_rate_bps_hz, model.sum_rate_bps_hz(sc, q[:, :, 1:6], p[:, 1:6]))
    assert r.average_sum_rate_bps_hz == pytest.approx(float(np.mean(r.sum_rate_bps_hz)))
    require_feasible(r, "hover")  # no raise


def test_seed_k4_hover_report_is_json_and_table():
    sc = seed_k4()
    q, p = hover_at_start(sc, power_w=1.0)
    r = check(sc, q, p)
    assert r.ok
    assert r.min_separation_m == pytest.approx(30.0)
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["ok"] is True and len(d["sum_rate_bps_hz"]) == 321
    table = r.format_table()
    lines = table.splitlines()
    assert len(lines) == len(RESIDUAL_KEYS) + 3  # header, one per constraint, clearance, summary
    for key, line in zip(RESIDUAL_KEYS, lines[1:]):
        assert line.startswith(key) and line.endswith("ok"), line
    assert lines[-2].startswith(CLEARANCE_KEY) and " ok (required" in lines[-2]
    assert "FEASIBLE" in table


def test_single_uav_has_no_pairs():
    sc = tiny(K=1, N=3)
    q, p = hover_at_start(sc)
    r = check(sc, q, p)
    assert r.ok
    assert r.min_separation_m == math.inf and r.continuous_clearance_m == math.inf
    assert r.residuals["separation"] == -math.inf
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d["min_separation_m"] is None and d["residuals"]["separation"] is None
    assert "vacuous" in r.format_table()


def test_inputs_not_modified():
    sc = tiny()
    q, p = hover_at_start(sc)
    q0, p0 = q.copy(), p.copy()
    check(sc, q, p)
    np.testing.assert_array_equal(q, q0)
    np.testing.assert_array_equal(p, p0)


def test_integer_arrays_accepted():
    sc = tiny(K=2, N=2)
    q, p = hover_at_start(sc)
    assert check(sc, q.astype(np.int64), np.zeros(p.shape, dtype=np.int32)).ok


# ---- one violation at a time -------------------------------------------------------------------

def _single(sc, q, p, item: str) -> CheckReport:
    r = check(sc, q, p)
    assert flagged(r) == {item}, r.failures()
    assert r.residuals.get(item, 0.0) > CHECK_TOL or item == CLEARANCE_KEY
    with pytest.raises(CheckFailedError) as info:
        require_feasible(r, "unit-test stage")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("unit-test stage:") and item in msg
    return r


def test_altitude_below():
    sc = tiny(K=2, N=1, z=100.0)
    q, p = hover_at_start(sc)
    q[2, 1, 1] = 99.0  # 1 m below H_min: within one vertical step
    r = _single(sc, q, p, "altitude")
    assert r.residuals["altitude"] == pytest.approx(1.0 / 200.0)
    assert "UAV 2 at slot 1" in r.failures()[0]  # UAVs are numbered 1..K in messages


def test_altitude_above():
    sc = tiny(K=2, N=3, z=200.0)
    q, p = hover_at_start(sc)
    q[2, 0, 2] = 201.0
    q[2, 0, 1] = 200.5
    q[2, 0, 3] = 200.5
    r = _single(sc, q, p, "altitude")
    assert "UAV 1 at slot 2" in r.failures()[0]


def test_altitude_just_within_tolerance_passes():
    sc = tiny(K=2, N=1, z=100.0)
    q, p = hover_at_start(sc)
    q[2, 0, 1] = 100.0 - 0.5e-6 * 200.0  # relative violation 5e-7 < 1e-6
    assert check(sc, q, p).ok
    q[2, 0, 1] = 100.0 - 2e-6 * 200.0
    assert flagged(check(sc, q, p)) == {"altitude"}


def test_level_speed():
    sc = tiny(K=2, N=1)
    q, p = hover_at_start(sc)
    q[1, 0, 1] += 1.5 * sc.v_level_mps * sc.slot_s
    r = _single(sc, q, p, "speed_level")
    assert r.residuals["speed_level"] == pytest.approx(0.5, rel=1e-12)


def test_level_speed_at_limit_diagonal_passes():
    sc = tiny(K=2, N=1)
    q, p = hover_at_start(sc)
    step = sc.v_level_mps * sc.slot_s / math.sqrt(2.0)
    q[0, 0, 1] += step
    q[1, 0, 1] += step
    assert check(sc, q, p).ok


def test_vertical_speed_up():
    sc = tiny(K=2, N=3, v_ascend_mps=5.0, v_descend_mps=5.0)
    q, p = hover_at_start(sc)
    up = sc.v_ascend_mps * sc.slot_s
    q[2, 1, 1:4] += [1.5 * up, 0.75 * up, 0.0]  # fast climb, two slow descents
    r = _single(sc, q, p, "speed_vertical")
    assert r.residuals["speed_vertical"] == pytest.approx(0.5, rel=1e-9)
    assert "ascent" in r.failures()[0] and "UAV 2 from slot 0 to 1" in r.failures()[0]


def test_vertical_speed_down():
    sc = tiny(K=2, N=3, v_ascend_mps=5.0, v_descend_mps=2.0)
    q, p = hover_at_start(sc)
    down = sc.v_descend_mps * sc.slot_s
    q[2, 0, 1:4] -= [1.8 * down, 0.9 * down, 0.0]  # fast descent (1.8 V_D T_s < V_A T_s), slow climb
    r = _single(sc, q, p, "speed_vertical")
    assert r.residuals["speed_vertical"] == pytest.approx(0.8, rel=1e-9)
    assert "descent" in r.failures()[0]
    # the same profile flown upwards is within V_A: the two limits are not mixed up
    q2, _ = hover_at_start(sc)
    q2[2, 0, 1:4] += [1.8 * down, 0.9 * down, 0.0]
    assert check(sc, q2, p).ok


def test_separation():
    sc = tiny(K=2, N=1, spacing=25.0)
    q, p = hover_at_start(sc)
    q[0, 1, 1] -= 6.0  # 19 m from UAV 1 (q[:, 0]); the segment stays >= 19 m > (sqrt 3/2) 20 m
    r = _single(sc, q, p, "separation")
    assert r.min_separation_m == pytest.approx(19.0)
    assert r.residuals["separation"] == pytest.approx(1.0 / 20.0)
    assert r.continuous_clearance_m == pytest.approx(19.0)
    assert "UAVs 1 and 2 at slot 1" in r.failures()[0]


@pytest.mark.parametrize("value, rel", [(1.5, 0.5), (-0.1, 0.1)])
def test_power(value, rel):
    sc = tiny(K=2, N=2)
    q, p = hover_at_start(sc)
    p[1, 2] = value
    r = _single(sc, q, p, "power")
    assert r.residuals["power"] == pytest.approx(rel)
    assert "UAV 2 at slot 2" in r.failures()[0]


def test_power_at_fixed_slots_not_checked():
    sc = tiny(K=2, N=2)
    q, p = hover_at_start(sc)
    p[:, 0] = 7.0
    p[:, -1] = -3.0
    assert check(sc, q, p).ok


@pytest.mark.parametrize("slot", [0, -1])
def test_endpoints_moved(slot):
    sc = tiny(K=2, N=2)
    q, p = hover_at_start(sc)
    q[:, 1, slot] += [0.6, 0.0, 0.8]  # 1 m off the start, still within one step of slot 1 / N
    r = _single(sc, q, p, "endpoints")
    assert r.residuals["endpoints"] == pytest.approx(1.0 / 20.0)
    assert f"slot {0 if slot == 0 else 3}" in r.failures()[0]


def _swap(sc) -> tuple[np.ndarray, np.ndarray]:
    """Two UAVs 30 m apart in x swap places at slot 1 and swap back at slot 2 (N = 1)."""
    q, p = hover_at_start(sc)
    q[:, 0, 1], q[:, 1, 1] = q[:, 1, 0], q[:, 0, 0]
    return q, p


def test_continuous_clearance_swap_above_bound_is_reported():
    """Slot samples are >= d_min apart, but the UAVs fly through each other; with slot_s above
    the (6.2) bound no clearance is guaranteed (required 0), so the verdict stays feasible and
    the report exposes the zero clearance."""
    sc = tiny(K=2, N=1, spacing=30.0, slot_s=2.0, allow_slot_above_bound=True)
    q, p = _swap(sc)
    r = check(sc, q, p)
    assert all(v <= CHECK_TOL for v in r.residuals.values())  # slot-wise feasible
    assert r.min_separation_m == pytest.approx(30.0)
    assert r.continuous_clearance_m == pytest.approx(0.0, abs=1e-12)
    assert r.continuous_clearance_required_m == 0.0
    assert r.ok and flagged(r) == set()
    assert "between slots 0 and 1 at fraction 0.500" in r.locations[CLEARANCE_KEY]


def test_continuous_clearance_swap_within_bound_is_flagged():
    """Within the bound the same swap breaks the level speed limit and the clearance item."""
    sc = tiny(K=2, N=1, spacing=30.0)
    q, p = _swap(sc)
    r = check(sc, q, p)
    assert flagged(r) == {"speed_level", CLEARANCE_KEY}
    assert r.continuous_clearance_required_m == pytest.approx(SQRT3_2 * 20.0)
    line = [f for f in r.failures() if f.startswith(CLEARANCE_KEY)][0]
    assert "UAVs 1 and 2" in line and "required" in line
    with pytest.raises(CheckFailedError):
        require_feasible(r, "swap")


def test_tight_case_within_bound_passes():
    """The extreme case of (6.2): both UAVs at d_min, moving apart/together at full speed in
    opposite directions (relative displacement exactly d_min): clearance exactly (sqrt 3/2) d_min,
    and the checker accepts it."""
    sc0 = tiny(K=2, N=1)
    T, VL, VA, VD, d = sc0.slot_s, sc0.v_level_mps, sc0.v_ascend_mps, sc0.v_descend_mps, sc0.d_min_m
    m_j = np.array([-VL * T, 0.0, -VD * T])
    m_k = np.array([VL * T, 0.0, VA * T])
    delta = m_k - m_j
    assert np.linalg.norm(delta) == pytest.approx(d, rel=1e-12)
    r0 = -delta / 2 + np.array([0.0, SQRT3_2 * d, 0.0])  # |r0| = |r0 + delta| = d
    qj0 = np.array([0.0, 0.0, 150.0])
    sc = tiny(K=2, N=1, uav_start_m=[qj0.tolist(), (qj0 + r0).tolist()])
    q, p = hover_at_start(sc)
    q[:, 0, 1] += m_j
    q[:, 1, 1] += m_k
    r = check(sc, q, p)
    assert r.ok, r.failures()
    assert r.continuous_clearance_m == pytest.approx(SQRT3_2 * d, rel=1e-12)
    assert r.min_separation_m == pytest.approx(d, rel=1e-12)
    assert r.residuals["speed_level"] == pytest.approx(0.0, abs=1e-12)
    assert r.residuals["speed_vertical"] == pytest.approx(0.0, abs=1e-12)


# ---- segment formula ---------------------------------------------------------------------------

vec = hnp.arrays(float, 3, elements=st.floats(-100.0, 100.0))


@given(vec, vec)
def test_segment_clearance_matches_dense_sampling(r0, r1):
    """Property: the closed form is the minimum of |r0 + s (r1 - r0)| over s in [0, 1]: no
    sample is below it, and dense sampling comes within the sampling resolution of it."""
    got = float(segment_clearance_m(r0, r1))
    s = np.linspace(0.0, 1.0, 20001)
    sampled = np.linalg.norm(r0[:, None] + s[None, :] * (r1 - r0)[:, None], axis=0)
    assert got <= sampled.min() + 1e-9
    assert sampled.min() - got <= np.linalg.norm(r1 - r0) / 20000 + 1e-9
    assert got <= min(np.linalg.norm(r0), np.linalg.norm(r1)) + 1e-12


def test_segment_clearance_shapes_and_degenerate():
    assert segment_clearance_m([3.0, 4.0, 0.0], [3.0, 4.0, 0.0]) == pytest.approx(5.0)
    assert segment_clearance_m([-1.0, 1.0, 0.0], [1.0, 1.0, 0.0]) == pytest.approx(1.0)
    assert segment_clearance_m([1.0, 0.0, 0.0], [2.0, 0.0, 0.0]) == pytest.approx(1.0)
    r0 = np.array([[-1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])  # [3, 2]
    r1 = np.array([[1.0, 2.0], [1.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(segment_clearance_m(r0, r1), [1.0, 1.0])


# ---- input errors ------------------------------------------------------------------------------

def _input_error(fn, *needles) -> str:
    with pytest.raises(InputError) as info:
        fn()
    msg = str(info.value)
    assert "\n" not in msg
    for needle in needles:
        assert needle in msg, msg
    return msg


@pytest.mark.parametrize("which, shape", [("q", (3, 2, 5)), ("q", (2, 2, 6)), ("q", (3, 2)),
                                          ("p", (2, 5)), ("p", (3, 6)), ("p", (2,))])
def test_wrong_shape(which, shape):
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    arrays = {"q": q, "p": p}
    arrays[which] = np.zeros(shape)
    expected = "(3, 2, 6)" if which == "q" else "(2, 6)"
    _input_error(lambda: check(sc, arrays["q"], arrays["p"]), f"'{which}'", expected,
                 f"got shape {shape}", "K=2, N=4")


@pytest.mark.parametrize("which, bad", [("q", math.nan), ("q", math.inf), ("p", -math.inf), ("p", math.nan)])
def test_non_finite(which, bad):
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    (q if which == "q" else p)[(0,) * (3 if which == "q" else 2)] = bad
    _input_error(lambda: check(sc, q, p), f"'{which}'", "NaN/inf", "(0, 0")


@pytest.mark.parametrize("value", [np.full((2, 6), "a"), np.full((2, 6), True),
                                   np.full((2, 6), 1 + 1j), np.full((2, 6), None, dtype=object)])
def test_non_numeric_dtype(value):
    sc = tiny(K=2, N=4)
    q, _ = hover_at_start(sc)
    _input_error(lambda: check(sc, q, value), "'p'", "non-numeric", "(2, 6)")


def test_ragged_list():
    sc = tiny(K=2, N=4)
    _, p = hover_at_start(sc)
    _input_error(lambda: check(sc, [[1.0], [1.0, 2.0]], p), "'q'", "(3, 2, 6)")


def test_bad_tol():
    sc = tiny()
    q, p = hover_at_start(sc)
    for tol in (-1.0, math.nan, "1e-6"):
        _input_error(lambda: check(sc, q, p, tol=tol), "tol")


def test_check_file_round_trip(tmp_path):
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    path = tmp_path / "result.npz"
    np.savez(path, q=q, p=p, extra=np.arange(3))
    r = check_file(sc, path)
    assert r.ok and r.average_sum_rate_bps_hz == check(sc, q, p).average_sum_rate_bps_hz


def test_check_file_missing(tmp_path):
    _input_error(lambda: check_file(tiny(), tmp_path / "nope.npz"), "nope.npz", "does not exist")


@pytest.mark.parametrize("missing", ["q", "p"])
def test_check_file_missing_key(tmp_path, missing):
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    arrays = {"q": q, "p": p}
    arrays.pop(missing)
    path = tmp_path / "result.npz"
    np.savez(path, **arrays)
    _input_error(lambda: check_file(sc, path), f"'{missing}'", "result.npz")


def test_check_file_not_npz(tmp_path):
    """Issue 13 item 10: a text file is "not an .npz archive" (not NumPy's allow_pickle hint), a
    cut-off zip is "truncated or damaged"."""
    path = tmp_path / "result.npz"
    path.write_text("q = 1\n", encoding="utf-8")
    msg = _input_error(lambda: check_file(tiny(), path), "result.npz", "not an .npz archive")
    assert "pickle" not in msg
    path.write_bytes(b"PK\x03\x04 truncated zip")
    _input_error(lambda: check_file(tiny(), path), "result.npz", "truncated or damaged")
    path.write_bytes(b"")
    _input_error(lambda: check_file(tiny(), path), "empty")


def test_check_file_truncated_messages_never_blame_pickle(tmp_path):
    """Issue 13 item 10: a result.npz cut short anywhere, or with a damaged member, is reported as
    truncated or damaged, never as "cannot be loaded without pickle"."""
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    good = tmp_path / "good.npz"
    np.savez(good, q=q, p=p)
    raw = good.read_bytes()
    member = tmp_path / "member.npz"  # a valid zip whose q.npy is cut in half
    buf = io.BytesIO()
    np.save(buf, q)
    with zipfile.ZipFile(member, "w") as zf:
        zf.writestr("q.npy", buf.getvalue()[: len(buf.getvalue()) // 2])
        zf.writestr("p.npy", buf.getvalue())
    crc = bytearray(raw)
    crc[200:204] = b"xxxx"  # inside q.npy's data: the CRC check fails
    (tmp_path / "crc.npz").write_bytes(bytes(crc))
    cases = [member, tmp_path / "crc.npz"]
    for cut in (len(raw) // 3, len(raw) // 2, len(raw) - 10):
        cases.append(tmp_path / f"cut{cut}.npz")
        cases[-1].write_bytes(raw[:cut])
    for path in cases:
        msg = _input_error(lambda: check_file(sc, path), path.name)
        assert ("truncated" in msg or "damaged" in msg) and "pickle" not in msg, msg


def test_check_accepts_a_result_folder(tmp_path):
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    np.savez(tmp_path / "result.npz", q=q, p=p)
    assert check_file(sc, tmp_path).ok
    (tmp_path / "empty").mkdir()
    _input_error(lambda: check_file(sc, tmp_path / "empty"), "result folder", "has no result.npz")


def test_check_file_single_npy(tmp_path):
    path = tmp_path / "q.npy"
    np.save(path, np.zeros(3))
    _input_error(lambda: check_file(tiny(), path), "q.npy", "not an .npz")


def test_check_file_object_array(tmp_path):
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    path = tmp_path / "result.npz"
    np.savez(path, q=q, p=np.array([{"evil": 1}] * 6 * 2, dtype=object).reshape(2, 6))
    _input_error(lambda: check_file(sc, path), "'p'", "pickle")


def test_check_file_bad_shape_names_file(tmp_path):
    sc = tiny(K=2, N=4)
    q, p = hover_at_start(sc)
    path = tmp_path / "result.npz"
    np.savez(path, q=q[:, :, :-1], p=p)
    _input_error(lambda: check_file(sc, path), "result.npz", "'q'", "(3, 2, 6)", "(3, 2, 5)")
