"""tpc.conic.subproblem: backend-neutral descriptions of the convex steps (the catalogue that both
backends solve is tests/test_subproblems.py)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import line_layout as _line
from tpc.algorithms.jacobi import GroupTask, group_step, uav_groups
from tpc.algorithms.power import allocate_power
from tpc.conic.clarabel_direct import rate_program
from tpc.conic.step_solver import SOLVE_ATTEMPTS
from tpc.conic.subproblem import describe_rate_step
from tpc.model.block import Block
from tpc.model.settings import Settings


def test_regroup_is_describe_for_the_other_group(flight):
    """tpc.conic.subproblem.regroup (the parallel mode describes a worker's groups once): the program of
    a re-grouped description is bit-identical to the one described for that group, with and
    without a working set and the linearised step; and the batch map equals one task per group."""
    from tpc.algorithms.jacobi import group_steps
    from tpc.conic.subproblem import regroup

    block, q0, p0 = flight
    sc, st_ = block.scenario, Settings()
    p = allocate_power(sc, q0, p0)
    p[2, ::3] = 0.0
    rows = np.random.default_rng(0).random((6, block.M)) < 0.5
    base = describe_rate_step(block, q0, p, st_, moving_uavs=np.array([True, False, False, False]))
    for moving in (np.array([False, True, False, False]), np.array([True, False, True, False])):
        for r in (None, rows):
            for lin in (False, True):
                a = rate_program(regroup(base, moving, separation_rows=r, linearised_others=lin))
                b = rate_program(describe_rate_step(block, q0, p, st_, moving_uavs=moving, separation_rows=r,
                                                    linearised_others=lin))
                assert (a.A != b.A).nnz == 0 and np.array_equal(a.b, b.b) and np.array_equal(a.c, b.c)
                assert a.dims == b.dims and a.offset == b.offset
    with pytest.raises(ValueError, match="moving_uavs"):
        regroup(base, np.ones(4, dtype=bool))
    groups = uav_groups(sc, 0)
    one = [group_step(GroupTask(block, q0, p, st_, (g,), SOLVE_ATTEMPTS, rows)) for g in groups]
    batch = group_steps(GroupTask(block, q0, p, st_, tuple(groups), SOLVE_ATTEMPTS, rows))
    assert all(np.array_equal(x.q, y.q) and np.array_equal(x.p, y.p) for x, y in zip(one, batch))


def test_a_wrong_expansion_shape_names_the_argument():
    sc = _line(2)
    block = Block(scenario=sc, M=2, left=sc.uav_start_m.T.copy(), right=None)
    with pytest.raises(ValueError, match="q_bar"):
        describe_rate_step(block, np.zeros((3, 2, 3)), np.ones((2, 2)), Settings())
