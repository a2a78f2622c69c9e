"""SCA and FPP-SCA loops on small instances: feasibility of every iterate, monotone objective."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import CHECK_TOL, Collect, crossing_flight, crossing_scenario, tiny
from tpc.model import rates as model
from tpc.algorithms.initial import layered_path
from tpc.algorithms.loop import MONOTONE_SLACK
from tpc.algorithms.sca import block_worst_residual, fpp_sca, rate_sca
from tpc.algorithms.slots import leg_block
from tpc.model.block import Block
from tpc.model.observe import Observer
from tpc.core.records import LoopOutcome
from tpc.model.settings import Settings


bs_coord = st.floats(-120.0, 120.0, allow_nan=False)


@settings(max_examples=6)
@given(st.lists(st.tuples(bs_coord, bs_coord), min_size=2, max_size=3, unique=True), st.booleans())
def test_rate_sca_iterates_feasible_and_monotone(bs_xy, polish):
    """Property: from a feasible start, every accepted SCA iterate passes the exact constraint
    check and the true objective never decreases by more than MONOTONE_SLACK (relative), with
    and without the power polish."""
    sc = crossing_scenario(len(bs_xy), bs_xy, N=41)
    q_h = np.array([[x, y, 100.0] for x, y in bs_xy]).T  # hover above the BSs,
    q_h[2] = 100.0 + 20.0 * np.arange(sc.K)  # in layers, so hover points are d_min apart
    block, q0, p0 = crossing_flight(sc, q_h)
    m = block.M + 1
    obs = Collect()
    res = rate_sca(block, q0, p0, Settings(), stage="flight", tol=1e-6, max_iter=8, observer=obs, polish=polish)
    accepted = [(r, q, p) for r, q, p in obs.iterates if r.accepted]
    assert len(accepted) >= 2
    last = -np.inf
    for rec, q, p in accepted:
        free = q[:, :, 1:m]
        assert block_worst_residual(block, free, p) <= CHECK_TOL
        f = rec.true_objective
        assert f >= last - MONOTONE_SLACK * max(1.0, abs(last))
        last = f
    assert res.objective_history()[-1] >= res.objective_history()[0]


def test_fpp_sca_repairs_an_infeasible_start():
    """Two UAVs whose straight paths cross in the middle at the same altitude: the straight-line
    start violates (3); FPP-SCA returns a collision-free trajectory with the same endpoints."""
    sc = crossing_scenario(2, [(125.0, 0.0), (-100.0, 0.0)])
    q_h = np.array([[100.0, 0.0, 100.0], [-75.0, 0.0, 100.0]]).T
    m = 14
    block = leg_block(sc, q_h, m)
    q0 = layered_path(sc, q_h, m, None)[:, :, 1:m]
    assert np.min(model.min_separation_m(q0)) < sc.d_min_m  # really infeasible
    res = fpp_sca(block, q0, Settings(), stage="fpp", observer=Observer())
    assert res.outcome is LoopOutcome.FEASIBLE, res.reason
    assert np.min(model.min_separation_m(res.q)) >= sc.d_min_m * (1 - 1e-9)
    assert block_worst_residual(block, res.q, None) <= CHECK_TOL


def test_fpp_sca_reports_infeasible_when_no_room():
    """Two UAVs that must swap places in too few slots (no room to pass at d_min): FPP-SCA says
    infeasible rather than returning a colliding path."""
    sc = tiny(K=2, N=21, uav_start_m=[[0.0, 0.0, 100.0], [25.0, 0.0, 100.0]],
              bs_m=[[25.0, 0.0, 0.0], [0.0, 0.0, 0.0]], h_max_m=101.0)
    q_h = np.array([[25.0, 0.0, 100.5], [0.0, 0.0, 100.5]]).T  # swapped; 1 m of altitude band
    m = 3
    block = Block(scenario=sc, M=m - 1, left=sc.uav_start_m.T.copy(), right=q_h)
    q0 = layered_path(sc, q_h, m, None)[:, :, 1:m]
    res = fpp_sca(block, q0, Settings(), stage="fpp", observer=Observer())
    assert res.outcome in (LoopOutcome.INFEASIBLE, LoopOutcome.SOLVER_FAILED)
    assert res.outcome is not LoopOutcome.FEASIBLE


def test_fpp_sca_retries_a_stalled_run_but_not_a_capped_one():
    """The retry from a symmetry-broken start is decided by the typed cause of the first run
    (``LoopResult.infeasible_cause``), not by the text of its reason: a head-on swap whose slack
    stalls is retried (and then passes); one cut off by the iteration cap is not retried."""
    from tpc.core.records import InfeasibleCause

    sc = tiny(K=2, N=21, uav_start_m=[[0.0, 0.0, 100.0], [25.0, 0.0, 100.0]],
              bs_m=[[25.0, 0.0, 0.0], [0.0, 0.0, 0.0]], h_max_m=101.0)
    q_h = np.array([[25.0, 0.0, 100.5], [0.0, 0.0, 100.5]]).T  # swapped; 1 m of altitude band
    m = 5
    block = Block(scenario=sc, M=m - 1, left=sc.uav_start_m.T.copy(), right=q_h)
    q0 = layered_path(sc, q_h, m, None)[:, :, 1:m]
    retried = fpp_sca(block, q0, Settings(), stage="fpp", observer=Observer())
    assert retried.outcome is LoopOutcome.FEASIBLE and retried.infeasible_cause is None
    assert sum(1 for r in retried.history if r.solver_status == "initial") == 2  # two runs
    capped = fpp_sca(block, q0, Settings(fpp_max_iter=1), stage="fpp", observer=Observer())
    assert capped.outcome is LoopOutcome.INFEASIBLE and capped.infeasible_cause is InfeasibleCause.ITERATION_CAP
    assert len(capped.history) == 2  # the initial point and one step: no retry


def test_stop_when_ends_the_rate_loop_at_the_first_point_that_meets_it():
    """rate_sca's stop_when: the loop ends converged at the first accepted step whose point meets
    the test, with the test's reason, and without the final power pass; the same loop without it
    goes on past that step along the same path."""
    from tpc.algorithms.sca import StopWhen

    bs_xy = [(-60.0, 40.0), (70.0, -30.0)]
    sc = crossing_scenario(2, bs_xy, N=41)
    q_h = np.array([[x, y, 100.0] for x, y in bs_xy]).T
    q_h[2] = 100.0 + 20.0 * np.arange(sc.K)
    block, q0, p0 = crossing_flight(sc, q_h)
    free = Settings()
    full = rate_sca(block, q0, p0, free, stage="flight", tol=1e-9, max_iter=6, observer=Observer(), power_pass=True)
    seen = []

    def second_step(q, p):
        seen.append(1)
        return len(seen) == 2

    cut = rate_sca(block, q0, p0, free, stage="flight", tol=1e-9, max_iter=6, observer=Observer(), power_pass=True,
                   stop_when=StopWhen(second_step, "the second step"))
    assert cut.outcome is LoopOutcome.CONVERGED and cut.reason == "iteration 2: the second step"
    assert cut.iterations == 2 < full.iterations
    assert [h.true_objective for h in cut.history] == [h.true_objective for h in full.history][:3]
    assert all(h.solver_status != "power_pass" for h in cut.history)
