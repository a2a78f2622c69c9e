"""Hostile input (issue 7): malformed and out-of-range scenario TOML never raises an unhandled
exception: always a one-line TPCError, and a non-zero exit from the CLI. (Malformed result files:
tests/test_result_file.py; sweep --workers and --scheduler: tests/test_driver.py.)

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
from tests.helpers import one_line as _one_line
from tpc.cli import main
from tpc.core.errors import ScenarioError
from tpc.model.scenario import load_scenario, scenario_from_dict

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


# ---- issue 12 ----------------------------------------------------------------------------------------------
# Each class of the issue, with several inputs (hypothesis where it fits), tallied for RELIABILITY.md.

import io  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from hypothesis import example  # noqa: E402

from tests.helpers import HOSTILE_SMALL as SMALL  # noqa: E402
from tests.helpers import small_toml  # noqa: E402
from tpc.model.settings import Settings  # noqa: E402


def _last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


# class 1: extreme powers, gains and noise solve (power and gain ranges enter the cone program)

@settings(max_examples=12, deadline=None)
@given(st.sampled_from(["p_max_w", "noise_psd_dbm_per_hz", "bandwidth_hz", "gain_1m_db"]), st.floats(0.0, 1.0),
       st.sampled_from(["pipeline", "joint"]))
@example("p_max_w", 1.0, "pipeline")  # 1e10 W: hover and flight ended 'solver_failed' before
@example("noise_psd_dbm_per_hz", 0.0, "pipeline")  # -250 dBm/Hz
@example("bandwidth_hz", 0.0, "joint")  # 1e-30 Hz
def test_extreme_radio_values_solve_with_no_failed_stage(reliability, field, u, scheme):
    """Property: with P_max up to 1e10 W, noise down to -250 dBm/Hz, bandwidth down to 1e-30 Hz,
    or a 0 dB gain at 1 m (SNRs up to 1e40), every stage's convex solves succeed (outcome "ok")
    and the result beats staying at the start; the interference terms are rescaled when they
    would exceed what Clarabel's equilibration can balance (tpc.conic.scaling.interference_scaling)."""
    from tpc.schemes.pipeline import solve, stay_at_start

    value = {"p_max_w": 10 ** (4 + 6 * u), "noise_psd_dbm_per_hz": -250.0 + 50.0 * u,
             "bandwidth_hz": 10 ** (-30 + 20 * u), "gain_1m_db": -20.0 * u}[field]
    over = {field: value}
    if field == "gain_1m_db":
        over["noise_psd_dbm_per_hz"] = -250.0
    sc = SMALL.replace(**over)
    sol = solve(sc, Settings(candidate_workers=1), scheme=scheme)
    assert sol.outcome.outcome == "ok", sol.outcome.failures
    assert sol.check.ok
    assert sol.average_sum_rate_bps_hz > stay_at_start(sc, Settings(), scheme, "").average_sum_rate_bps_hz
    reliability("[12.1] extreme radio values: P_max to 1e10 W, noise to -250 dBm/Hz, B to 1e-30 Hz, G0 0 dB",
                "solved, every stage's solves succeeded, checked, beats staying at the start")


def test_the_1e10_watt_run_is_not_worse_than_the_1e6_watt_run(reliability):
    """The issue's reproduction in miniature: at 1e10 W the stages failed and S-bar fell below the
    1e6 W value; now the higher power gives the higher rate."""
    from tpc.schemes.pipeline import solve

    low = solve(SMALL.replace(p_max_w=1e6), scheme="pipeline")
    high = solve(SMALL.replace(p_max_w=1e10), scheme="pipeline")
    assert low.outcome.outcome == high.outcome.outcome == "ok"
    assert high.average_sum_rate_bps_hz > low.average_sum_rate_bps_hz
    reliability("[12.1] extreme radio values: P_max to 1e10 W, noise to -250 dBm/Hz, B to 1e-30 Hz, G0 0 dB",
                "solved, every stage's solves succeeded, checked, beats staying at the start")


def test_ordinary_inputs_are_unchanged_by_the_rescaling():
    """The rescaling is off below the threshold, so ordinary results are bit-for-bit as before:
    the pipeline S-bar of a small scenario equals the value computed before it existed (to
    1e-9 relative; measured at commit afa5df3)."""
    from tpc.schemes.pipeline import solve

    assert solve(SMALL.replace(name="small"), scheme="pipeline").average_sum_rate_bps_hz == \
        pytest.approx(9.780848391825142, rel=1e-9)


# class 2: no false "infeasible" verdicts

NO_CERTIFICATE = [dict(v_ascend_mps=1e-6), dict(v_descend_mps=1e-6), dict(d_min_m=1e-7, slot_s=None),
                  dict(slot_s=1e-7), dict(v_level_mps=1e-9), dict(v_ascend_mps=1e-6, v_descend_mps=1e-6)]


@pytest.mark.parametrize("over", NO_CERTIFICATE, ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()))
def test_tiny_limits_never_give_a_false_infeasible_verdict(reliability, tmp_path, capsys, over):
    """Tiny speeds, d_min or slot length with the starts at h_min: the solve returns a checked
    trajectory (a flight, or the stay-at-start fallback when the method found none: FPP-SCA's
    'infeasible' is a verdict on the margin-tightened convex step, not on the scenario), and the
    CLI writes it (exit 0 or 3), never "infeasible" without a result."""
    from tpc.cli import main
    from tpc.schemes.pipeline import solve

    sc = SMALL.replace(**over)
    sol = solve(sc, Settings(candidate_workers=1), scheme="pipeline")
    assert sol.check.ok
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml())
    code = main(["solve", str(path), "--out", str(tmp_path / "o"), "--quiet", "--scheme", "pipeline"])
    cap = capsys.readouterr()
    assert code == {"ok": 0, "fallback": 3, "degraded": 5}[sol.outcome.outcome], cap.err
    assert (tmp_path / "o" / "result.npz").is_file()
    assert main(["check", str(path), str(tmp_path / "o" / "result.npz")]) == 0
    how = {0: "flight", 3: "stay-at-start fallback, exit 3",
           5: "flight, a stage's solver failed: outcome 'degraded', exit 5"}[code]
    reliability("[12.2] tiny V_A / V_D / V_L, d_min 1e-7 m, slot 1e-7 s (starts at h_min)",
                f"checked trajectory written ({how})")


@settings(max_examples=10, deadline=None)
@given(st.sampled_from(["v_ascend_mps", "v_descend_mps", "v_level_mps"]), st.floats(-12.0, -3.0))
def test_tiny_speeds_property(reliability, field, log10):
    """Property: any speed limit down to 1e-12 m/s gives a checked trajectory, never an error;
    a stage whose solver could not meet such tiny bounds says so (outcome "degraded")."""
    from tpc.schemes.pipeline import solve

    sol = solve(SMALL.replace(**{field: 10.0 ** log10}), Settings(candidate_workers=1), scheme="pipeline")
    assert sol.check.ok
    how = {"ok": "flight", "fallback": "stay-at-start fallback, exit 3",
           "degraded": "flight, a stage's solver failed: outcome 'degraded', exit 5"}[sol.outcome.outcome]
    reliability("[12.2] tiny V_A / V_D / V_L, d_min 1e-7 m, slot 1e-7 s (starts at h_min)",
                f"checked trajectory written ({how})")


# class 5: crashes are one line and their own exit code; deep nesting is bad input

def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["uav_start_m", "bs_m", "name", "slots"]), st.integers(50, 6000),
       st.sampled_from(["solve", "check", "sweep-base", "sweep-file"]))
@example("uav_start_m", 5000, "solve")
@example("bs_m", 5000, "check")
@example("uav_start_m", 5000, "sweep-base")
def test_deeply_nested_toml_is_one_line_bad_input(reliability, tmp_path_factory, capsys, field, depth, command):
    """Property: a TOML array nested up to 6,000 deep anywhere, given to solve, check or sweep:
    exit 2 with one stderr line (tomllib recurses; RecursionError became a traceback, exit 1)."""
    from tpc.cli import main

    d = tmp_path_factory.mktemp("deep")
    table = dict(BASE)
    table[field] = None
    lines = ["[scenario]"] + [f"{k} = {_to_toml({'x': v}).splitlines()[1].split(' = ', 1)[1]}"
                              for k, v in table.items() if v is not None] + [f"{field} = {_nested(depth)}"]
    scen = d / "s.toml"
    scen.write_text("\n".join(lines) + "\n")
    if command == "solve":
        argv = ["solve", str(scen), "--out", str(d / "o"), "--quiet"]
    elif command == "check":
        argv = ["check", str(scen), str(d / "r.npz")]
    else:
        sweep = d / "w.toml"
        body = '[sweep]\nname = "deep"\nbase = "s.toml"\nschemes = ["pipeline"]\n'
        if command == "sweep-file":
            (d / "s.toml").write_text(SEED_K4.read_text())
            body += f"[grid]\np_max_w = {_nested(depth)}\n"
        sweep.write_text(body)
        argv = ["sweep", str(sweep), "--out", str(d / "o")]
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    reliability("[12.5] TOML nested 50-6,000 deep (solve, check, sweep file and base)", "exit 2, one stderr line")


def _crash(monkeypatch, command, exc):
    if command == "solve":
        import tpc.schemes.pipeline as target
        name = "solve"
    elif command == "check":
        import tpc.io.result_file as target
        name = "check_file"
    else:
        import tpc.sweep.driver as target
        name = "run_sweep"

    def boom(*args, **kwargs):
        raise exc

    monkeypatch.setattr(target, name, boom)


@pytest.mark.parametrize("exc", [RuntimeError("boom"), ZeroDivisionError("float division by zero"),
                                 KeyError("x"), MemoryError(), RecursionError("maximum recursion depth exceeded"),
                                 AssertionError()], ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("command", ["solve", "check", "sweep"])
def test_unexpected_errors_are_one_line_exit_70_traceback_with_debug(monkeypatch, tmp_path, capsys, reliability,
                                                                     exc, command):
    from tpc.cli import main

    (tmp_path / "s.toml").write_text(SEED_K4.read_text())
    argv = {"solve": ["solve", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--quiet"],
            "check": ["check", str(tmp_path / "s.toml"), str(tmp_path / "r.npz")],
            "sweep": ["sweep", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o")]}[command]
    _crash(monkeypatch, command, exc)
    assert main(argv) == 70
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "internal error" in err and "Traceback" not in err, err
    assert main(argv + ["--debug"]) == 70
    err = capsys.readouterr().err
    assert "internal error" in err and "Traceback" in err
    assert not (tmp_path / "o").exists()
    reliability("[12.5] unexpected exceptions in solve, check, sweep (RuntimeError, MemoryError, ...)",
                "exit 70 (not 1), one line; traceback only with --debug")


@pytest.mark.parametrize("what", ["scenario", "sweep-base", "sweep-file", "result"])
def test_endless_or_huge_input_files_are_refused_by_size(reliability, tmp_path, capsys, what):
    """/dev/zero (endless) or a file over the size limit as any input: exit 2 after reading at
    most the limit."""
    from tpc.cli import main

    if what == "scenario":
        argv = ["solve", "/dev/zero", "--out", str(tmp_path / "o"), "--quiet"]
    elif what == "result":
        big = tmp_path / "big.npz"
        with open(big, "wb") as fh:
            fh.truncate(2**33)  # a sparse 8 GiB file
        argv = ["check", str(SEED_K4), str(big)]
    else:
        sweep = tmp_path / "w.toml"
        base = "/dev/zero" if what == "sweep-base" else str(SEED_K4)
        sweep.write_text(f'[sweep]\nname = "z"\nbase = "{base}"\nschemes = ["pipeline"]\n')
        if what == "sweep-file":
            sweep = Path("/dev/zero")
        argv = ["sweep", str(sweep), "--out", str(tmp_path / "o")]
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    reliability("[12.6] /dev/zero or an 8 GiB file as scenario, sweep, sweep base, result", "refused by size (exit 2)")


# class 7: output that lies


@pytest.mark.parametrize("name", ["\x1b[31mred\x1b[0m", "\x1b]0;owned\x07title", "back\rover", "bell\x07\x9bc1"])
def test_control_characters_in_names_are_never_printed_raw(reliability, tmp_path, capsys, name):
    """Terminal escapes in a scenario or sweep name: every line tpc prints shows them escaped."""
    from tpc.cli import main

    sc = SMALL.replace(name=name, slots=21)
    (tmp_path / "s.toml").write_text(sc.to_toml())
    assert main(["solve", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--scheme", "pipeline",
                 "--max-iter", "3"]) == 0
    cap = capsys.readouterr()
    for text in (cap.out, cap.err):
        assert not any(ord(c) < 0x20 and c not in "\n\t" or 0x7F <= ord(c) < 0xA0 for c in text), repr(text[-300:])
    assert "\\x1b" in cap.out or "\\r" in cap.out or "\\x07" in cap.out
    reliability("[12.7] terminal escapes in the scenario name", "printed escaped, never raw")


# ---- issue 25: results read back by export and plot -----------------------------------------------------

def _stay_folder(d: Path, scenario=SMALL) -> tuple[Path, Path]:
    """(scenario file, result folder) of the stay-at-start trajectory of ``scenario`` (no solve)."""
    from tpc.schemes.pipeline import stay_at_start
    from tpc.io.result_folder import write_result

    (d / "s.toml").write_text(scenario.to_toml())
    return d / "s.toml", write_result(d / "r", stay_at_start(scenario, Settings(), "pipeline", "test"))


def _sbar(csv_text: str) -> float:
    import pandas as pd

    df = pd.read_csv(io.StringIO(csv_text))
    return float(df[df["decision"]].groupby("slot")["rate_bps_hz"].sum().mean())


@pytest.mark.parametrize("field", ["p_max_w", "bs_m", "noise_psd_dbm_per_hz", "name", None])
def test_export_and_plot_warn_on_another_scenario_as_check_does(reliability, tmp_path, capsys, field):
    """Issue 25.6: export --scenario / plot with a scenario of the same shape other than the one
    the npz records: the warning `tpc check` gives (same text, naming the fields), never silence;
    a summary.json whose scenario disagrees with the npz is refused (exit 2): its rates would be
    another scenario's. The same scenario: no warning."""
    scen, r = _stay_folder(tmp_path)
    other = {"p_max_w": dict(p_max_w=0.25), "bs_m": dict(bs_m=[[300.0, 0.0, 0.0], [-40.0, 80.0, 0.0]]),
             "noise_psd_dbm_per_hz": dict(noise_psd_dbm_per_hz=-150.0), "name": dict(name="renamed"), None: {}}[field]
    (tmp_path / "o.toml").write_text(SMALL.replace(**other).to_toml())
    assert main(["check", str(tmp_path / "o.toml"), str(r)]) in (0, 1)  # the verdict is the checker's
    check_err = capsys.readouterr().err.strip()
    assert main(["export", str(r), "--scenario", str(tmp_path / "o.toml")]) == 0
    cap = capsys.readouterr()
    export_err = cap.err.strip()
    if field is None:
        assert check_err == "" and export_err == ""
    else:
        assert len(export_err.splitlines()) == 1 and field in export_err
        assert export_err.replace("tpc export:", "tpc check:") == check_err
    if field in ("p_max_w", None):
        assert main(["plot", str(tmp_path / "o.toml"), str(r), "--out", str(tmp_path / "f.png")]) == 0
        plot_err = capsys.readouterr().err.strip().splitlines()
        assert plot_err[:-1] == ([] if field is None else [check_err.replace("tpc check:", "tpc plot:")])
    # summary.json says another scenario than the npz records: refused, not computed with it
    summary = json.loads((r / "summary.json").read_text())
    summary["scenario"] = SMALL.replace(**other).to_dict()
    (r / "summary.json").write_text(json.dumps(summary))
    code = main(["export", str(r)])
    err = capsys.readouterr().err.strip()
    if field is None:
        assert code == 0 and err == ""
    else:
        assert code == 2 and len(err.splitlines()) == 1 and "summary.json" in err and field in err, err
    reliability("[25.6] export / plot of a result with another scenario (given, or in summary.json)",
                "given: check's warning; summary.json against the npz: refused (exit 2)")


def test_the_warning_is_about_rates_that_really_differ(tmp_path, capsys):
    """The S-bar export computes for another noise level is not the result's (what 25.6 warns of)."""
    scen, r = _stay_folder(tmp_path)
    (tmp_path / "o.toml").write_text(SMALL.replace(noise_psd_dbm_per_hz=-150.0).to_toml())
    assert main(["export", str(r)]) == 0
    own = _sbar(capsys.readouterr().out)
    assert main(["export", str(r), "--scenario", str(tmp_path / "o.toml")]) == 0
    cap = capsys.readouterr()
    assert abs(_sbar(cap.out) - own) > 1e-3 * own and "noise_psd_dbm_per_hz" in cap.err
    assert own == pytest.approx(json.loads((r / "summary.json").read_text())["final_average_sum_rate_bps_hz"], rel=1e-9)


def _commands_reading(scen: Path, r: Path, tmp: Path) -> dict[str, list[str]]:
    return {"export": ["export", str(r)], "plot": ["plot", str(scen), str(r), "--out", str(tmp / "f.png")],
            "check": ["check", str(scen), str(r)],
            "solve --overwrite": ["solve", str(scen), "--out", str(r), "--overwrite", "--quiet", "--max-iter", "2"]}


@pytest.mark.parametrize("how", ["deep", "huge"])
def test_summary_json_is_read_bounded_and_deep_nesting_is_bad_input(reliability, tmp_path, capsys, how):
    """Issue 25.17: a summary.json nested 100,000 deep, or larger than the bound
    (tpc.core.durable.MAX_JSON_BYTES, the one is_tpc_result uses; a sparse file, nothing is read):
    export, plot and solve --overwrite exit 2 with one line (RecursionError was exit 70, 3 GiB
    were read whole); check, which does not need it, still checks."""
    from tpc.core.durable import MAX_JSON_BYTES

    scen, r = _stay_folder(tmp_path)
    if how == "deep":
        (r / "summary.json").write_text('{"schema_version": 1, "x": ' + "[" * 100_000 + "]" * 100_000 + "}")
    else:
        with open(r / "summary.json", "r+b") as fh:
            fh.truncate(MAX_JSON_BYTES + 1)
    for command, argv in _commands_reading(scen, r, tmp_path).items():
        code = main(argv)
        err = capsys.readouterr().err.strip()
        if command == "check":
            assert code == 0 and err == "", err
            continue
        assert code == 2 and len(err.splitlines()) == 1 and "summary.json" in err, (command, err)
        assert ("nested too deeply" if how == "deep" else "bytes") in err, err
    assert not (tmp_path / "f.png").exists() and (r / "result.npz").is_file()
    reliability(f"[25.17] summary.json {'nested 100,000 deep' if how == 'deep' else 'over 64 MiB'} "
                "(export, plot, check, solve --overwrite)", "exit 2, one line (check: not read)")


def test_a_deeply_nested_scenario_record_is_a_warning_not_a_crash(reliability, tmp_path, capsys):
    """Issue 25.17: an npz whose scenario_json is nested 100,000 deep: check, export and plot
    give their result with one warning (the record cannot be read, as for any damaged record)
    instead of RecursionError (exit 70)."""
    scen, r = _stay_folder(tmp_path)
    with np.load(r / "result.npz") as z:
        arrays = dict(z)
    arrays["scenario_json"] = np.array(["[" * 100_000 + "]" * 100_000])
    np.savez(r / "result.npz", **arrays)
    for command, argv in _commands_reading(scen, r, tmp_path).items():
        if command == "solve --overwrite":
            continue
        code = main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 0 and err[0] == f"tpc {command}: warning: the result's scenario record is nested too deeply; " \
               "cannot tell which scenario it was made for", (command, err)
        assert len(err) == (2 if command == "plot" else 1)  # plot also says what it wrote
    reliability("[25.17] an npz's scenario_json nested 100,000 deep (check, export, plot)",
                "result given, one warning line (no exit 70)")

# ---- issue 25: schedulers probed before solving, local pools capped (item 18) -----------------------------


def _closed_loopback_port() -> int:
    """A loopback port nothing listens on (bound, then closed): a connect is refused at once."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("setting, mode", [("parallel_scheduler", ["flight_mode=parallel"]),
                                           ("segment_scheduler", ["flight_mode=segments"]),
                                           ("parallel_scheduler", [])])  # auto (whole flight at K = 2): still probed
def test_unreachable_scheduler_setting_is_exit_2_before_any_stage(reliability, tmp_path, capsys, setting, mode):
    """Issue 25 item 18: a scheduler setting that is not a reachable dask scheduler is exit 2 when
    the solve starts (no stage has started: no progress line), not when the flight stage does."""
    (tmp_path / "s.toml").write_text(small_toml("sched", 21))
    address = f"tcp://127.0.0.1:{_closed_loopback_port()}"
    sets = [a for m in mode for a in ("--set", m)]
    code = main(["solve", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--scheme", "pipeline",
                 *sets, "--set", f"{setting}={address}"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and f"setting '{setting}'" in err and "cannot connect" in err, err
    assert "[hover]" not in err and not (tmp_path / "o").exists()
    reliability("[25.18] unreachable parallel_scheduler / segment_scheduler", "exit 2 before any stage")


def test_library_solve_probes_the_scheduler_before_any_stage(reliability):
    from tests.helpers import tiny
    from tpc.core.errors import SettingsError
    from tpc.model.observe import Observer
    from tpc.schemes.pipeline import solve, solve_full_horizon, stay_at_start

    class Stages(Observer):
        def __init__(self):
            self.started = []

        def stage_started(self, stage, info):
            self.started.append(stage)

    sc = tiny()
    st_ = Settings(flight_mode="parallel", parallel_scheduler=f"tcp://127.0.0.1:{_closed_loopback_port()}")
    for scheme in ("joint", "pipeline"):
        seen = Stages()
        with pytest.raises(SettingsError, match="'parallel_scheduler'"):
            solve(sc, st_, seen, scheme=scheme)
        assert seen.started == []
    start = stay_at_start(sc, Settings(), "pipeline", "test")
    seen = Stages()
    with pytest.raises(SettingsError, match="'parallel_scheduler'"):
        solve_full_horizon(sc, start.q, start.p, st_, seen)
    assert seen.started == []
    reliability("[25.18] unreachable parallel_scheduler / segment_scheduler", "exit 2 before any stage")


def test_parallel_workers_are_capped_at_the_groups_and_the_results_unchanged(reliability):
    """parallel_workers = 256 for K = 8 (8 groups) starts at most 8 worker processes (and at most
    tpc.run.cores.MAX_WORKERS_PER_CORE per core), and gives the very numbers of 1 worker."""
    import multiprocessing

    from tests.helpers import tiny
    from tpc.run import cores
    from tpc.model.observe import Observer
    from tpc.schemes.pipeline import solve

    class Children(Observer):
        most = 0

        def iteration(self, stage, record, q, p):
            self.most = max(self.most, len(multiprocessing.active_children()))

    sc = tiny(K=8, N=21)
    runs = {}
    for workers in (1, 256):
        seen = Children()
        runs[workers] = solve(sc, Settings(flight_mode="parallel", parallel_workers=workers, sca_max_iter=3), seen,
                              scheme="pipeline")
        runs[workers, "children"] = seen.most
    cap = min(8, cores.MAX_WORKERS_PER_CORE * cores.usable_cores())
    assert runs[1, "children"] == 0 and 2 <= runs[256, "children"] <= cap
    assert np.array_equal(runs[1].q, runs[256].q) and np.array_equal(runs[1].p, runs[256].p)
    assert cores.capped_workers(256, 8) == cap and cores.capped_workers(3, 0) == 1
    assert cores.capped_workers(10**6) == cores.MAX_WORKERS_PER_CORE * cores.usable_cores()
    reliability("[25.18] parallel_workers = 256 with K = 8", "pool capped at the groups, same numbers")
