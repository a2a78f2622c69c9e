"""tpc.conic.standard_form: the solver-neutral cone program and its transforms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest


def test_eliminate_substitutes_a_bounded_column_and_keeps_the_optimum():
    """standard_form.eliminate on a small LP: min -t - x/2 s.t. t <= 3 - x, 0 <= x <= 1 (columns
    x, t, u; u held). Substituting t's bound leaves min -(3 - x) - x/2: the same optimum (x = 0,
    value -3), t recovered by full_x; a column whose cost pushes it away from its bound is refused."""
    import clarabel
    import scipy.sparse as sp

    from tpc.conic.standard_form import ConeProgram, eliminate

    # rows: t + x <= 3 ; -x <= 0 ; x <= 1   (A z + s = b, s >= 0), columns [x, t] of layout [x, u, t]
    A = sp.csc_matrix(np.array([[1.0, 1.0], [-1.0, 0.0], [1.0, 0.0]]))
    prog = ConeProgram(sp.csc_matrix((2, 2)), np.array([-0.5, -1.0]), A, np.array([3.0, 0.0, 1.0]),
                       [clarabel.NonnegativeConeT(3)], {"zero": 0, "nonneg": 3, "soc": [], "exp": 0}, 0.0,
                       columns=np.array([0, 2]), held=np.array([0.0, 7.0, 0.0]), offset=0.25)

    def solve(p):
        opts = clarabel.DefaultSettings()
        opts.verbose = False
        sol = clarabel.DefaultSolver(p.P, p.c, p.A, p.b, p.cones, opts).solve()
        assert str(sol.status) == "Solved"
        return sol.obj_val + p.offset, p.full_x(np.asarray(sol.x))

    f0, x0 = solve(prog)
    small = eliminate(prog, np.array([2]))
    assert small.A.shape == (2, 1) and small.dims["nonneg"] == 2 and small.columns.tolist() == [0]
    f1, x1 = solve(small)
    assert f1 == pytest.approx(f0, abs=1e-7) == pytest.approx(-3.0 + 0.25, abs=1e-7)
    assert np.allclose(x1, x0, atol=1e-6) and x1[1] == 7.0  # t = 3 - x recovered; the held column kept
    with pytest.raises(ValueError, match="unbounded"):
        eliminate(dataclasses.replace(prog, c=np.array([-0.5, 1.0])), np.array([2]))
    with pytest.raises(ValueError, match="more than one entry"):
        eliminate(prog, np.array([0]))
