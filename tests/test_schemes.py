"""The one registry of schemes and baselines (issue 28, item 2): ``tpc.schemes.registry.REGISTRY`` is what
``tpc solve --scheme``, ``tpc compare``, :func:`tpc.solve`, the sweep spec and tasks and the
replication's sweep scripts read; every scheme writes a normal result folder that passes ``tpc check``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.helpers import CLI_FAST as FAST
from tests.helpers import REPO_ROOT
from tests.helpers import read_summary as _summary
from tpc.schemes import registry as schemes
from tpc.cli import main

SCHEMES_ALL = schemes.names()


@pytest.mark.parametrize("name", SCHEMES_ALL)
def test_every_scheme_solves_writes_and_passes_tpc_check(name, scenario_file, tmp_path, capsys):
    """``tpc solve --scheme NAME`` writes result.npz + summary.json that ``tpc check`` accepts
    and ``tpc export`` reads; the summary names the scheme and its S-bar is the checker's."""
    if not schemes.REGISTRY[name].available:
        pytest.skip(f"the extra '{schemes.REGISTRY[name].extra}' is not installed")
    from tpc.io.result_file import check_file
    from tpc.model.scenario import load_scenario

    out = tmp_path / name
    assert main(["solve", str(scenario_file), "--out", str(out), "--scheme", name, "--quiet", *FAST]) == 0
    line = capsys.readouterr().out
    assert f"[{name}, sum]" in line and "checked feasible" in line
    assert main(["check", str(scenario_file), str(out)]) == 0
    assert "feasible: every constraint" in capsys.readouterr().out
    summary = _summary(out)
    report = check_file(load_scenario(scenario_file), out)
    assert summary["scheme"] == name and report.ok
    assert summary["final_average_sum_rate_bps_hz"] == pytest.approx(report.average_sum_rate_bps_hz, rel=1e-12)
    assert main(["export", str(out), "--out", str(tmp_path / f"{name}.csv")]) == 0


def test_baselines_through_the_api_match_their_definitions(scenario_file):
    """tpc.solve(scheme=...) of the baselines: full-horizon starts at the pipeline's SCA start,
    initial is its layered initial trajectory, orthogonal is TDMA on its trajectory."""
    import tpc
    from tpc.schemes.baselines import tdma_power
    from tpc.model.checker import check

    sc = tpc.load_scenario(scenario_file)
    st = tpc.Settings(sca_max_iter=10, hover_candidates=1, candidate_workers=1)
    pipe = tpc.solve(sc, st, scheme="pipeline")
    init = tpc.solve(sc, st, scheme="initial")
    orth = tpc.solve(sc, st, scheme="orthogonal")
    fh = tpc.solve(sc, st, scheme="full-horizon")
    assert np.array_equal(init.q, pipe.initial_q) and np.array_equal(init.p, pipe.initial_p)
    assert np.array_equal(orth.q, pipe.q) and np.array_equal(orth.p, tdma_power(sc))
    assert orth.average_sum_rate_bps_hz == pytest.approx(check(sc, pipe.q, tdma_power(sc)).average_sum_rate_bps_hz)
    assert fh.sca_start_average_sum_rate_bps_hz == pytest.approx(pipe.sca_start_average_sum_rate_bps_hz)
    for sol in (init, orth, fh):
        assert sol.check.ok and sol.scheme in schemes.REGISTRY


def test_a_missing_extra_is_one_line_naming_it(scenario_file, tmp_path, monkeypatch, capsys):
    import dataclasses

    import tpc
    from tpc.sweep import SweepError, load_sweep

    gone = dataclasses.replace(schemes.REGISTRY["ipopt"], extra_module="tpc_no_such_module")
    monkeypatch.setitem(schemes.REGISTRY, "ipopt", gone)
    assert main(["solve", str(scenario_file), "--out", str(tmp_path / "o"), "--scheme", "ipopt"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scheme 'ipopt' needs the optional extra 'baselines'" in err[0]
    assert "pip install '.[baselines]'" in err[0] and not (tmp_path / "o").exists()
    with pytest.raises(schemes.MissingExtraError, match="extra 'baselines'"):
        tpc.solve(tpc.load_scenario(scenario_file), scheme="ipopt")
    (tmp_path / "w.toml").write_text(f'[sweep]\nname = "w"\nbase = "{scenario_file}"\nschemes = ["ipopt"]\n')
    with pytest.raises(SweepError, match="field 'sweep.schemes' = 'ipopt': needs the optional extra 'baselines'"):
        load_sweep(tmp_path / "w.toml")


def test_the_sweep_schemes_are_the_registrys(scenario_file, tmp_path):
    from tpc.sweep import DERIVED_SCHEMES, SCHEMES, load_sweep

    assert SCHEMES == SCHEMES_ALL
    assert set(DERIVED_SCHEMES) == {"full-horizon", "initial", "orthogonal", "ipopt"}
    (tmp_path / "w.toml").write_text(f'[sweep]\nname = "w"\nbase = "{scenario_file}"\n'
                                     f'schemes = {json.dumps(list(SCHEMES_ALL))}\n')
    assert load_sweep(tmp_path / "w.toml").schemes == SCHEMES_ALL  # seed and ipopt were refused before


def test_a_scheme_added_to_the_registry_reaches_the_cli_the_api_and_the_sweep(scenario_file, tmp_path, monkeypatch,
                                                                              capsys):
    import tpc
    from tests.helpers import cli_scheme_choices, solve_help
    from tpc.schemes.pipeline import stay_at_start
    from tpc.sweep import execute, load_sweep

    def stay(scenario, settings, observer, objective):
        return stay_at_start(scenario, settings, "stay", "by design")

    monkeypatch.setitem(schemes.REGISTRY, "stay", schemes.Scheme("stay", "stays at the start", stay, baseline=True))
    assert "stay" in cli_scheme_choices() and "stays at the start" in " ".join(solve_help().split())
    sol = tpc.solve(tpc.load_scenario(scenario_file), scheme="stay")
    assert sol.scheme == "stay" and sol.check.ok and sol.outcome.outcome == "fallback"
    assert main(["solve", str(scenario_file), "--out", str(tmp_path / "o"), "--scheme", "stay", "--quiet"]) == 3
    assert main(["check", str(scenario_file), str(tmp_path / "o")]) == 0
    (tmp_path / "w.toml").write_text(f'[sweep]\nname = "w"\nbase = "{scenario_file}"\nschemes = ["stay"]\n')
    (task,) = load_sweep(tmp_path / "w.toml").tasks()
    assert task.scheme == "stay"
    from tpc.model.settings import Settings

    row = execute({"task_id": task.task_id, "scheme": "stay", "scenario": task.scenario,
                   "settings": Settings().to_dict(), "cache_dir": None})
    assert row["check_ok"] and row["outcome"] == "fallback" and math.isfinite(row["sbar_bps_hz"])
    assert "stay" in schemes.baselines()


def test_ipopt_in_a_sweep_starts_from_the_cached_pipeline(tmp_path):
    """The new sweep scheme ipopt shares the pipeline cache with the other baselines; its row is
    the checker's verdict on IPOPT's point from the pipeline's SCA start."""
    if not schemes.REGISTRY["ipopt"].available:
        pytest.skip("the extra 'baselines' is not installed")
    from tpc.schemes.baselines import solve_ipopt
    from tpc.model.checker import check
    from tpc.model.scenario import Scenario
    from tpc.model.settings import Settings
    from tpc.sweep import execute

    sc = Scenario(**{**json.loads(json.dumps(_fields())), "name": "t"})
    st = Settings(sca_max_iter=8, hover_max_iter=15)
    spec = {"task_id": "x", "scheme": "pipeline", "scenario": sc.to_dict(), "settings": st.to_dict(),
            "cache_dir": str(tmp_path)}
    execute(spec)
    row = execute({**spec, "scheme": "ipopt"})
    assert row["pipeline_source"] == "cache" and set(json.loads(row["stages_json"])) == {"ipopt"}
    import tpc

    pipe = tpc.solve(sc, st, scheme="pipeline")
    direct = solve_ipopt(sc, pipe.start_q, pipe.start_p)
    assert row["sbar_bps_hz"] == pytest.approx(check(sc, direct.q, direct.p).average_sum_rate_bps_hz, rel=1e-9)


def _fields() -> dict:
    return dict(slots=21, h_min_m=100.0, h_max_m=200.0, v_level_mps=20.0, v_ascend_mps=5.0, v_descend_mps=5.0,
                d_min_m=20.0, p_max_w=0.5, bandwidth_hz=1e7, noise_psd_dbm_per_hz=-160.0, gain_1m_db=-50.0,
                uav_start_m=[[0.0, 0.0, 100.0], [30.0, 0.0, 100.0]], bs_m=[[0.0, 50.0, 0.0], [30.0, 50.0, 0.0]])


def test_the_replication_sweep_scripts_read_the_registry_and_their_numbers_stand():
    """replication/sweep_numbers.py and fig_sweep.py take their scheme lists from the registry;
    the sweep numbers they compute from the committed table are the ones numbers.json holds."""
    from replication import fig_sweep, sweep_numbers
    from replication.claims import rounded

    assert sweep_numbers.BASELINES == schemes.baselines()
    assert set(fig_sweep.OWN_TIME) == set(schemes.own_time()) - {"joint"}
    assert "initial" not in fig_sweep.OWN_TIME and "orthogonal" not in fig_sweep.OWN_TIME
    if sweep_numbers.load() is None:
        pytest.skip("no committed sweep table")
    recorded = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())["sweep"]
    assert json.loads(json.dumps(rounded(sweep_numbers.compute()))) == recorded


@pytest.mark.slow
def test_initial_on_seed_k4_is_the_feasible_sca_start_when_the_layering_breaks_separation(tmp_path, capsys):
    """On seed-k4 the layered initial trajectory puts UAVs 3 and 4 closer than d_min; scheme
    ``initial`` then returns the pipeline's feasible SCA start at P_max (its stage says so), and
    the folder passes ``tpc check``."""
    from tpc.model.checker import check
    from tpc.model.scenario import load_scenario

    scen = REPO_ROOT / "replication" / "scenarios" / "seed-k4.toml"
    out = tmp_path / "initial"
    assert main(["solve", str(scen), "--out", str(out), "--scheme", "initial", "--quiet"]) == 0
    assert main(["check", str(scen), str(out)]) == 0
    capsys.readouterr()
    sc = load_scenario(scen)
    with np.load(out / "result.npz") as z:
        q, p, q0, p0, qs, ps = (z[k] for k in ("q", "p", "initial_q", "initial_p", "start_q", "start_p"))
    assert not check(sc, q0, p0).ok  # the layered one: separation broken
    assert np.array_equal(q, qs) and np.array_equal(p, ps) and check(sc, q, p).ok
    assert np.all(p[:, 1:-1] == sc.p_max_w)
    stage = _summary(out)["stages"]["initial"]
    assert stage["outcome"] == "sca_start" and "feasible SCA start" in stage["reason"]
