"""Result files read back (tpc.io.result_file): the bounded npz reader refuses malformed, pickled,
huge-header and deflate-bomb files in one line before allocating, coordinates that would overflow,
and ``tpc check`` warns when the result was computed for another scenario."""

from __future__ import annotations

import struct
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tests.helpers import HOSTILE_SMALL as SMALL
from tests.helpers import SEED_K4
from tests.helpers import one_line as _one_line
from tpc.cli import main
from tpc.core.errors import InputError
from tpc.io.result_file import check_file
from tpc.model.scenario import load_scenario
from tpc.model.settings import Settings


arrays = st.one_of(
    st.integers(0, 4).flatmap(lambda nd: st.lists(st.integers(0, 6), min_size=nd, max_size=nd)).map(
        lambda shape: np.zeros(shape)),
    st.just(np.full((3, 4, 323), np.nan)),
    st.just(np.full((4, 323), np.inf)),
    st.just(np.array(["a", "b"])),
)


@settings(max_examples=60)
@given(st.dictionaries(st.sampled_from(["q", "p", "x"]), arrays, max_size=3))
def test_malformed_result_files(reliability, tmp_path_factory, content):
    """Property: `tpc check` on malformed npz content (wrong shapes, NaN, inf, strings, missing
    keys) raises InputError in one line or reports a violation; the CLI exits 1 or 2."""
    d = tmp_path_factory.mktemp("npz")
    path = d / "r.npz"
    np.savez(path, **content)
    sc = load_scenario(SEED_K4)
    try:
        report = check_file(sc, path)
    except InputError as exc:
        assert _one_line(exc)
        outcome = "one-line InputError (exit 2)"
    else:
        assert not report.ok
        outcome = "violations reported (exit 1)"
    code = main(["check", str(SEED_K4), str(path)])
    assert code in (1, 2)
    reliability("result file: wrong shapes, NaN/inf, strings, missing keys", outcome)


def test_non_npz_and_pickled_result_files(reliability, tmp_path):
    sc = load_scenario(SEED_K4)
    bad = tmp_path / "not.npz"
    bad.write_bytes(b"not a zip")
    obj = tmp_path / "obj.npz"
    np.savez(obj, q=np.array([object()], dtype=object), p=np.zeros((4, 323)))
    for path in (bad, obj, tmp_path / "missing.npz"):
        try:
            check_file(sc, path)
        except InputError as exc:
            assert _one_line(exc)
            reliability("result file: not a zip, pickled objects, missing file", "one-line InputError (exit 2)")
        else:  # pragma: no cover
            raise AssertionError(path)


def _npy_header(shape, descr="<f8") -> bytes:
    header = repr({"descr": descr, "fortran_order": False, "shape": tuple(shape)}).encode("latin1")
    pad = 64 - (10 + len(header) + 1) % 64
    header += b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header


def _zip(path, members: dict[str, bytes], compression=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", compression=compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 10**15), min_size=0, max_size=5), st.sampled_from(["<f8", "<i8", "|b1", "<U10", "|O"]),
       st.sampled_from(["q", "p"]))
@example([3, 4, 2 * 10**12], "<f8", "q")  # 48 TB declared: _ArrayMemoryError before
def test_npy_headers_declaring_any_shape_are_refused_before_allocation(reliability, tmp_path_factory, shape, descr, key):
    """Property: a result whose q or p header declares any other shape or dtype (up to 1e15 per
    axis) is one InputError before anything is allocated."""
    sc = load_scenario(SEED_K4)
    good = {"q": (3, sc.K, sc.N + 2), "p": (sc.K, sc.N + 2)}
    if tuple(shape) == good[key] and descr in ("<f8", "<i8"):
        shape = list(shape) + [1]
    d = tmp_path_factory.mktemp("hdr")
    path = d / "r.npz"
    other = "p" if key == "q" else "q"
    _zip(path, {f"{key}.npy": _npy_header(shape, descr) + b"\x00" * 64,
                f"{other}.npy": _npy_header(good[other]) + b"\x00" * (8 * int(np.prod(good[other])))})
    with pytest.raises(InputError) as info:
        check_file(sc, path)
    assert _one_line(info.value)
    reliability("[12.6] npy headers declaring any shape/dtype (up to 1e15 per axis, 48 TB)",
                "one-line InputError before allocating (exit 2)")


def test_deflate_bomb_is_refused_from_its_header_without_inflating(reliability, tmp_path):
    """A 200 MB array of zeros compressed to a few hundred kB: the declared shape is checked
    before inflating (peak Python allocation stays small)."""
    import tracemalloc

    sc = load_scenario(SEED_K4)
    path = tmp_path / "bomb.npz"
    n = 25_000_000  # 200 MB of float64
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open("q.npy", "w", force_zip64=True) as fh:
            fh.write(_npy_header((3, sc.K, n // (3 * sc.K))))
            chunk = b"\x00" * 2**22
            for _ in range(n * 8 // len(chunk)):
                fh.write(chunk)
        zf.writestr("p.npy", _npy_header((sc.K, sc.N + 2)) + b"\x00" * (8 * sc.K * (sc.N + 2)))
    assert path.stat().st_size < 2**20
    tracemalloc.start()
    with pytest.raises(InputError, match="shape"):
        check_file(sc, path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 16 * 2**20, peak
    reliability("[12.6] deflate bomb npz (200 MB in < 1 MB)", "refused from its header, nothing inflated (exit 2)")


@settings(max_examples=20, deadline=None)
@given(st.integers(101, 307), st.sampled_from(["q", "q-one-uav", "q-xy"]))
@example(300, "q")
def test_huge_coordinates_never_read_as_inf_ok(reliability, tmp_path_factory, exponent, how):
    """Property: a result scaled by 10^101..10^307 is refused in one line (squared distances
    would overflow; a scaling that itself overflows leaves inf in the file, refused as not finite),
    never checked as 'continuous_clearance inf ok'."""
    from tpc.schemes.pipeline import stay_at_start

    sc = SMALL
    sol = stay_at_start(sc, Settings(), "pipeline", "")
    q = sol.q.copy()
    if how == "q":
        q *= 10.0 ** exponent
    elif how == "q-one-uav":
        q[:, 1, 5] = 10.0 ** exponent
    else:
        q[0:2] *= 10.0 ** exponent
    path = tmp_path_factory.mktemp("big") / "r.npz"
    np.savez(path, q=q, p=sol.p)
    with pytest.raises(InputError, match="overflow|NaN/inf"):
        check_file(sc, path)
    reliability("[12.7] result coordinates scaled by 1e101-1e307", "one-line InputError (exit 2), never 'inf ok'")


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["bs_m", "uav_start_m", "p_max_w", "noise_psd_dbm_per_hz", "name", None]))
def test_checking_against_another_scenario_warns(reliability, tmp_path_factory, capsys, field):
    """Property: `tpc check` of a result against a scenario that differs from the one it was
    computed for (other BS positions, P_max, ...) warns on stderr naming the fields; the same
    scenario gives no warning. The verdict itself is still the checker's."""
    from tpc.cli import main
    from tpc.schemes.pipeline import stay_at_start
    from tpc.io.result_folder import write_result

    d = tmp_path_factory.mktemp("fp")
    sc = SMALL
    write_result(d / "r", stay_at_start(sc, Settings(), "pipeline", "test"))
    other = {"bs_m": dict(bs_m=[[300.0, 0.0, 0.0], [-40.0, 80.0, 0.0]]),
             "uav_start_m": dict(uav_start_m=[[0.0, 0.0, 100.0], [40.0, 0.0, 100.0]]),
             "p_max_w": dict(p_max_w=2.0), "noise_psd_dbm_per_hz": dict(noise_psd_dbm_per_hz=-150.0),
             "name": dict(name="renamed"), None: {}}[field]
    (d / "s.toml").write_text(sc.replace(**other).to_toml())
    main(["check", str(d / "s.toml"), str(d / "r" / "result.npz")])
    err = capsys.readouterr().err
    if field is None:
        assert "warning" not in err
        outcome = "same scenario: no warning"
    else:
        assert "computed for another scenario" in err and field in err and len(err.strip().splitlines()) == 1
        outcome = "warning naming the differing fields"
    reliability("[12.7] tpc check against a scenario other than the result's (BS, starts, P_max, ...)", outcome)
