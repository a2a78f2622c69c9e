"""Objectives beyond the sum rate (model §10), across modules: the checker's exact evaluation, the
cone form's surrogate and steps, Lemma 1 under max-min, and solves end to end (library and CLI).

By module: tests/test_objective.py (the Objective kinds), test_share.py (the time-sharing pass),
test_objective_stage.py (the stage), test_baselines.py (TDMA, IPOPT, full horizon per objective),
test_bench_objectives.py (the BENCHMARKS block); the catalogue test of each objective's step
program (both backends agree, the same cone program) is in tests/test_subproblems.py."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings as hsettings, strategies as st

from tests.helpers import OBJECTIVES, REPO_ROOT, line3 as _line3, objective_block as _block, seed_k4, tiny
from tpc.model import rates as model
from tpc.algorithms.sca import block_objective
from tpc.model.checker import check, evaluate_objective
from tpc.conic.cvxpy_backend import surrogate_rates_nats
from tpc.model.objective import Objective
from tpc.schemes.pipeline import solve
from tpc.model.settings import Settings
from tpc.conic.step_solver import solve_rate_step


# ---- exact evaluation -------------------------------------------------------------------------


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


