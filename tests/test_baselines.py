"""tpc.schemes.baselines per objective: TDMA's time split is the max-min LP, IPOPT in epigraph
form, the full-horizon SCA under max-min (model §10)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import line3 as _line3, tiny
from tpc.model import rates as model
from tpc.model.checker import check, evaluate_objective
from tpc.model.objective import Objective
from tpc.model.settings import Settings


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
