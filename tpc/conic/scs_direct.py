"""SCS on the standard form: the last attempt of every step, on the very cone program the direct
Clarabel backend built (:class:`tpc.conic.standard_form.ConeProgram`, cached on the description).

The cvxpy pattern (``reductions/solvers/conic_solvers/scs_conif.py``): the interface receives
standard-form data ``min c'x  s.t.  A x + s = b,  s in K``, maps the cones and the status, and
never re-poses a constraint. Clarabel's cone order (zero | nonnegative | second-order |
exponential) is SCS's, and both write the exponential cone as {(x, y, z): y e^(x/y) <= z}, so A
and b pass as they are.
"""

from __future__ import annotations

import numpy as np
import scs

from tpc.conic.clarabel_direct import program
from tpc.conic.standard_form import ConeProgram
from tpc.conic.attempt import Attempt, AttemptOptions
from tpc.conic.subproblem import Description

#: SCS's ``status_val`` in CVXPY's names, so :data:`tpc.conic.step_solver.STATUS_POLICY` applies.
STATUS_NAMES = {
    1: "optimal",
    2: "optimal_inaccurate",
    -1: "unbounded",
    -6: "unbounded_inaccurate",
    -2: "infeasible",
    -7: "infeasible_inaccurate",
    -3: "solver_error",  # indeterminate
    -4: "solver_error",  # failure
    -5: "solver_error",  # interrupted
    0: "user_limit",
}


def scs_cones(prog: ConeProgram) -> dict:
    """The program's cone dimensions in SCS's keys."""
    d = prog.dims
    return {"z": int(d["zero"]), "l": int(d["nonneg"]), "q": [int(s) for s in d["soc"]], "ep": int(d["exp"])}


def solve_attempt(desc: Description, opts: AttemptOptions) -> Attempt:
    """One SCS attempt on ``desc``'s standard form (built once per description, shared with the
    Clarabel attempts).

    Returns
    -------
    Attempt
        In solver units, as :func:`tpc.conic.clarabel_direct.solve_attempt` returns them.
    """
    prog, build_s = program(desc)
    solver = scs.SCS({"A": prog.A, "b": prog.b, "c": prog.c}, scs_cones(prog), verbose=False,
                     eps_abs=opts.tol, eps_rel=opts.tol, max_iters=opts.max_iter)
    sol = solver.solve()
    info = sol["info"]
    status = STATUS_NAMES.get(int(info["status_val"]), "solver_error")
    solve_s, iters = float(info["solve_time"]) / 1e3, int(info["iter"])
    x = np.asarray(sol["x"])
    lay = desc.layout
    n_cols = lay.n_var if prog.columns is None else prog.columns.size
    if status not in ("optimal", "optimal_inaccurate") or x.size != n_cols or not np.all(np.isfinite(x)):
        return Attempt(status, solve_time_s=solve_s, iterations=iters, compile_time_s=build_s,
                       detail=str(info.get("status", "")))
    x = prog.full_x(x)
    obj_val = float(prog.c @ sol["x"]) + prog.offset
    xs = np.stack([x[lay.x[c]] for c in range(3)])
    if desc.kind == "rate":
        return Attempt(status, xs, a=x[lay.a], objective=-obj_val, solve_time_s=solve_s, iterations=iters,
                       compile_time_s=build_s)
    return Attempt(status, xs, slack=np.maximum(x[lay.slack], 0.0), objective=obj_val, solve_time_s=solve_s,
                   iterations=iters, compile_time_s=build_s)


__all__ = ["solve_attempt", "scs_cones", "STATUS_NAMES"]
