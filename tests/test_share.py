"""tpc.algorithms.share: the time-sharing power pass never lowers the objective and time-shares
under max-min (model §10)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings as hsettings, strategies as st

from tests.helpers import OBJECTIVES, line3 as _line3, objective_block as _block, tiny
from tpc.algorithms.sca import block_objective
from tpc.algorithms.share import share_power
from tpc.model.objective import Objective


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
