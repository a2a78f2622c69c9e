"""Objectives beyond the sum rate (model §10): the exact evaluation, the cone form's surrogate, the
time-sharing power pass, Lemma 1 under max-min, and solves end to end.

The catalogue test of each objective's step program (both backends agree, the same cone program)
is in tests/test_subproblems.py."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings as hsettings, strategies as st

from tests.helpers import REPO_ROOT, seed_k4, tiny
from tpc.model import rates as model
from tpc.algorithms.sca import block_average_rates, block_objective, rate_sca
from tpc.algorithms.share import share_power
from tpc.model.block import Block
from tpc.model.checker import check, evaluate_objective
from tpc.conic.cvxpy_backend import surrogate_rates_nats
from tpc.core.errors import ScenarioError, SolverError
from tpc.model.objective import Objective, objective_from_table
from tpc.model.observe import Observer
from tpc.schemes.pipeline import solve
from tpc.model.settings import Settings
from tpc.conic.step_solver import solve_rate_step

OBJECTIVES = [Objective("sum"), Objective("weighted", weights=(1.0, 2.5, 0.5)), Objective("max-min"),
              Objective("max-min", weights=(1.0, 2.0, 3.0)), Objective("proportional", weights=(2.0, 1.0, 1.0))]


def _line3(N: int = 9):
    """Three UAVs on a line, each BS 150 m away diagonally (interference between neighbours)."""
    starts = [[60.0 * k, 0.0, 150.0] for k in range(3)]
    bss = [[60.0 * k + 150.0 * (-1) ** k, 150.0, 0.0] for k in range(3)]
    return tiny(K=3, N=N, uav_start_m=starts, bs_m=bss)


# ---- exact evaluation -------------------------------------------------------------------------


def test_values_follow_their_definitions():
    """Each kind's value from average rates, against its formula written out."""
    avg = np.array([1.0, 4.0, 2.0])
    w = (1.0, 2.0, 4.0)
    assert Objective("sum").value(avg) == pytest.approx(7.0)
    assert Objective("weighted", weights=w).value(avg) == pytest.approx(1.0 + 8.0 + 8.0)
    assert Objective("max-min").value(avg) == pytest.approx(1.0)
    assert Objective("max-min", weights=w).value(avg) == pytest.approx(0.5)  # min(1, 2, 0.5)
    assert Objective("proportional", weights=w).value(avg) == pytest.approx(2 * np.log(4.0) + 4 * np.log(2.0))
    assert Objective("proportional").value(np.array([0.0, 1.0, 1.0])) == -np.inf
    np.testing.assert_allclose(Objective(min_rates_bps_hz=(0.0, 5.0, 1.0)).shortfall(avg), [0.0, 1.0, 0.0])


def test_checker_evaluates_every_objective_exactly():
    """Property: evaluate_objective on a checked trajectory equals the objective of average rates
    computed here from the rate formula (model §3) in plain NumPy, independent of the solver."""
    sc = _line3()
    rng = np.random.default_rng(3)
    q = np.repeat(sc.uav_start_m.T[:, :, None], sc.N + 2, axis=2)
    p = rng.uniform(0.0, sc.p_max_w, (3, sc.N + 2))
    rep = check(sc, q, p)
    d = np.sum((q[:, :, None, 1:-1] - sc.bs_m.T[:, None, :, None]) ** 2, axis=0)  # [j, k, N]
    g = sc.gamma0_per_w / d
    rx = p[:, None, 1:-1] * g  # [j, k, N]
    sig = np.stack([rx[k, k] for k in range(3)])
    rates = np.log2(1 + sig / (1 + rx.sum(axis=0) - sig))  # [k, N]
    avg = rates.mean(axis=1)
    for obj in OBJECTIVES + [Objective("sum", min_rates_bps_hz=(0.0, 9.0, 0.0))]:
        ev = evaluate_objective(rep, obj)
        np.testing.assert_allclose(ev.average_rates_bps_hz, avg, rtol=1e-12)
        assert ev.value == pytest.approx(obj.value(avg), rel=1e-12)
        np.testing.assert_allclose(ev.shortfall_bps_hz, obj.shortfall(avg))


def test_objective_table_errors_name_the_field():
    """One-line errors naming the [objective] field."""
    with pytest.raises(ScenarioError, match="objective.kind"):
        objective_from_table({"kind": "fairest"})
    with pytest.raises(ScenarioError, match="objective.weights"):
        objective_from_table({"kind": "weighted", "weights": [1, -1]})
    with pytest.raises(ScenarioError, match="objective.weights: expected 3"):
        objective_from_table({"kind": "max-min", "weights": [1, 1]}, K=3)
    with pytest.raises(ScenarioError, match="objective.colour"):
        objective_from_table({"colour": 1})
    with pytest.raises(ScenarioError, match="min_rates_bps_hz"):
        objective_from_table({"min_rates_bps_hz": [1, "x", 2]})


# ---- the surrogate of a step: a lower bound, tight at the expansion point --------------------


@hsettings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), kind=st.sampled_from(range(len(OBJECTIVES))))
def test_surrogate_objective_is_a_tight_lower_bound(seed, kind):
    """Property: for every objective, the objective of the surrogate average rates (model §4
    surrogate, NumPy reference) is <= the objective of the true average rates at any point of
    the surrogate's domain, and equal at the expansion point (every kind is nondecreasing in
    each average rate, so the per-link minorants carry over)."""
    obj = OBJECTIVES[kind]
    sc = _line3(N=4)
    rng = np.random.default_rng(seed)
    M = 4
    q_bar = sc.uav_start_m.T[:, :, None] + rng.uniform(-20, 20, (3, 3, M))
    a_bar = np.sqrt(rng.uniform(0.05, 1.0, (3, M)) * sc.p_max_w)
    q = q_bar + rng.uniform(-15, 15, (3, 3, M))
    a = np.sqrt(rng.uniform(0.0, 1.0, (3, M)) * sc.p_max_w)
    w = rng.uniform(0.5, 2.0, M)

    def avg(rates_nats):
        return rates_nats @ w / w.sum() / np.log(2.0)

    sur = surrogate_rates_nats(q, a, q_bar, a_bar, sc.gamma0_per_w, sc.bs_m)
    true = model.rates_nats(q, a ** 2, sc.gamma0_per_w, sc.bs_m)
    if np.isfinite(sur).all():
        assert obj.value(avg(sur)) <= obj.value(avg(true)) + 1e-9
    at = surrogate_rates_nats(q_bar, a_bar, q_bar, a_bar, sc.gamma0_per_w, sc.bs_m)
    true_at = model.rates_nats(q_bar, a_bar ** 2, sc.gamma0_per_w, sc.bs_m)
    assert obj.value(avg(at)) == pytest.approx(obj.value(avg(true_at)), rel=1e-9, abs=1e-12)


def _block(sc, obj, M=None):
    M = M or sc.N
    start = sc.uav_start_m.T.copy()
    return Block(scenario=sc, M=M, left=start, right=start, objective=obj)


@pytest.mark.parametrize("obj", OBJECTIVES[1:], ids=lambda o: o.name + str(o.weights))
def test_step_value_is_below_the_true_objective_and_gains(obj):
    """One rate step of each objective from a feasible point: the solver's surrogate value is <=
    the exact objective at the returned point, which is >= the expansion point's (a
    minorise-maximise step)."""
    sc = _line3()
    block = _block(sc, obj)
    q0 = np.repeat(sc.uav_start_m.T[:, :, None], sc.N, axis=2)
    p0 = np.full((3, sc.N), 0.6 * sc.p_max_w)
    step = solve_rate_step(block, q0, p0, Settings())
    assert step.q is not None
    f0, f1 = block_objective(block, q0, p0), block_objective(block, step.q, step.p)
    assert step.objective <= f1 + 1e-6 * max(1.0, abs(f1))
    assert f1 >= f0 - 1e-9 * max(1.0, abs(f0))


def test_equal_weights_reproduce_sum():
    """Weighted with every weight 3 takes the same step as the seed's sum: the same point, and the
    value 3 times the block's mean sum rate."""
    sc = _line3()
    q0 = np.repeat(sc.uav_start_m.T[:, :, None], sc.N, axis=2)
    p0 = np.full((3, sc.N), 0.6 * sc.p_max_w)
    tight = Settings(solver_tol=1e-11, solver_max_iter=500)
    plain = solve_rate_step(_block(sc, None), q0, p0, tight)
    weighted = solve_rate_step(_block(sc, Objective("weighted", weights=(3.0, 3.0, 3.0))), q0, p0, tight)
    np.testing.assert_allclose(weighted.q, plain.q, atol=2e-3)
    np.testing.assert_allclose(weighted.p, plain.p, atol=1e-5 * sc.p_max_w)
    assert weighted.objective == pytest.approx(3.0 * plain.objective / sc.N, rel=1e-7)


def test_max_min_with_one_uav_equals_sum():
    """K = 1: max-min, proportional's argmax and the sum are one problem: the same step point."""
    sc = tiny(K=1, N=5)
    q0 = np.repeat(sc.uav_start_m.T[:, :, None], sc.N, axis=2)
    p0 = np.full((1, sc.N), 0.5 * sc.p_max_w)
    tight = Settings(solver_tol=1e-11, solver_max_iter=500)
    plain = solve_rate_step(_block(sc, None), q0, p0, tight)
    mm = solve_rate_step(_block(sc, Objective("max-min")), q0, p0, tight)
    np.testing.assert_allclose(mm.p, plain.p, atol=1e-5)
    assert mm.objective == pytest.approx(plain.objective / sc.N, rel=1e-7)


# ---- the time-sharing power pass -------------------------------------------------------------


@hsettings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), kind=st.sampled_from(range(len(OBJECTIVES))))
def test_share_pass_never_lowers_the_objective(seed, kind):
    """Property: the time-sharing power pass returns powers in [0, P_max] whose exact block
    objective is >= the input powers' (with and without minimum rates met at the start)."""
    obj = OBJECTIVES[kind]
    sc = _line3(N=6)
    rng = np.random.default_rng(seed)
    q = sc.uav_start_m.T[:, :, None] + rng.uniform(-20, 20, (3, 3, sc.N))
    p = rng.uniform(0.0, 1.0, (3, sc.N)) * sc.p_max_w * (rng.uniform(size=(3, sc.N)) > 0.3)
    block = _block(sc, obj)
    pn = share_power(block, q, p, block_objective)
    assert pn.shape == p.shape and np.all(pn >= 0) and np.all(pn <= sc.p_max_w)
    assert block_objective(block, q, pn) >= block_objective(block, q, p)


def test_share_pass_time_shares_under_max_min():
    """Two UAVs at one spot each, interfering strongly: at every slot with both on one of them
    gets little; the pass serves them in turns and raises min_k R_bar_k above the best single
    power vector used in every slot (the all-on, and each alone, which gives the other 0)."""
    sc = tiny(K=2, N=8, uav_start_m=[[0.0, 0.0, 100.0], [25.0, 0.0, 100.0]],
              bs_m=[[10.0, 40.0, 0.0], [15.0, 40.0, 0.0]])
    block = _block(sc, Objective("max-min"))
    q = np.repeat(sc.uav_start_m.T[:, :, None], sc.N, axis=2)
    p = np.full((2, sc.N), sc.p_max_w)
    pn = share_power(block, q, p, block_objective)
    on = pn > 0
    assert (on.sum(axis=0) == 1).all()  # one UAV per slot: time-sharing
    assert block_objective(block, q, pn) > 1.5 * block_objective(block, q, p)


def test_lemma1_construction_fails_under_max_min():
    """Counterexample to Lemma 1 under max-min (model §10): a feasible trajectory whose first half
    serves UAV 1 and second half UAV 2 has min_k R_bar_k > 0, but the lemma's construction (either
    half mirrored onto the other) leaves one UAV silent, min 0, so it lowers the objective. Under
    the sum (and any weighted sum) the construction never loses (tests/test_lemmas.py)."""
    sc = tiny(K=2, N=8)
    q = np.repeat(sc.uav_start_m.T[:, :, None], sc.N + 2, axis=2)  # hovering at the start: feasible
    p = np.zeros((2, sc.N + 2))
    p[0, 1:5] = sc.p_max_w  # first half: UAV 1
    p[1, 5:9] = sc.p_max_w  # second half: UAV 2
    mm = Objective("max-min")
    assert check(sc, q, p).ok
    original = evaluate_objective(check(sc, q, p), mm).value
    assert original > 0.5
    for keep_first in (True, False):
        p2 = p.copy()
        if keep_first:
            p2[:, 5:9] = p[:, 4:0:-1]
        else:
            p2[:, 1:5] = p[:, 8:4:-1]
        assert check(sc, q, p2).ok
        assert evaluate_objective(check(sc, q, p2), mm).value == 0.0 < original


# ---- end to end ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def k3_start():
    sc = _line3(N=41)
    return sc, solve(sc, Settings(hover_candidates=1, candidate_workers=1), scheme="pipeline")


@pytest.mark.parametrize("obj", [Objective("max-min"), Objective("proportional"),
                                 Objective("weighted", weights=(1.0, 4.0, 1.0))], ids=lambda o: o.kind)
def test_objective_stage_improves_its_objective_and_stays_feasible(k3_start, obj):
    """The objective stage from the sum-rate solution: checked feasible, and its exact objective
    >= the start's; under max-min and proportional every UAV is served."""
    from tpc.schemes.objective_stage import solve_objective

    sc, start = k3_start
    sol = solve_objective(sc, Settings(), Observer(), obj, start)
    assert sol.check.ok
    rep = sol.objective_report
    assert rep.value >= evaluate_objective(start.check, obj).value - 1e-9
    if obj.kind != "weighted":
        assert rep.average_rates_bps_hz.min() > 0.01
    assert sol.stages["objective"].info.value == pytest.approx(rep.value)


def test_objective_patience_only_lengthens_the_stage_loops(k3_start):
    """Setting objective_patience: each of the stage's loops follows the same path as with the
    default rule (1) up to where that one converged, and goes on from there (a longer or equal
    history); the kept answer passes the checker."""
    from tpc.schemes.objective_stage import solve_objective

    sc, start = k3_start
    obj = Objective("max-min")
    runs = [solve_objective(sc, Settings(objective_patience=n), Observer(), obj, start) for n in (1, 3)]
    one, three = ([lp for lp in r.stages["objective"].loops] for r in runs)
    assert [lp.stage for lp in one] == [lp.stage for lp in three]
    longer = 0
    for a, b in zip(one, three):
        fa = [h.true_objective for h in a.history if h.accepted]
        fb = [h.true_objective for h in b.history if h.accepted]
        assert len(fb) >= len(fa) and fb[:len(fa)] == fa
        longer += len(fb) > len(fa)
    assert longer >= 1  # the rule did something on this layout
    assert runs[1].check.ok


def test_stage_keeps_the_better_horizon_where_lemma1_is_not_proved(k3_start, monkeypatch):
    """V_A = V_D: weighted (Lemma 1 holds) is solved on the half horizon only; max-min on the half
    and on the whole horizon, each from the sum-rate start, and the kept answer is the better of
    the two runs made one horizon at a time."""
    import tpc.schemes.objective_stage as stage

    sc, start = k3_start
    assert sc.symmetric
    w = stage.solve_objective(sc, Settings(), Observer(), Objective("weighted", weights=(1.0, 4.0, 1.0)), start)
    assert w.stages["objective"].info.horizons == ["half"]
    mm = Objective("max-min")
    both = stage.solve_objective(sc, Settings(), Observer(), mm, start)
    info = both.stages["objective"].info
    assert info.horizons == ["half", "whole"]
    assert any(lp.stage == "objective/whole" for lp in both.stages["objective"].loops)
    blocks = stage._blocks(sc, mm, Settings())
    assert [lb for lb, _ in stage._blocks(sc, mm, Settings(objective_whole_max_slots=sc.slots - 1))] == ["half"]
    alone = {}
    for label, block in blocks:
        monkeypatch.setattr(stage, "_blocks", lambda *_a, _b=(label, block): [_b])
        alone[label] = stage.solve_objective(sc, Settings(), Observer(), mm, start).objective_report.value
    assert both.objective_report.value == pytest.approx(max(alone.values()), rel=1e-12)
    assert info.kept == max(alone, key=lambda lb: (alone[lb], lb == "half"))
    # measured on this layout (not a proof that no symmetric trajectory does better): the whole
    # horizon's answer is asymmetric and beats the best symmetric one the half-horizon run found
    assert info.kept == "whole" and alone["whole"] > alone["half"]
    q = both.q[:, :, 1:-1]
    assert np.abs(q - q[:, :, ::-1]).max() > 1.0


def test_min_rates_are_met_or_reported(k3_start):
    """Minimum rates at 80% of the max-min value are met exactly; unreachable ones raise a
    SolverError naming the UAV and its shortfall."""
    from tpc.schemes.objective_stage import solve_objective

    sc, start = k3_start
    mm = solve_objective(sc, Settings(), Observer(), Objective("max-min"), start).objective_report.value
    obj = Objective("sum", min_rates_bps_hz=(0.8 * mm,) * 3)
    sol = solve_objective(sc, Settings(), Observer(), obj, start)
    rep = sol.objective_report
    assert rep.rates_met and np.all(rep.average_rates_bps_hz >= 0.8 * mm)
    assert sol.check.ok
    with pytest.raises(SolverError, match=r"UAV \d reaches .* \(short"):
        solve_objective(sc, Settings(), Observer(), Objective("sum", min_rates_bps_hz=(50.0, 50.0, 50.0)), start)


@pytest.mark.slow
def test_seed_k4_max_min_serves_every_uav_above_ipopt():
    """seed-k4 under max-min (the issue's target): every UAV's average rate > 0 and the minimum
    >= IPOPT's best max-min answer in epigraph form (../shared/anchors: 2.3346 bit/s/Hz, read from
    the file when present)."""
    from pathlib import Path

    anchor = Path(REPO_ROOT).parent / "shared" / "anchors" / "seed-k4-ipopt-maxmin.npz"
    sc = seed_k4()
    sol = solve(sc, scheme="pipeline", objective=Objective("max-min"))
    rep = sol.objective_report
    assert sol.check.ok and not rep.silent_uavs
    ipopt = 2.3346
    if anchor.exists():
        with np.load(anchor) as z:
            ipopt = float(evaluate_objective(check(sc, z["q"], z["p"]), Objective("max-min")).value)
    assert rep.value >= ipopt


def test_cli_objective_options(tmp_path):
    """`tpc solve --objective` runs the objective and writes per-UAV rates into summary.json and
    the last line; a bad --weights is exit 2, naming the option, with nothing written."""
    import json

    toml = tmp_path / "k2.toml"
    toml.write_text(
        "[scenario]\nname = \"k2\"\nslots = 21\nh_min_m = 100.0\nh_max_m = 200.0\nv_level_mps = 20.0\n"
        "v_ascend_mps = 5.0\nv_descend_mps = 5.0\nd_min_m = 20.0\np_max_w = 1.0\nbandwidth_hz = 1.0e7\n"
        "noise_psd_dbm_per_hz = -160.0\ngain_1m_db = -50.0\nuav_start_m = [[0, 0, 100], [30, 0, 100]]\n"
        "bs_m = [[60, 30, 0], [-30, 30, 0]]\n\n[settings]\nhover_candidates = 1\n\n"
        "[objective]\nkind = \"weighted\"\nweights = [1.0, 2.0]\n")
    out = tmp_path / "r"
    run = subprocess.run([sys.executable, "-m", "tpc", "solve", str(toml), "--out", str(out), "--quiet",
                          "--objective", "max-min"], capture_output=True, text=True, cwd=REPO_ROOT)
    assert run.returncode == 0, run.stderr
    assert "max-min" in run.stdout and "per UAV" in run.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objective"]["kind"] == "max-min" and summary["objective"]["weights"] == [1.0, 2.0]
    assert len(summary["objective"]["average_rates_bps_hz"]) == 2
    per = subprocess.run([sys.executable, "-m", "tpc", "export", str(out), "--per-uav", "--format", "json"],
                         capture_output=True, text=True, cwd=REPO_ROOT)
    assert per.returncode == 0, per.stderr
    rows = json.loads(per.stdout)
    assert [r["uav"] for r in rows] == [1, 2]
    np.testing.assert_allclose([r["average_rate_bps_hz"] for r in rows],
                               summary["objective"]["average_rates_bps_hz"], rtol=1e-12)
    bad = subprocess.run([sys.executable, "-m", "tpc", "solve", str(toml), "--out", str(tmp_path / "b"),
                          "--weights", "1,x"], capture_output=True, text=True, cwd=REPO_ROOT)
    assert bad.returncode == 2 and "--weights" in bad.stderr and not (tmp_path / "b").exists()


# ---- baselines per objective -----------------------------------------------------------------


def test_tdma_time_split_is_the_max_min_lp():
    """TDMA under max-min: one UAV per slot, and the split gives min_k R_bar_k within one slot's
    share of the LP value r1 r2 / (r1 + r2) (UAV k alone in a slot has rate r_k there)."""
    from tpc.schemes.baselines import solve_tdma

    sc = tiny(K=2, N=40, uav_start_m=[[0.0, 0.0, 100.0], [200.0, 0.0, 100.0]],
              bs_m=[[10.0, 0.0, 0.0], [380.0, 0.0, 0.0]])
    q = np.repeat(sc.uav_start_m.T[:, :, None], sc.N + 2, axis=2)
    res = solve_tdma(sc, q, Objective("max-min"))
    assert res.check.ok
    on = res.p[:, 1:-1] > 0
    assert (on.sum(axis=0) == 1).all()
    alone = [float(model.rates_bps_hz(sc, q[:, :, 1:2], np.eye(2)[:, k:k + 1] * sc.p_max_w)[k, 0]) for k in range(2)]
    lp = alone[0] * alone[1] / (alone[0] + alone[1])
    got = evaluate_objective(res.check, Objective("max-min")).value
    assert lp * (1 - 2.0 / sc.N) <= got <= lp + 1e-9


def test_ipopt_max_min_epigraph_equalises_rates():
    """IPOPT in epigraph form (max t, R_bar_k >= t) on a small layout: a checked answer whose
    average rates are equal (the epigraph binds for every UAV) and whose minimum beats the
    sum-rate answer's from the same start."""
    pytest.importorskip("casadi")
    from tpc.schemes.baselines import solve_ipopt
    from tests.helpers import hover_at_start

    sc = _line3(N=21)
    q, p = hover_at_start(sc, sc.p_max_w)
    mm = solve_ipopt(sc, q, p, objective=Objective("max-min"), max_iter=500)
    plain = solve_ipopt(sc, q, p, max_iter=500)
    assert mm.check.ok
    avg = evaluate_objective(mm.check, Objective("max-min")).average_rates_bps_hz
    assert avg.max() - avg.min() < 1e-4 * avg.max()
    assert avg.min() > evaluate_objective(plain.check, Objective("max-min")).value


def test_bench_block_renders_its_verdicts_and_is_carried():
    """BENCHMARKS.md's issue-24 block from stored numbers: the seed-k4 target lines and one table
    row per objective with the win count; re-rendering replaces the block, the others' text stays."""
    from replication import bench_objectives as bo

    def r(value, wall, ok=True, met=True, sbar=10.0):
        return {"ok": ok, "value": value, "rates": [value, value], "min_rate": value, "sbar": sbar,
                "rates_met": met, "wall_s": wall}

    data = {"date": "2026-12-20", "seed_k4": {"max-min": {"joint": r(2.7, 12.0), "pipeline": r(2.6, 7.0),
                                                         "ipopt": r(2.3, 300.0)}},
            "layouts": [{"K": 2, "seed": 1, "runs": [{"objective": "max-min", "default": r(1.0, 5.0),
                                                       "ipopt": r(1.1, 50.0)},
                                                      {"objective": "sum+min-rate", "default": r(0.9, 5.0, sbar=3.0),
                                                       "ipopt": r(0.9, 50.0, met=False, sbar=4.0)}]}]}
    text = "\n".join(bo.render_block(data))
    assert "joint start): every UAV served met; min_k R_bar_k >= IPOPT's best met" in text
    assert "end to end <= 10 s NOT met (12.0 s)" in text and "end to end <= 10 s met (7.0 s)" in text
    assert "| max-min | 0/1 | 5 s / 50 s = 0.10 | 0 | - | wins NOT met; time met |" in text
    assert "| sum+min-rate | 1/1 |" in text and "1/1 / 0/1 | wins met; time met |" in text
    doc = "# Benchmarks\n\nother text\n\n" + text + "\n\ntail\n"
    assert bo.strip(doc).count("other text") == 1 and bo.BEGIN not in bo.strip(doc)
    assert bo.carried_block(doc)[1] == bo.BEGIN


def test_full_horizon_baseline_under_max_min():
    """The full-horizon SCA baseline under max-min from a feasible start: checked, its exact
    max-min value >= the start's, and the Solution carries the objective."""
    from tests.helpers import hover_at_start
    from tpc.schemes.pipeline import solve_full_horizon

    sc = _line3(N=11)
    q, p = hover_at_start(sc, 0.5 * sc.p_max_w)
    obj = Objective("max-min")
    sol = solve_full_horizon(sc, q, p, Settings(), power_pass=True, objective=obj)
    assert sol.check.ok and sol.objective == obj
    assert sol.objective_report.value >= evaluate_objective(check(sc, q, p), obj).value


@pytest.mark.parametrize("kind", ["weighted", "max-min", "proportional"])
def test_step_known_optimum_one_uav(kind):
    """A known optimum (cvxpy's SolverTestHelper style): one UAV, positions fixed, M slots at the
    same place: the surrogate's own term ln(1 + g (2 a_bar a - a_bar^2)) (g = gamma_0 P_max / d) is
    largest at a = 1 in every slot, so the step's value is R = log2(1 + g (2 a_bar - a_bar^2)) for
    weighted (weight 2: 2 R) and max-min (R), and ln R for proportional."""
    sc = tiny(K=1, N=4)
    M = sc.N
    q0 = np.repeat(sc.uav_start_m.T[:, :, None], M, axis=2)
    a_bar = 0.6
    p0 = np.full((1, M), a_bar ** 2 * sc.p_max_w)
    obj = {"weighted": Objective("weighted", weights=(2.0,)), "max-min": Objective("max-min"),
           "proportional": Objective("proportional")}[kind]
    g = sc.gamma0_per_w * sc.p_max_w / float(np.sum((sc.uav_start_m[0] - sc.bs_m[0]) ** 2))
    r = np.log2(1.0 + g * (2 * a_bar - a_bar ** 2))
    step = solve_rate_step(_block(sc, obj, M=M), q0, p0, Settings(solver_tol=1e-11, solver_max_iter=500),
                           fix_trajectory=True)
    want = {"weighted": 2 * r, "max-min": r, "proportional": np.log(r)}[kind]
    assert step.objective == pytest.approx(want, rel=1e-7)
    np.testing.assert_allclose(step.p, sc.p_max_w, rtol=1e-6)


# --- the TDMA start of the max-min stage (setting objective_tdma_start) ---------------------------


def _fairness_draw(draw: int):
    """The scenario of one layout of the fairness-k4 sweep (replication/sweep-results.parquet)."""
    import json

    import pandas as pd

    from replication.sweep_numbers import FAIR, TABLE
    from tpc.model.scenario import Scenario

    df = pd.read_parquet(TABLE)
    row = df[(df["sweep"] == FAIR) & (df["draw"] == draw)].iloc[0]
    return Scenario(**json.loads(row["scenario_json"]))


@pytest.mark.slow
def test_max_min_tdma_start_beats_the_sum_start_where_tdma_does():
    """Draw 88 of the fairness sweep: from the default's sum-rate answer the max-min stage stays
    below orthogonal TDMA on the seed's method's trajectory (the sweep's 5 of 100 layouts); with
    the TDMA start (the default) it keeps the better answer, at least TDMA's, and says which start
    won; with the setting off it is the sum start's answer."""
    from tpc.schemes.baselines import solve_tdma

    sc = _fairness_draw(88)
    mm = Objective("max-min")
    on = solve(sc, objective=mm)
    off = solve(sc, Settings(objective_tdma_start=False), objective=mm)
    info = on.stages["objective"].info
    tdma = solve_tdma(sc, solve(sc, scheme="pipeline").q, mm)
    v_on, v_off = (evaluate_objective(s.check, mm).value for s in (on, off))
    v_tdma = evaluate_objective(tdma.check, mm).value
    assert on.check.ok and off.check.ok
    assert v_off < v_tdma <= v_on  # the sum start alone loses to TDMA; the TDMA start does not
    assert info.start == "tdma" and info.start_values == {"sum": v_off, "tdma": v_on}
    assert off.stages["objective"].info.start == "sum" and off.stages["objective"].info.start_values == {}
    assert any(ph.startswith("tdma:") for ph in info.phases)


def test_tdma_start_only_under_max_min_and_never_lowers_it():
    """A small layout: the stage with the TDMA start is at least the stage without it (the better
    answer is kept, ties the sum start's); other objectives run one start."""
    sc = tiny()
    mm = Objective("max-min")
    fast = Settings(sca_max_iter=20, hover_max_iter=30)
    on = solve(sc, fast, objective=mm)
    off = solve(sc, fast.replace(objective_tdma_start=False), objective=mm)
    assert evaluate_objective(on.check, mm).value >= evaluate_objective(off.check, mm).value
    assert set(on.stages["objective"].info.start_values) == {"sum", "tdma"}
    pf = solve(sc, fast, objective=Objective("proportional"))
    assert pf.stages["objective"].info.start == "sum" and pf.stages["objective"].info.start_values == {}
