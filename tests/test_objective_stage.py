"""tpc.schemes.objective_stage: the objective stage from a sum-rate start: feasible, better, the
horizons and starts it keeps, minimum rates met or reported, the patience setting (model §10)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import line3 as _line3, tiny
from tpc.model.checker import evaluate_objective
from tpc.core.errors import SolverError
from tpc.model.objective import Objective
from tpc.model.observe import Observer
from tpc.schemes.pipeline import solve
from tpc.model.settings import Settings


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
    # without the jump (objective_jump), whose own loops start from each run's different answer
    runs = [solve_objective(sc, Settings(objective_patience=n, objective_jump=0.0), Observer(), obj, start)
            for n in (1, 3)]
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


def test_min_rates_also_run_with_the_first_phase_stopped_once_met(k3_start):
    """Setting objective_met_start (default on): with minimum rates the sum-rate start misses, each
    horizon is also solved with phase 1 stopped at its first point meeting them (runs ``met``,
    ``met/whole``); the kept answer is the better, so it is at least the value with the setting off,
    whose runs are the default's own (same loops, same values). (Without the penalty run, tested
    next.)"""
    from tpc.schemes.objective_stage import solve_objective

    sc, start = k3_start
    mm = solve_objective(sc, Settings(), Observer(), Objective("max-min"), start).objective_report.value
    obj = Objective("sum", min_rates_bps_hz=(0.8 * mm,) * 3)
    on = solve_objective(sc, Settings(objective_penalty_start=0.0), Observer(), obj, start)
    off = solve_objective(sc, Settings(objective_met_start=False, objective_penalty_start=0.0), Observer(), obj, start)
    info_on, info_off = on.stages["objective"].info, off.stages["objective"].info
    assert set(info_on.start_values) == {"sum", "met"} and info_off.start_values == {}
    assert on.objective_report.rates_met and on.check.ok
    assert on.objective_report.value >= off.objective_report.value
    assert on.objective_report.value == pytest.approx(max(info_on.start_values.values()), rel=1e-12)
    assert info_on.start_values["sum"] == pytest.approx(off.objective_report.value, rel=1e-12)
    loops = {lp.stage: lp for lp in on.stages["objective"].loops}
    early, full = loops["objective/met/min-rates"], loops["objective/min-rates"]
    assert early.reason.endswith("every minimum rate met") and early.iterations < full.iterations
    assert [lp.stage for lp in off.stages["objective"].loops] == [
        lp.stage for lp in on.stages["objective"].loops if "/met" not in lp.stage]


def test_min_rates_also_run_from_a_penalised_first_phase(k3_start):
    """Setting objective_penalty_start (default 20): under sum (or weighted sum) with minimum rates
    the sum-rate start misses, each horizon is also solved with a first phase on the objective minus
    the penalty times the total shortfall (run ``penalty``), whose answer meets the rates here; the
    kept answer is the best, so at least the value with the setting off, whose runs are the
    default's own; under max-min there is no such run."""
    from tpc.schemes.objective_stage import solve_objective

    sc, start = k3_start
    mm = solve_objective(sc, Settings(), Observer(), Objective("max-min"), start).objective_report.value
    obj = Objective("sum", min_rates_bps_hz=(0.8 * mm,) * 3)
    on = solve_objective(sc, Settings(), Observer(), obj, start)
    off = solve_objective(sc, Settings(objective_penalty_start=0.0), Observer(), obj, start)
    info_on, info_off = on.stages["objective"].info, off.stages["objective"].info
    assert set(info_on.start_values) == {"sum", "met", "penalty"} and "penalty" not in info_off.start_values
    assert on.objective_report.rates_met and on.check.ok
    assert on.objective_report.value >= off.objective_report.value
    assert on.objective_report.value == pytest.approx(max(info_on.start_values.values()), rel=1e-12)
    assert info_on.start_values["sum"] == pytest.approx(info_off.start_values["sum"], rel=1e-12)
    loops = {lp.stage: lp for lp in on.stages["objective"].loops}
    assert "objective/penalty/penalty" in loops and "objective/penalty/whole/penalty" in loops
    assert [lp.stage for lp in off.stages["objective"].loops] == [
        lp.stage for lp in on.stages["objective"].loops if not lp.stage.startswith("objective/penalty")]
    mm_rates = Objective("max-min", min_rates_bps_hz=(0.8 * mm,) * 3)
    assert "penalty" not in solve_objective(sc, Settings(), Observer(), mm_rates, start).stages["objective"].info.start_values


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
    won; with the setting off it is the sum start's answer. (Both without the jump from the answer,
    objective_jump, which on this draw lifts the sum start's answer above TDMA's too: below.)"""
    from tpc.schemes.baselines import solve_tdma

    sc = _fairness_draw(88)
    mm = Objective("max-min")
    no_jump = Settings(objective_jump=0.0)
    on = solve(sc, no_jump, objective=mm)
    off = solve(sc, no_jump.replace(objective_tdma_start=False), objective=mm)
    info = on.stages["objective"].info
    tdma = solve_tdma(sc, solve(sc, scheme="pipeline").q, mm)
    v_on, v_off = (evaluate_objective(s.check, mm).value for s in (on, off))
    v_tdma = evaluate_objective(tdma.check, mm).value
    assert on.check.ok and off.check.ok
    assert v_off < v_tdma <= v_on  # the sum start alone loses to TDMA; the TDMA start does not
    assert info.start == "tdma" and info.start_values == {"sum": v_off, "tdma": v_on}
    assert off.stages["objective"].info.start == "sum" and off.stages["objective"].info.start_values == {}
    assert any(ph.startswith("tdma:") for ph in info.phases)
    # with the jump (the default) and without the TDMA start, the sum start's answer reaches TDMA's
    jumped = solve(sc, Settings(objective_tdma_start=False), objective=mm)
    assert jumped.check.ok and jumped.stages["objective"].info.start == "jump"
    assert evaluate_objective(jumped.check, mm).value >= v_tdma


def test_tdma_start_only_under_max_min_and_never_lowers_it():
    """A small layout: the stage with the TDMA start is at least the stage without it (the better
    answer is kept, ties the sum start's); other objectives run one start."""
    sc = tiny()
    mm = Objective("max-min")
    fast = Settings(sca_max_iter=20, hover_max_iter=30)
    on = solve(sc, fast, objective=mm)
    off = solve(sc, fast.replace(objective_tdma_start=False), objective=mm)
    assert evaluate_objective(on.check, mm).value >= evaluate_objective(off.check, mm).value
    assert set(on.stages["objective"].info.start_values) - {"jump"} == {"sum", "tdma"}
    pf = solve(sc, fast, objective=Objective("proportional"))
    assert pf.stages["objective"].info.start == "sum" and pf.stages["objective"].info.start_values == {}


def test_the_stage_takes_group_steps_in_the_parallel_mode_only_when_asked_and_for_smooth_objectives(k3_start):
    """With objective_group_steps (off by default) under flight_mode = "parallel" (the default from
    parallel_min_k UAVs on) the stage's weighted and proportional loops are the Jacobi loop (their
    records name the groups) and still gain, while max-min and any phase or objective with minimum
    rates take whole-block steps (model §10); without the setting every loop takes whole steps."""
    from tpc.schemes.objective_stage import group_steps_apply, solve_objective

    on = Settings(objective_group_steps=True)
    assert group_steps_apply(Objective("weighted", weights=(1.0, 2.0, 1.0)), on)
    assert group_steps_apply(Objective("proportional"), on) and not group_steps_apply(Objective("proportional"), Settings())
    assert not group_steps_apply(Objective("max-min"), on)
    assert not group_steps_apply(Objective("proportional", min_rates_bps_hz=(0.1, 0.1, 0.1)), on)
    sc, start = k3_start
    off = solve_objective(sc, Settings(flight_mode="parallel", objective_workers=1), Observer(),
                          Objective("proportional"), start)
    assert not any(r.groups for lp in off.stages["objective"].loops for r in lp.history)
    par = Settings(flight_mode="parallel", objective_workers=1, objective_group_steps=True)
    for obj, grouped in [(Objective("proportional"), True), (Objective("max-min"), False),
                         (Objective("weighted", weights=(1.0, 4.0, 1.0), min_rates_bps_hz=(0.2, 0.2, 0.2)), False)]:
        sol = solve_objective(sc, par, Observer(), obj, start)
        assert sol.check.ok and sol.objective_report.value >= evaluate_objective(start.check, obj).value - 1e-9
        for loop in sol.stages["objective"].loops:
            steps = [r for r in loop.history[1:] if r.solver_status != "power_pass"]
            main = not loop.stage.endswith(("/max-min", "/min-rates"))
            assert steps and all(bool(r.groups) == (grouped and main) for r in steps), (obj.name, loop.stage)
