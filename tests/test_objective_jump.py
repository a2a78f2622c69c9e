"""tpc.schemes.objective_jump: the objective stage's max-min jump (setting objective_jump, model §10):
the stage without it plus two loops, never lower, kept only where it gains, checked feasible."""

from __future__ import annotations

import numpy as np
import pytest

from tpc.model.objective import Objective
from tpc.model.observe import Observer
from tpc.model.settings import Settings
from tpc.schemes.pipeline import solve


@pytest.fixture(scope="module")
def k3_start():
    from tests.helpers import line3

    sc = line3(N=41)
    return sc, solve(sc, Settings(hover_candidates=1, candidate_workers=1), scheme="pipeline")


def test_max_min_jumps_from_the_stage_best_answer(k3_start):
    """Setting objective_jump: under max-min without minimum rates, after the stage's runs one
    more run from the best answer (a soft sum-rate phase with targets (1 + delta) times its
    max-min value, then max-min) whose answer is kept only when higher: the stage with the jump
    is the stage without it plus the jump's two loops, at least as high, checked feasible; no jump
    under other objectives or with minimum rates."""
    from tpc.schemes.objective_jump import JUMP_PENALTY
    from tpc.schemes.objective_stage import solve_objective

    sc, start = k3_start
    obj = Objective("max-min")
    off = solve_objective(sc, Settings(objective_jump=0.0), Observer(), obj, start)
    on = solve_objective(sc, Settings(objective_jump=0.02), Observer(), obj, start)
    info_off, info_on = off.stages["objective"].info, on.stages["objective"].info
    loops_off = [lp.stage for lp in off.stages["objective"].loops]
    loops_on = [lp.stage for lp in on.stages["objective"].loops]
    suffix = "" if info_off.kept == "half" else "/" + info_off.kept
    assert loops_on == loops_off + [f"objective/jump{suffix}/penalty", f"objective/jump{suffix}"]
    assert info_on.phases[:len(info_off.phases)] == info_off.phases and len(info_on.phases) == len(info_off.phases) + 2
    assert on.check.ok and on.objective_report.value == pytest.approx(info_on.value, rel=1e-12)
    assert info_on.value >= info_off.value
    assert info_on.start_values["jump"] <= info_on.value
    assert (info_on.start == "jump") == (info_on.start_values["jump"] > info_off.value)
    if info_on.start != "jump":
        np.testing.assert_array_equal(on.q, off.q)
    # the soft phase's targets sit above every UAV's rate at the answer it starts from
    soft = on.stages["objective"].loops[-2]
    assert soft.objective_history()[0] < sum(off.objective_report.average_rates_bps_hz) - 1e-9
    assert JUMP_PENALTY > 0
    # an answer with a silent UAV (max-min value 0) has no targets to jump towards: returned as it is
    import dataclasses

    from tpc.schemes.objective_jump import jump
    from tpc.schemes.objective_stage import _blocks

    report = off.stages["objective"]
    silent = dataclasses.replace(off, stages={**off.stages, "objective": dataclasses.replace(
        report, info=dataclasses.replace(report.info, value=0.0))})
    assert jump(sc, Settings(objective_jump=0.02), Observer(), obj, _blocks(sc, obj, Settings()), silent) is silent
    for other in (Objective("proportional"), Objective("max-min", min_rates_bps_hz=(0.1,) * 3)):
        sol = solve_objective(sc, Settings(objective_jump=0.02), Observer(), other, start)
        assert not any("jump" in lp.stage for lp in sol.stages["objective"].loops)


def test_max_min_jump_kept_where_it_gains():
    """Setting objective_jump on a held-out layout of the jump's study (K = 2, seed 25001, whose
    stage ends at a point the jump leaves): the jump's answer is kept (start ``jump``), higher
    than the stage's without it, and checked feasible."""
    from replication.bench import random_scenario
    from tpc.schemes.objective_stage import solve_objective
    from tpc.schemes.pipeline import objective_starts

    sc, obj = random_scenario(2, 81, 25001), Objective("max-min")
    start = solve(sc)
    extra = objective_starts(sc, Settings(), Observer(), obj, "joint", start)
    off, on = (solve_objective(sc, Settings(objective_jump=d), Observer(), obj, start, extra_starts=extra)
               for d in (0.0, 0.02))
    info = on.stages["objective"].info
    assert info.start == "jump" and on.check.ok
    assert on.objective_report.value > off.objective_report.value + 1e-6
    assert on.objective_report.value == pytest.approx(info.start_values["jump"], rel=1e-12)
