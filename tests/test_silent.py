"""tpc.algorithms.silent: detours for a UAV that is silent at the hover (straight paths, the best
detour)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import tiny
from tests.helpers import JOINT_LAYOUTS as SMALL
from tests.helpers import coord_m as coord
from tests.helpers import solved_flight as _solved_flight


@settings(max_examples=25)
@given(n=st.integers(1, 40), data=st.data())
def test_straight_path_keeps_the_speed_limits(n, data):
    """Property: every step of a detour path is within the level and vertical speed limits, and
    the path ends at the target once there are enough slots."""
    from tpc.algorithms.silent import straight_path

    sc = tiny(K=2, N=4)
    start = np.array([data.draw(coord), data.draw(coord), data.draw(st.floats(100.0, 200.0))])
    target = np.array([data.draw(coord), data.draw(coord), data.draw(st.floats(100.0, 200.0))])
    path = np.concatenate([start[:, None], straight_path(sc, start, target, n)], axis=1)
    step = np.diff(path, axis=1)
    assert np.all(np.hypot(step[0], step[1]) <= sc.v_level_mps * sc.slot_s * (1 + 1e-12))
    assert np.all(step[2] <= sc.v_ascend_mps * sc.slot_s * (1 + 1e-12))
    assert np.all(-step[2] <= sc.v_descend_mps * sc.slot_s * (1 + 1e-12))
    need = max(np.hypot(*(target[:2] - start[:2])) / (sc.v_level_mps * sc.slot_s),
               abs(target[2] - start[2]) / (min(sc.v_ascend_mps, sc.v_descend_mps) * sc.slot_s))
    if n >= need * 1.01 + 1:
        np.testing.assert_allclose(path[:, -1], target, atol=1e-9)


@pytest.mark.parametrize("K,seed", SMALL)
def test_a_detour_is_feasible_and_better_or_none(K, seed):
    """best_detour returns None or a trajectory that satisfies every constraint exactly and whose
    true objective beats the iterate's, for every UAV of a solved small layout."""
    from tpc.algorithms.sca import block_objective, block_worst_residual
    from tpc.algorithms.silent import best_detour

    block, q, p, f = _solved_flight(K, seed)
    for k in range(K):
        d = best_detour(block, q, p, k, f)
        if d is not None:
            assert block_worst_residual(block, d.q, d.p) <= 0.0
            assert d.objective == pytest.approx(block_objective(block, d.q, d.p), rel=1e-12)
            assert d.objective > f
