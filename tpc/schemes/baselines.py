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

from tpc.model import channel
from tpc.model.checker import CheckReport, check
from tpc.core.errors import SolverError
from tpc.model.objective import Objective
from tpc.model.scenario import Scenario


def _pose_objective(ca, opti, objective: Objective, avg: list):
    """Objective (and minimum-rate rows) over the average rates ``avg`` (CasADi expressions, nats);
    returns the epigraph variable of max-min (None otherwise)."""
    K = len(avg)
    w = objective.uav_weights(K)
    r = objective.min_rates(K) * np.log(2.0)
    for k in range(K):
        if r[k] > 0:
            opti.subject_to(avg[k] >= r[k])
    if objective.kind in ("sum", "weighted"):
        opti.minimize(-sum(w[k] * avg[k] for k in range(K)) / float(np.sum(w)))
        return None
    if objective.kind == "max-min":
        t = opti.variable()
        for k in range(K):
            opti.subject_to(avg[k] >= w[k] * t)
        opti.minimize(-t)
        return t
    opti.minimize(-sum(w[k] * ca.log(avg[k]) for k in range(K)) / float(np.sum(w)))
    return None


@dataclasses.dataclass
class NLPResult:
    q: np.ndarray  # [3, K, N+2] metres
    p: np.ndarray  # [K, N+2] watts
    check: CheckReport
    status: str
    iterations: int
    wall_time_s: float


def solve_ipopt(scenario: Scenario, q0: np.ndarray, p0: np.ndarray, *, max_iter: int = 3000,
                tol: float = 1e-8, length_scale_m: float = 100.0, objective: Objective | None = None) -> NLPResult:
    """IPOPT on the full-horizon problem from (q0 [3, K, N+2], p0 [K, N+2]); checked result.

    ``objective`` (model §10; default the seed's sum): over the UAVs' average rates R_k (nats),
    ``weighted`` maximises sum_k w_k R_k, ``max-min`` is posed in epigraph form (maximise t subject
    to R_k >= w_k t, Wu, Zeng and Zhang 2018), ``proportional`` maximises sum_k w_k ln R_k, and
    minimum rates are constraints R_k >= r_k."""
    try:
        import casadi as ca
    except ImportError:  # pragma: no cover - the extra is pinned in requirements.lock
        raise SolverError("baseline 'ipopt': casadi is not installed; pip install '.[baselines]'") from None
    sc = scenario
    K, N, L = sc.K, sc.slots, length_scale_m
    gamma = channel.scaled_gain(sc, L)
    bs = sc.bs_m / L
    start = sc.uav_start_m.T / L
    t0 = time.perf_counter()
    opti = ca.Opti()
    X = [opti.variable(K, N) for _ in range(3)]
    Pw = opti.variable(K, N)  # power / P_max
    obj = 0
    avg = []  # each UAV's average rate in nats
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
        rate = ca.sum2(ca.log(1 + sig / (1 + interf)))
        obj = obj + rate
        avg.append(rate / N)
    epigraph = None
    if objective is None or objective.is_plain_sum:
        opti.minimize(-obj / (K * N))
    else:
        epigraph = _pose_objective(ca, opti, objective, avg)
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
    if epigraph is not None:  # max-min: t starts at its bound, min_k R_k / w_k at the start
        start_avg = check(sc, q0, p0).rates_bps_hz.mean(axis=1) * np.log(2.0)
        opti.set_initial(epigraph, float(np.min(start_avg / objective.uav_weights(K))))
    opti.set_initial(Pw, p0[:, 1:N + 1] / sc.p_max_w)
    ipopt_opts = {"max_iter": max_iter, "tol": tol, "print_level": 0, "sb": "yes"}
    if objective is not None and objective.kind == "proportional":
        # ln of each UAV's average rate couples every slot: the exact Hessian is dense (K N)^2, and
        # on seed-k4 (K N = 1284) one run took over 30 minutes; a quasi-Newton Hessian instead
        ipopt_opts["hessian_approximation"] = "limited-memory"
    opti.solver("ipopt", {"print_time": False}, ipopt_opts)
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


def tdma_power(scenario: Scenario) -> np.ndarray:
    """[K, N+2] round-robin TDMA power: in decision slot n (1..N) only UAV n mod K transmits, at
    P_max; slots 0 and N+1 (not decisions) are 0."""
    K, N = scenario.K, scenario.N
    p = np.zeros((K, N + 2))
    n = np.arange(1, N + 1)
    p[n % K, n] = scenario.p_max_w
    return p


def solve_tdma(scenario: Scenario, q: np.ndarray, objective: Objective | None = None) -> NLPResult:
    """Orthogonal TDMA on the trajectory q [3, K, N+2]: in every decision slot exactly one UAV
    transmits, at P_max, and the schedule maximises ``objective`` (default the sum) of the average
    rates: the time split is the LP of :func:`tpc.algorithms.share.share_power` over the K
    single-UAV patterns (a vertex, rounded per slot; for max-min the time split is the LP's). No
    interference, so the positions matter only through each UAV's own link. Checked result."""
    from tpc.algorithms.sca import block_objective
    from tpc.algorithms.share import share_power
    from tpc.model.block import Block

    t0 = time.perf_counter()
    sc, N, K = scenario, scenario.slots, scenario.K
    obj = objective or Objective()
    start = sc.uav_start_m.T.copy()
    block = Block(scenario=sc, M=N, left=start, right=start, objective=obj if not obj.is_plain_sum else
                  Objective("weighted", weights=(1.0,) * K))
    rr = np.arange(N) % K  # a round-robin start: one UAV per slot
    p0 = np.zeros((K, N))
    p0[rr, np.arange(N)] = sc.p_max_w
    pn = share_power(block, q[:, :, 1:N + 1], p0, block_objective, patterns=np.eye(K, dtype=bool))
    p = np.zeros((K, N + 2))
    p[:, 1:N + 1] = pn
    report = check(sc, q, p)
    return NLPResult(q.copy(), p, report, "tdma", 0, time.perf_counter() - t0)
