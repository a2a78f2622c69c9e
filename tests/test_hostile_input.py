"""Hostile input (issue 7): malformed and out-of-range scenario TOML and result files never raise
an unhandled exception: always a one-line TPCError, and a non-zero exit from the CLI.

Each test class is tallied by the ``reliability`` fixture (tests/conftest.py) into
results/reliability.json, from which RELIABILITY.md's table is generated.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import SEED_K4
from tpc.checker import check_file
from tpc.cli import main
from tpc.errors import InputError, ScenarioError
from tpc.scenario import load_scenario, scenario_from_dict

BASE = tomllib.loads(SEED_K4.read_text())["scenario"]

junk = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20), st.lists(st.floats(allow_nan=True), max_size=5),
    st.lists(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=3)), max_size=4), max_size=70),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


@st.composite
def mutated_tables(draw):
    """The seed-k4 table with 1-4 mutations: a field replaced by junk, deleted, or an unknown
    field added; also huge K, duplicate BSs and unicode names."""
    table = {k: (list(map(list, v)) if isinstance(v, list) else v) for k, v in BASE.items()}
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["replace", "delete", "add", "huge_k", "dup_bs", "unicode", "mismatch"]))
        key = draw(st.sampled_from(sorted(BASE)))
        if kind == "replace":
            table[key] = draw(junk)
        elif kind == "delete":
            table.pop(key, None)
        elif kind == "add":
            table[draw(st.text(min_size=1, max_size=8))] = draw(junk)
        elif kind == "huge_k":
            n = draw(st.integers(65, 400))
            table["uav_start_m"] = [[30.0 * i, 0.0, 100.0] for i in range(n)]
            table["bs_m"] = [[30.0 * i, 50.0, 0.0] for i in range(n)]
        elif kind == "dup_bs":
            table["bs_m"] = [[1.0, 2.0, 0.0]] * len(table.get("uav_start_m", [0]) or [0])
        elif kind == "unicode":
            table["name"] = draw(st.text(max_size=30))
        else:
            table["bs_m"] = (table.get("bs_m") or [])[:-1] if isinstance(table.get("bs_m"), list) else []
    return table


def _one_line(exc: BaseException) -> bool:
    text = str(exc)
    return bool(text) and "\n" not in text


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_tables())
def test_mutated_scenario_tables(reliability, table):
    """Property: a mutated table either loads (all rules hold) or raises ScenarioError in one line."""
    try:
        sc = scenario_from_dict(table)
    except ScenarioError as exc:
        assert _one_line(exc), repr(str(exc))
        reliability("scenario table: mutated field values, deleted/unknown fields, huge K, duplicates, unicode",
                    "one-line ScenarioError")
    else:
        assert sc.K >= 1
        reliability("scenario table: mutated field values, deleted/unknown fields, huge K, duplicates, unicode",
                    "valid scenario loaded")


@settings(max_examples=200)
@given(st.one_of(st.text(max_size=200), st.binary(max_size=200).map(lambda b: b.decode("latin-1"))))
def test_arbitrary_text_files(reliability, tmp_path_factory, text):
    """Property: any text (or bytes as text) as a scenario file: ScenarioError in one line, never a crash."""
    path = tmp_path_factory.mktemp("fuzz") / "s.toml"
    path.write_bytes(text.encode("utf-8", errors="surrogatepass"))
    try:
        load_scenario(path)
    except ScenarioError as exc:
        assert _one_line(exc)
        reliability("scenario file: arbitrary text, binary, empty", "one-line ScenarioError")
    else:  # pragma: no cover - random text is never a valid scenario
        raise AssertionError("random text loaded as a scenario")


@settings(max_examples=30, suppress_health_check=[HealthCheck.function_scoped_fixture])  # capsys is read each time
@given(mutated_tables())
def test_cli_exit_code_on_bad_scenarios(reliability, tmp_path_factory, capsys, table):
    """Property: the CLI exits 2 with one stderr line for every table the loader rejects."""
    try:
        scenario_from_dict(table)
        return
    except ScenarioError:
        pass
    d = tmp_path_factory.mktemp("cli")
    path = d / "s.toml"
    path.write_text(_to_toml(table))
    code = main(["solve", str(path), "--out", str(d / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert not (d / "out").exists()
    reliability("CLI solve on rejected scenarios", "exit 2, one stderr line, no output folder")


def _to_toml(table) -> str:
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04X}" for c in v
                                 if ord(c) < 0xD800 or ord(c) > 0xDFFF) + '"'
        if isinstance(v, float):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f'"{k}" = {val(x)}' for k, x in v.items() if isinstance(k, str)) + "}"
        if v is None:
            return '"none"'
        return str(v)
    lines = ["[scenario]"]
    for k, v in table.items():
        key = '"' + "".join(c for c in k if c.isprintable() and c not in '"\\') + '"'
        lines.append(f"{key} = {val(v)}")
    return "\n".join(lines) + "\n"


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
