"""What a solver interface is asked and answers for one attempt on a description: the options
(:class:`AttemptOptions`: tolerance, iteration cap, Clarabel's switches, the KKT solver
:data:`CLARABEL_LINEAR_SOLVER`) and the answer in solver units (:class:`Attempt`). Which attempts
run, and what their statuses mean, is :mod:`tpc.conic.step_solver`; the descriptions are
:mod:`tpc.conic.subproblem`.
"""

from __future__ import annotations

import dataclasses

import numpy as np


#: Clarabel's KKT solver in both backends, fixed. Its default "auto" picks faer's supernodal LDL on large programs,
#: which runs on a rayon thread pool; a worker process forked after that (the hover candidates,
#: the red-black segments, the parallel mode's groups) inherits the pool's state without its
#: threads and waits for them forever inside its first large factorisation (seen at K = 32:
#: gdb shows the child in rayon_core::latch::LockLatch::wait_and_reset under
#: faer::sparse::linalg::cholesky). QDLDL is single-threaded and deterministic.
CLARABEL_LINEAR_SOLVER = "qdldl"


@dataclasses.dataclass(frozen=True)
class AttemptOptions:
    """Solver options of one attempt: Clarabel's ``tol_gap_abs = tol_gap_rel = tol_feas = tol``,
    ``max_iter``, ``equilibrate_enable``, ``iterative_refinement_enable`` and
    ``max_step_fraction``, or SCS's
    ``eps_abs = eps_rel = tol`` and ``max_iters``."""

    solver: str  # "clarabel" or "scs"
    tol: float
    max_iter: int
    equilibrate: bool = True  # Clarabel's equilibrate_enable
    refine: bool = True  # Clarabel's iterative_refinement_enable
    step_fraction: float = 0.99  # Clarabel's max_step_fraction


@dataclasses.dataclass
class Attempt:
    """One solver attempt on a description, in solver units (lengths / L). ``objective`` is the
    scaled program's optimal value: rate step maximised ``norm * (...)``, FPP step
    sum(slack) / dmin2. Mutable on purpose: fault-injection tests damage a real attempt's point."""

    status: str
    x: np.ndarray | None = None  # [3, K, M]
    a: np.ndarray | None = None  # [K, M] (rate step)
    slack: np.ndarray | None = None  # [P, M] (FPP step)
    objective: float | None = None
    solve_time_s: float = 0.0
    iterations: int | None = None
    compile_time_s: float = 0.0
    detail: str = ""
