"""A general NLP solver on the whole non-convex problem, for comparison: IPOPT through CasADi
(optional extra ``pip install .[baselines]``).

The full-horizon problem (6) as stated (model §2-§3), in the same scaled units as the SCA
(lengths / L, power / P_max), handed to IPOPT from a given initial point. IPOPT returns a local
point that may violate constraints; like every trajectory of this package, its answer goes
through the exact checker, and one that fails is reported as failed, never returned silently.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from tpc.checker import CheckReport, check
from tpc.errors import SolverError
from tpc.scenario import Scenario


@dataclasses.dataclass
class NLPResult:
    q: np.ndarray  # [3, K, N+2] metres
    p: np.ndarray  # [K, N+2] watts
    check: CheckReport
    status: str
    iterations: int
    wall_time_s: float


def solve_ipopt(scenario: Scenario, q0: np.ndarray, p0: np.ndarray, *, max_iter: int = 3000,
                tol: float = 1e-8, length_scale_m: float = 100.0) -> NLPResult:
    """IPOPT on the full-horizon problem from (q0 [3, K, N+2], p0 [K, N+2]); checked result."""
    try:
        import casadi as ca
    except ImportError:  # pragma: no cover - the extra is pinned in requirements.lock
        raise SolverError("baseline 'ipopt': casadi is not installed; pip install '.[baselines]'") from None
    sc = scenario
    K, N, L = sc.K, sc.slots, length_scale_m
    gamma = sc.gamma0_per_w * sc.p_max_w / L**2
    bs = sc.bs_m / L
    start = sc.uav_start_m.T / L
    t0 = time.perf_counter()
    opti = ca.Opti()
    X = [opti.variable(K, N) for _ in range(3)]
    Pw = opti.variable(K, N)  # power / P_max
    obj = 0
    for k in range(K):
        sig = None
        interf = 0
        for j in range(K):
            d = (X[0][j, :] - bs[k, 0]) ** 2 + (X[1][j, :] - bs[k, 1]) ** 2 + (X[2][j, :] - bs[k, 2]) ** 2
            term = gamma * Pw[j, :] / d
            if j == k:
                sig = term
            else:
                interf = interf + term
        obj = obj + ca.sum2(ca.log(1 + sig / (1 + interf)))
    opti.minimize(-obj / (K * N))
    opti.subject_to(opti.bounded(0, ca.vec(Pw), 1))
    opti.subject_to(opti.bounded(sc.h_min_m / L, ca.vec(X[2]), sc.h_max_m / L))
    seq = [ca.horzcat(start[c][:, None], X[c], start[c][:, None]) for c in range(3)]
    dx = [seq[c][:, 1:] - seq[c][:, :-1] for c in range(3)]
    step = sc.v_level_mps * sc.slot_s / L
    opti.subject_to(ca.vec(dx[0] ** 2 + dx[1] ** 2) <= step**2)
    opti.subject_to(opti.bounded(-sc.v_descend_mps * sc.slot_s / L, ca.vec(dx[2]), sc.v_ascend_mps * sc.slot_s / L))
    dmin2 = (sc.d_min_m / L) ** 2
    for j in range(K):
        for k in range(j + 1, K):
            sep = sum((X[c][k, :] - X[c][j, :]) ** 2 for c in range(3))
            opti.subject_to(ca.vec(sep) >= dmin2)
    for c in range(3):
        opti.set_initial(X[c], q0[c, :, 1:N + 1] / L)
    opti.set_initial(Pw, p0[:, 1:N + 1] / sc.p_max_w)
    opti.solver("ipopt", {"print_time": False}, {"max_iter": max_iter, "tol": tol, "print_level": 0, "sb": "yes"})
    try:
        sol = opti.solve()
        getter, status = sol.value, "Solve_Succeeded"
    except RuntimeError:
        getter, status = opti.debug.value, str(opti.return_status())
    stats = opti.stats()
    q = q0.copy()
    p = np.zeros_like(p0)
    for c in range(3):
        q[c, :, 1:N + 1] = np.asarray(getter(X[c])).reshape(K, N) * L
    p[:, 1:N + 1] = np.clip(np.asarray(getter(Pw)).reshape(K, N), 0.0, 1.0) * sc.p_max_w
    report = check(sc, q, p)
    return NLPResult(q, p, report, status, int(stats.get("iter_count", -1)), time.perf_counter() - t0)

