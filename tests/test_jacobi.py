"""Issue 16: the parallel flight SCA across UAVs (tpc.algorithms.jacobi, model §6c): group steps,
the split separation rows, the monotone acceptance rule, worker and dask independence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import blas_threads as _blas_threads
from tests.helpers import Iterates, assert_like_whole_flight, package_identifiers, recorded_flight, tiny
from tpc.model import rates as model
from tpc.algorithms.jacobi import GroupTask, group_step, jacobi_sca, uav_groups
from tpc.algorithms.power import allocate_power
from tpc.algorithms.sca import block_objective, block_worst_residual, rate_sca
from tpc.model.objective import Objective
from tpc.model.block import Block
from tpc.conic.clarabel_direct import rate_program
from tpc.model.observe import Observer
from tpc.model.settings import Settings
from tpc.conic import step_solver
from tpc.conic.step_solver import SOLVE_ATTEMPTS, Attempt, solve_step
from tpc.conic.subproblem import describe_rate_step


@pytest.mark.parametrize("K,n", [(1, 0), (4, 0), (4, 2), (5, 2), (7, 3), (16, 4), (6, 9)])
def test_uav_groups_partition_the_uavs(K, n):
    sc = tiny(K=K, N=41)
    groups = uav_groups(sc, n)
    flat = np.concatenate(groups)
    assert sorted(flat.tolist()) == list(range(K))
    want = K if n <= 0 or n >= K else n
    assert len(groups) == want
    sizes = [g.size for g in groups]
    assert max(sizes) - min(sizes) <= 1
    assert [g.tolist() for g in groups] == [g.tolist() for g in uav_groups(sc, n)]  # deterministic


def test_group_step_holds_the_other_uavs_and_both_backends_agree(flight):
    """A group step changes only its UAVs; the Clarabel program with the held columns removed and
    the CVXPY program with them pinned by equalities have the same optimum; the restricted program
    is smaller than the whole one."""
    block, q0, p0 = flight
    st_ = Settings()
    p = allocate_power(block.scenario, q0, p0)
    moving = np.array([True, False, True, False])
    desc = describe_rate_step(block, q0, p, st_, moving_uavs=moving)
    whole = rate_program(describe_rate_step(block, q0, p, st_))
    part = rate_program(desc)
    assert part.A.shape[1] < whole.A.shape[1] and len(part.cones) < len(whole.cones)
    a = solve_step(desc)
    b = solve_step(desc, backend="cvxpy")
    assert a.q is not None and b.q is not None
    assert np.array_equal(a.q[:, ~moving], q0[:, ~moving]) and np.allclose(a.p[~moving], p[~moving], rtol=0, atol=1e-12)
    assert abs(a.objective - b.objective) <= 1e-5 * max(1.0, abs(a.objective)), (a.objective, b.objective)
    # a minorise-maximise step in the group's variables: the surrogate is tight at the expansion point
    assert block_objective(block, a.q, a.p) >= block_objective(block, q0, p) - 1e-9


def test_moving_uavs_all_is_the_whole_step(flight):
    block, q0, p0 = flight
    st_ = Settings()
    d_all = describe_rate_step(block, q0, p0, st_, moving_uavs=np.ones(4, dtype=bool))
    d = describe_rate_step(block, q0, p0, st_)
    assert d_all.moving_uavs is None
    assert np.array_equal(rate_program(d_all).A.toarray(), rate_program(d).A.toarray())
    with pytest.raises(ValueError, match="moving_uavs"):
        describe_rate_step(block, q0, p0, st_, moving_uavs=np.zeros(4, dtype=bool))
    with pytest.raises(ValueError, match="moving_uavs"):
        describe_rate_step(block, q0, p0, st_, moving_uavs=np.ones(3, dtype=bool))


def _colliding(seed: int):
    """A K = 4 layout built to make two groups {0, 3}, {1, 2} collide: each UAV's BS under a UAV of
    the other group, pairs across groups starting 22-30 m apart. (block, q, p)."""
    rng = np.random.default_rng(seed)
    K, M = 4, 6
    pos = np.array([[0.0, 0.0], [24.0, 0.0], [0.0, 26.0], [25.0, 27.0]]) + rng.uniform(-2, 2, (4, 2))
    z = np.full(K, 120.0) + rng.uniform(0, 2, K)
    bs = [[pos[(k + 1) % K][0], pos[(k + 1) % K][1], 0.0] for k in range(K)]
    sc = tiny(K=K, N=20, uav_start_m=[[*pos[k], z[k]] for k in range(K)], bs_m=bs)
    start = sc.uav_start_m.T.copy()
    q = np.repeat(start[:, :, None], M, axis=2)
    p = np.full((K, M), sc.p_max_w)
    return Block(scenario=sc, M=M, left=start, right=start.copy()), q, p


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), working_set=st.sampled_from(["all rows", "none", "random"]))
def test_groups_moved_at_once_keep_the_separation(seed, working_set):
    """Hypothesis: on layouts built to make the groups collide (_colliding), every group's step
    taken at once satisfies the linearised separation of every pair and the exact checker, also
    when each group starts from a working set of its rows (none of them, or a random part): a
    pruned step never lets through a separation violation the full row set would have prevented."""
    block, q, p = _colliding(seed)
    sc, K, M = block.scenario, block.scenario.K, block.M
    rows = {"all rows": None, "none": np.zeros((K * (K - 1) // 2, M), dtype=bool),
            "random": np.random.default_rng(seed + 1).random((K * (K - 1) // 2, M)) < 0.3}[working_set]
    st_ = Settings()
    groups = [np.array([0, 3]), np.array([1, 2])]  # every close pair is split
    steps = [group_step(GroupTask(block, q, p, st_, (g,), SOLVE_ATTEMPTS, rows)) for g in groups]
    assert all(s.q is not None for s in steps)
    qn, pn = q.copy(), p.copy()
    for s in steps:
        qn[:, s.group, :], pn[s.group, :] = s.q, s.p
    j, k = np.triu_indices(K, 1)
    db = q[:, k, :] - q[:, j, :]
    lin = 2.0 * np.einsum("cpm,cpm->pm", db, qn[:, k, :] - qn[:, j, :]) - np.einsum("cpm,cpm->pm", db, db)
    assert np.all(lin >= sc.d_min_m**2 * (1 - 1e-6))
    assert np.all(model.min_separation_m(block.with_anchors(qn)) >= sc.d_min_m * (1 - 1e-6))
    assert block_worst_residual(block, qn, pn) <= st_.check_tol


def test_a_working_set_step_adds_the_violated_rows_and_solves_the_whole_step():
    """A group step from an empty working set of separation rows (the colliding layout, where the
    unconstrained step would run the UAVs into each other) solves again with the rows its solution
    violated, ends with a point that satisfies every row and the surrogate optimum of the step
    with every row (up to the solver's tolerance), and builds fewer rows."""
    from tpc.conic.step_solver import solve_step as solve

    block, q, p = _colliding(3)
    K, M = block.scenario.K, block.M
    st_ = Settings()
    g = np.array([0, 3])
    moving = np.isin(np.arange(K), g)
    full = describe_rate_step(block, q, p, st_, moving_uavs=moving)
    ref = solve(full)
    step = group_step(GroupTask(block, q, p, st_, (g,), SOLVE_ATTEMPTS, np.zeros((K * (K - 1) // 2, M), dtype=bool)))
    assert step.rounds >= 2 and step.separation_rows < full.separation.sq.size
    qn = q.copy()
    qn[:, g, :] = step.q
    assert full.separation.slack(qn / full.scaled.L).min() >= -1e-7
    # the two steps' points: the same true objective, up to the solves' tolerance
    pn = p.copy()
    pn[g, :] = step.p
    assert ref.ok
    assert block_objective(block, qn, pn) == pytest.approx(block_objective(block, ref.q, ref.p), rel=1e-5)
    with pytest.raises(ValueError, match="separation_rows"):
        describe_rate_step(block, q, p, st_, moving_uavs=moving, separation_rows=np.zeros((2, M), dtype=bool))


def test_power_pass_split_over_slots_is_the_power_pass(flight):
    """jacobi._power_pass: the power pass with its slots split between workers is bit-identical
    to one call over every slot."""
    from tpc.algorithms.jacobi import _power_pass
    from tpc.run.pool import TaskRunner

    block, q0, p0 = flight
    sc = block.scenario
    p = p0 * np.random.default_rng(1).random(p0.shape)
    with TaskRunner(2) as runner:
        assert np.array_equal(_power_pass(runner, sc, q0, p), allocate_power(sc, q0, p))


def test_group_step_marks_silent_links_and_keeps_the_optimum(flight):
    """In a group step a link silent at the expansion point (the power pass's exact zeros) has its
    amplitude held at 0 and no interference cone (model §6c): a smaller program with the optimum
    of the unmarked one."""
    block, q0, p0 = flight
    sc = block.scenario
    st_ = Settings()
    p = allocate_power(sc, q0, p0)
    p[1, ::2] = 0.0  # UAV 1 silent in every other slot, UAV 2 throughout
    p[2, :] = 0.0
    moving = np.array([True, True, True, False])
    desc = describe_rate_step(block, q0, p, st_, moving_uavs=moving)
    assert np.array_equal(desc.silent, p == 0.0) and not desc.interference.ell_floor
    jj = desc.interference.jj
    assert np.array_equal(desc.interference.keep, ~(p == 0.0)[jj, :])
    # the same step without the marks: every amplitude a variable, every interference cone built
    keep_all = dataclasses.replace(desc.interference, keep=np.ones_like(desc.interference.keep))
    plain = dataclasses.replace(desc, silent=np.zeros_like(desc.silent), interference=keep_all, cache={})
    P_mark, P_plain = rate_program(desc), rate_program(plain)
    assert len(P_mark.cones) < len(P_plain.cones) and P_mark.A.shape[1] < P_plain.A.shape[1]
    a, b = solve_step(desc), solve_step(plain)
    assert a.ok and b.ok
    assert a.objective == pytest.approx(b.objective, rel=1e-6)
    assert np.all(a.p[p == 0.0] == 0.0) and np.all(b.p[p == 0.0] <= 1e-6 * sc.p_max_w)


def test_parallel_mode_reaches_the_whole_flight_objective_monotone_and_feasible(flight):
    block, q0, p0 = flight
    par = assert_like_whole_flight(jacobi_sca, block, q0, p0, Settings(flight_mode="parallel"), max_iter=60)
    first = par.history[1]
    # the first step from the whole-flight start is a joint step of all groups (issue 28: None, the
    # power-pass-only or single-group fallback, would mean the joint step failed at every size)
    assert first.groups and "4 groups" in first.groups and first.step_size in (1.0, 0.5, 0.25)


@pytest.mark.parametrize("failing", ["uav0", "all"])
def test_a_failed_group_sits_out_without_scs_unless_every_group_failed(flight, monkeypatch, failing):
    """Group steps run the interior-point attempts only: a group none of them solves keeps its
    UAVs at the expansion point for that iteration and SCS is not called; only when no group is
    solved are the groups retried with SCS. Either way the iterates stay feasible and monotone."""
    block, q0, p0 = flight
    real, calls = step_solver._run_attempt, []

    def patched(desc, attempt):
        group = None if desc.moving_uavs is None else tuple(np.flatnonzero(desc.moving_uavs).tolist())
        calls.append((group, attempt))
        if group is not None and attempt != "scs" and (failing == "all" or 0 in group):
            return Attempt("solver_error")
        return real(desc, attempt)

    monkeypatch.setattr(step_solver, "_run_attempt", patched)
    obs = Iterates()
    # parallel_workers = 1: the patched attempts (and their calls) in this process, not in workers
    res = jacobi_sca(block, q0, p0, Settings(flight_mode="parallel", parallel_workers=1), stage="par", tol=1e-12,
                     max_iter=2, observer=obs, power_pass=True)
    scs = [g for g, a in calls if a == "scs"]
    f = res.objective_history()
    assert all(b >= a for a, b in zip(f, f[1:])) and f[-1] > f[0]
    assert all(block_worst_residual(block, q[:, :, 1:1 + block.M], p) <= 1e-6 for _, q, p in obs.seen)
    if failing == "uav0":
        assert scs == [] and "3/4 solved" in res.history[1].groups
    else:  # every group failed the interior-point attempts: each was retried with SCS
        assert sorted(set(scs)) == sorted(tuple(g.tolist()) for g in uav_groups(block.scenario, 0))
        assert any(r["attempt"] == "clarabel" for r in res.history[1].retries)


def test_fast_group_attempt_reaches_the_default_attempts_optimum(flight):
    """parallel_fast_solve: the fast attempt (Clarabel without iterative refinement, tolerance
    max(1e-5, solver_tol)) solves a group step to the default attempt's optimum within its looser
    tolerance; it is used on the direct Clarabel backend only."""
    from tpc.conic import clarabel_direct
    from tpc.algorithms.jacobi import GROUP_ATTEMPTS, group_attempts
    from tpc.conic.step_solver import FAST_ATTEMPT, FAST_TOL, attempt_options

    block, q0, p0 = flight
    st_ = Settings()
    fast, base = attempt_options(FAST_ATTEMPT, st_), attempt_options("clarabel", st_)
    assert not fast.refine and base.refine and fast.tol == max(FAST_TOL, st_.solver_tol) > base.tol
    assert attempt_options(FAST_ATTEMPT, st_.replace(solver_tol=1e-4)).tol == 1e-4  # never tighter than asked
    p = allocate_power(block.scenario, q0, p0)
    desc = describe_rate_step(block, q0, p, st_, moving_uavs=np.array([False, True, True, False]))
    a = clarabel_direct.solve_attempt(dataclasses.replace(desc, cache={}), base)
    b = clarabel_direct.solve_attempt(dataclasses.replace(desc, cache={}), fast)
    assert a.status == "optimal" and b.status in ("optimal", "optimal_inaccurate"), (a.status, b.status)
    assert abs(b.objective - a.objective) <= 1e-5 * max(1.0, abs(a.objective)), (a.objective, b.objective)
    assert group_attempts(st_)[0] == FAST_ATTEMPT
    assert group_attempts(st_.replace(backend="cvxpy")) == group_attempts(st_.replace(parallel_fast_solve=False))
    assert group_attempts(st_.replace(parallel_fast_solve=False)) == GROUP_ATTEMPTS


@pytest.mark.parametrize("fast", [True, False])
def test_group_steps_try_the_fast_attempt_first_and_fall_back(flight, monkeypatch, fast):
    """With parallel_fast_solve every group step runs the fast attempt first and, when it fails,
    the default attempts (the iterates stay monotone and feasible); without it the fast attempt is
    never run."""
    from tpc.algorithms.jacobi import GROUP_ATTEMPTS, group_attempts
    from tpc.conic.step_solver import FAST_ATTEMPT

    block, q0, p0 = flight
    st_ = Settings(flight_mode="parallel", parallel_fast_solve=fast, parallel_workers=1)  # patched here, not in workers
    assert group_attempts(st_) == ((FAST_ATTEMPT,) if fast else ()) + GROUP_ATTEMPTS
    real, calls = step_solver._run_attempt, []

    def patched(desc, attempt):
        group = None if desc.moving_uavs is None else tuple(np.flatnonzero(desc.moving_uavs).tolist())
        calls.append((group, attempt))
        if group == (0,) and attempt == FAST_ATTEMPT:
            return Attempt("solver_error")
        return real(desc, attempt)

    monkeypatch.setattr(step_solver, "_run_attempt", patched)
    obs = Iterates()
    res = jacobi_sca(block, q0, p0, st_, stage="par", tol=1e-12, max_iter=2, observer=obs, power_pass=True)
    f = res.objective_history()
    assert all(b >= a for a, b in zip(f, f[1:])) and f[-1] > f[0]
    assert all(block_worst_residual(block, q[:, :, 1:1 + block.M], p) <= 1e-6 for _, q, p in obs.seen)
    firsts = {}
    for group, attempt in calls:
        if group is not None:
            firsts.setdefault(group, attempt)
    assert len(firsts) == block.scenario.K
    assert set(firsts.values()) == {FAST_ATTEMPT if fast else "clarabel"}
    assert ((FAST_ATTEMPT in {a for _, a in calls}) == fast)
    if fast:  # group 0's fast attempt failed each time and its step came from the default attempt
        assert "4/4 solved" in res.history[1].groups
        assert [r["attempt"] for r in res.history[1].retries] == [FAST_ATTEMPT], [(r["group"], r["status"]) for r in res.history[1].retries]


def test_linearised_group_step_is_smaller_tight_and_an_ascent_direction(flight):
    """parallel_group_step = "linearised" (model §6c): the program keeps the group's own BSs'
    exponential cones only; at the expansion point its value is the surrogate group program's and
    every row holds; the step moves only the group's UAVs; and its displacement is an ascent
    direction of the true objective (a short step along it never loses, and gains for some UAV)."""
    from tpc.conic.clarabel_direct import _expansion_vector

    block, q0, p0 = flight
    st_ = Settings()
    sc = block.scenario
    p = allocate_power(sc, q0, p0)
    f0 = block_objective(block, q0, p)
    gains = []
    for k in range(sc.K):
        moving = np.zeros(sc.K, dtype=bool)
        moving[k] = True
        full = describe_rate_step(block, q0, p, st_, moving_uavs=moving)
        lin = describe_rate_step(block, q0, p, st_, moving_uavs=moving, linearised_others=True)
        P_full, P_lin = rate_program(full), rate_program(lin)
        assert P_lin.dims["exp"] <= block.M < P_full.dims["exp"]
        z = _expansion_vector(lin)
        values = []
        for P in (P_full, P_lin):
            zz = z[P.columns]
            slack = (P.b - P.A @ zz)[:P.dims["zero"] + P.dims["nonneg"]]
            assert slack[P.dims["zero"]:].min(initial=0.0) >= -1e-9
            values.append(P.c @ zz + P.offset)
        # the eliminated t's cost sits in the linearised program's offset, the t at their tangents
        assert values[1] == pytest.approx(values[0], rel=1e-10, abs=1e-10)
        step = solve_step(lin)
        assert step.ok
        assert np.array_equal(step.q[:, ~moving], q0[:, ~moving]) and np.allclose(step.p[~moving], p[~moving], rtol=0, atol=1e-12)
        a, a1 = np.sqrt(p), np.sqrt(step.p)
        dq, da = step.q - q0, a1 - a
        gains.append(max(block_objective(block, q0 + g * dq, np.clip(a + g * da, 0, None) ** 2) for g in (1e-2, 1e-3)) - f0)
    assert min(gains) >= -1e-9 * abs(f0) and max(gains) > 0.0, gains
    with pytest.raises(ValueError, match="linearised_others"):
        describe_rate_step(block, q0, p, st_, linearised_others=True)
    with pytest.raises(ValueError, match="parallel_group_step"):
        solve_step(describe_rate_step(block, q0, p, st_, moving_uavs=np.array([True, False, False, False]),
                                      linearised_others=True), backend="cvxpy")


def test_surrogate_parallel_mode_reaches_the_whole_flight_objective_monotone_and_feasible(flight):
    """parallel_group_step = "surrogate" (the default is "linearised", tested above)."""
    block, q0, p0 = flight
    assert Settings().parallel_group_step == "linearised"
    par = assert_like_whole_flight(jacobi_sca, block, q0, p0,
                                   Settings(flight_mode="parallel", parallel_group_step="surrogate"), max_iter=60)
    assert par.history[1].groups and "4 groups" in par.history[1].groups


def test_the_linearised_group_step_switch_has_one_name():
    """Issue 28, names: the switch behind ``parallel_group_step = "linearised"`` is spelled
    ``linearised_others`` everywhere in the code (the description's field, the keyword of
    describe_rate_step, regroup and solve_rate_step), not also linear_others / linearise_others."""
    import inspect

    from tpc.conic.step_solver import solve_rate_step
    from tpc.conic.subproblem import RateStep, regroup

    assert not {"linear_others", "linearise_others"} & package_identifiers()
    assert "linearised_others" in {f.name for f in dataclasses.fields(RateStep)}
    for fn in (describe_rate_step, regroup, solve_rate_step):
        assert "linearised_others" in inspect.signature(fn).parameters, fn.__name__
    assert Settings().parallel_group_step == "linearised"  # the user's setting and its value stay


def test_the_uavs_a_group_step_moves_are_not_called_free():
    """Issue 28, names: "free" means the slots that move (``Block.free_slice``, ``residuals``'
    ``free_slots``); the UAVs a group step moves are ``moving_uavs`` (the keyword and the
    description's field), no bare ``free`` / ``free_uavs`` left in the code."""
    import inspect

    from tpc.conic.step_solver import solve_rate_step
    from tpc.conic.subproblem import RateStep, regroup

    assert not {"free", "free_uavs"} & package_identifiers()
    assert "moving_uavs" in {f.name for f in dataclasses.fields(RateStep)}
    for fn in (describe_rate_step, regroup, solve_rate_step):
        assert "moving_uavs" in inspect.signature(fn).parameters, fn.__name__


def test_linearised_group_step_uses_the_surrogate_under_scs(flight, monkeypatch):
    """The SCS fallback (and the CVXPY backend) solve the surrogate group step, never the
    linearised one."""
    block, q0, p0 = flight
    seen = []
    real = step_solver._run_attempt

    def patched(desc, attempt):
        seen.append((attempt, desc.linearised_others))
        return real(desc, attempt) if attempt != "scs" else Attempt("solver_error")  # (SCS: not its point)

    monkeypatch.setattr(step_solver, "_run_attempt", patched)
    st_ = Settings(flight_mode="parallel", parallel_group_step="linearised")
    p = allocate_power(block.scenario, q0, p0)
    g = np.array([1])
    group_step(GroupTask(block, q0, p, st_, (g,), ("scs",), None))
    group_step(GroupTask(block, q0, p, st_, (g,), ("clarabel",), None))
    group_step(GroupTask(block, q0, p, st_.replace(backend="cvxpy"), (g,), ("clarabel",), None))
    assert seen == [("scs", False), ("clarabel", True), ("clarabel", False)]


@pytest.mark.parametrize("group_step_kind", ["surrogate", "linearised"])
def test_parallel_bit_identical_for_1_and_2_workers(flight, group_step_kind):
    block, q0, p0 = flight
    out = []
    for workers in (1, 2):
        st_ = Settings(flight_mode="parallel", uav_groups=2, parallel_workers=workers, parallel_group_step=group_step_kind)
        out.append(jacobi_sca(block, q0, p0, st_, stage="par", tol=1e-4, max_iter=3, observer=Observer(),
                              power_pass=True))
    assert np.array_equal(out[0].q, out[1].q) and np.array_equal(out[0].p, out[1].p)
    assert out[0].objective_history() == out[1].objective_history()
    assert "2 processes" in out[1].history[1].groups and "serial" in out[0].history[1].groups


def test_local_workers_and_their_parent_run_one_blas_thread():
    """tpc.run.cores.limit_blas_threads: each local worker, and the process that started them
    while they run, uses one BLAS thread (OpenBLAS's own threads contended with the workers for
    the cores); the parent's limit is restored when the runner closes."""
    from tpc.run.pool import TaskRunner

    before = _blas_threads()
    assert before, "NumPy's BLAS is not visible to threadpoolctl"
    with TaskRunner(2) as runner:
        assert runner.pool is not None
        inside = runner.map(_blas_threads, [0, 1])
        here = _blas_threads()
    assert inside == [[1] * len(before)] * 2 and here == [1] * len(before)
    assert _blas_threads() == before


def test_parallel_on_a_dask_cluster_matches_local(flight):
    distributed = pytest.importorskip("distributed")
    block, q0, p0 = flight
    st_ = Settings(flight_mode="parallel", uav_groups=2)
    local = jacobi_sca(block, q0, p0, st_, stage="par", tol=1e-4, max_iter=2, observer=Observer(), power_pass=True)
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = jacobi_sca(block, q0, p0, st_.replace(parallel_scheduler=cluster.scheduler_address), stage="par",
                            tol=1e-4, max_iter=2, observer=Observer(), power_pass=True)
    assert np.array_equal(local.q, remote.q) and np.array_equal(local.p, remote.p)
    assert "dask" in remote.history[1].groups


def test_recording_of_a_parallel_run_shows_the_step_lengths(tmp_path):
    pytest.importorskip("rerun")
    sol, loop, slug, by = recorded_flight(tmp_path / "par.rrd", flight_mode="parallel", uav_groups=2)
    assert sol.check.ok
    its = [r for r in loop.history if r.groups]
    assert its
    assert len(by[f"plots/{slug}/step_size"]) == sum(r.step_size is not None for r in its)
    logs = [str(r.data) for r in by[f"logs/{slug}"]]
    assert sum("2 groups of sizes" in t for t in logs) == len(its)


def test_parallel_switch_finishes_with_whole_flight_steps(flight):
    """parallel_switch: once a Jacobi iteration gains at most that much, whole-flight steps finish
    the loop; the iterates stay feasible and monotone, the iteration numbers run on."""
    block, q0, p0 = flight
    st_ = Settings(flight_mode="parallel", parallel_switch=0.05)
    obs = Iterates()
    res = jacobi_sca(block, q0, p0, st_, stage="par", tol=1e-4, max_iter=60, observer=obs, power_pass=True)
    kinds = [(r.groups or "").startswith("whole-flight step") for r in res.history[1:]]
    assert any(kinds) and not kinds[0]
    first_whole = kinds.index(True)
    assert all(kinds[first_whole:])  # once switched, whole-flight steps to the end
    its = [r.iteration for r in res.history]
    assert its == sorted(its)
    hist = res.objective_history()
    assert all(b >= a for a, b in zip(hist, hist[1:])), hist
    for record, q, p in obs.seen:
        assert block_worst_residual(block, q[:, :, 1:1 + block.M], p) <= st_.check_tol
    assert "parallel iterations and" in res.reason and "whole-flight steps" in res.reason


@pytest.mark.parametrize("obj", [Objective("weighted", weights=(1.0, 3.0, 0.5, 2.0)), Objective("proportional")],
                         ids=lambda o: o.kind)
def test_parallel_mode_under_a_smooth_objective_is_monotone_feasible_and_near_the_whole_block(flight, obj):
    """The Jacobi loop on an objective other than the sum (model §10; the objective stage's loop from
    parallel_min_k UAVs on): the groups' steps pose the objective's cone form with the held UAVs'
    rates in it, the power pass is the objective's time-sharing pass, every iterate passes the
    exact checks, the exact objective never falls, and it gains at least 90% of what the
    whole-block SCA gains from the same start."""
    block, q0, p0 = flight
    block = dataclasses.replace(block, objective=obj)
    st_ = Settings(flight_mode="parallel")
    f0 = block_objective(block, q0, p0)
    whole = rate_sca(block, q0, p0, st_, stage="whole", tol=1e-4, max_iter=60, observer=Observer(), power_pass=True)
    obs = Iterates()
    res = jacobi_sca(block, q0, p0, st_, stage="loop", tol=1e-4, max_iter=60, observer=obs, power_pass=True)
    fw, fj = block_objective(block, whole.q, whole.p), block_objective(block, res.q, res.p)
    assert np.isfinite(f0) and fj - f0 >= 0.9 * (fw - f0) > 0, (f0, fj, fw)
    for _, q, p in obs.seen:
        assert block_worst_residual(block, q[:, :, 1:1 + block.M], p) <= st_.check_tol
    hist = res.objective_history()
    assert all(b >= a for a, b in zip(hist, hist[1:])), hist
    assert res.history[1].groups and "4 groups" in res.history[1].groups


@pytest.mark.parametrize("obj", [Objective("max-min"), Objective("sum", min_rates_bps_hz=(0.5, 0.5, 0.5, 0.5))],
                         ids=lambda o: o.name)
def test_group_steps_fall_short_under_max_min_and_with_minimum_rates(flight, obj):
    """Why the objective stage keeps max-min and minimum rates on whole-block steps
    (tpc.schemes.objective_stage.group_steps_apply, model §10): from the same start on the same
    block, the Jacobi loop stops with less than 90% of the whole-block SCA's gain (max-min: a
    group that cannot lift the bottleneck UAV has a degenerate step; minimum rates: the linearised
    step overestimates the held UAVs' rates, so joint points that miss one are refused). Still
    feasible and monotone."""
    block, q0, p0 = flight
    block = dataclasses.replace(block, objective=obj)
    st_ = Settings(flight_mode="parallel")
    f0 = block_objective(block, q0, p0)
    whole = rate_sca(block, q0, p0, st_, stage="whole", tol=1e-4, max_iter=60, observer=Observer(), power_pass=True)
    res = jacobi_sca(block, q0, p0, st_, stage="loop", tol=1e-4, max_iter=60, observer=Observer(), power_pass=True)
    fw, fj = block_objective(block, whole.q, whole.p), block_objective(block, res.q, res.p)
    assert f0 <= fj < f0 + 0.9 * (fw - f0), (f0, fj, fw)
    hist = res.objective_history()
    assert all(b >= a for a, b in zip(hist, hist[1:])), hist
