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


def _lp():
    """min -x0 - 2 x1  s.t.  x0 + x1 <= 4, x0 <= 3, x1 <= 2, -x0 <= 0, -x1 <= 0 (optimum -6 at (2, 2))."""
    import clarabel
    import scipy.sparse as sp

    from tpc.conic.standard_form import ConeProgram

    A = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]))
    return ConeProgram(sp.csc_matrix((2, 2)), np.array([-1.0, -2.0]), A, np.array([4.0, 3.0, 2.0, 0.0, 0.0]),
                       [clarabel.NonnegativeConeT(5)], {"zero": 0, "nonneg": 5, "soc": [], "exp": 0}, 0.0)


def _clarabel(prog):
    import clarabel

    opts = clarabel.DefaultSettings()
    opts.verbose = False
    sol = clarabel.DefaultSolver(prog.P, prog.c, prog.A, prog.b, prog.cones, opts).solve()
    assert str(sol.status) == "Solved"
    return sol.obj_val + prog.offset, prog.full_x(np.asarray(sol.x))


def test_restrict_holds_columns_and_drops_the_rows_left_without_a_variable():
    """restrict: x1 held at 1.5 moves into b, the rows on x1 alone go, the optimum over x0 is the
    full program's with x1 = 1.5 (x0 = 2.5, value -5.5), and full_x gives both columns back."""
    from tpc.conic.standard_form import restrict

    prog = _lp()
    f, x = _clarabel(prog)
    assert f == pytest.approx(-6.0, abs=1e-7) and np.allclose(x, [2.0, 2.0], atol=1e-6)
    held = np.array([False, True])
    small = restrict(prog, held, np.array([0.0, 1.5]))
    assert small.A.shape == (3, 1) and small.dims["nonneg"] == 3 and small.columns.tolist() == [0]
    np.testing.assert_allclose(small.b, [4.0 - 1.5, 3.0, 0.0])
    assert small.offset == pytest.approx(-3.0)
    f1, x1 = _clarabel(small)
    assert f1 == pytest.approx(-5.5, abs=1e-7) and np.allclose(x1, [2.5, 1.5], atol=1e-6)
    assert prog.full_x(x) is x  # an unrestricted program's solution is the layout's


def test_rows_accumulate_triplets_and_assemble_stacks_the_cone_families():
    from tpc.conic.standard_form import Rows, assemble

    zero, nonneg = Rows(), Rows()
    assert zero.add(1, 2.0, [(0, 1, 1.0), (0, 0, -1.0)]) == 0
    assert nonneg.add(2, [5.0, 6.0], [(np.array([0, 1]), np.array([0, 1]), 1.0)]) == 0
    assert nonneg.add(1, 7.0, [(0, 2, 3.0)]) == 2 and nonneg.n == 3
    out = assemble([("zero", zero), ("nonneg", nonneg)], 3)
    A, b, cones, dims = out
    np.testing.assert_array_equal(A.toarray(), [[-1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 3.0]])
    np.testing.assert_array_equal(b, [2.0, 5.0, 6.0, 7.0])
    assert dims == {"zero": 1, "nonneg": 3, "soc": [], "exp": 0} and len(cones) == 2
    soc = Rows()
    soc.add(6, 0.0, [(np.arange(6), np.arange(6) % 3, 1.0)])  # two cones of size 3
    _, _, cones, dims = assemble([("zero", Rows()), ("soc3", soc)], 3)
    assert dims == {"zero": 0, "nonneg": 0, "soc": [3, 3], "exp": 0} and len(cones) == 2  # empty families skipped
