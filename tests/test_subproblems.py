"""A catalogue of convex steps, in the style of cvxpy's ``solver_test_helpers``: each case is one
backend-neutral description (tpc.conic.subproblem) solved by both backends (tpc.conic.step_solver.solve_step with
the direct Clarabel assembly, and with CVXPY + Clarabel); their objective, positions and powers
must agree to the stated tolerances, and every returned point must satisfy the block's
constraints exactly (model.residuals).

The catalogue is solved with tight solver tolerances (TIGHT: 1e-11), so a disagreement means two
different programs, not two stopping points: objective 1e-8 relative, positions 2e-3 m, powers
1e-5 P_max (measured worst gaps: 4e-10, 1.3e-4 m, 4e-7 P_max; positions are the loosest because
some directions are nearly flat, e.g. a UAV far from every BS). At the default tolerance (1e-8)
the objectives agree to 2e-6 relative (measured worst: 2e-7).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.helpers import CATALOGUE, CHECK_TOL, OBJ_RTOL_DEFAULT, TIGHT
from tests.helpers import flight_step as _flight
from tests.helpers import held_power_step as _held_power
from tests.helpers import line_layout as _line
from tpc.model import rates as model
from tpc.algorithms.sca import block_worst_residual
from tpc.model.block import Block, all_pairs
from tpc.model.settings import Settings
from tpc.conic.step_solver import solve_rate_step, solve_step
from tpc.conic.subproblem import describe_fpp_step, describe_rate_step

OBJ_RTOL = 1e-8
Q_ATOL_M = 2e-3
P_ATOL_REL = 1e-5  # of P_max


@pytest.fixture(scope="module")
def solved():
    """Each case's description solved by both backends (solved once for the whole module)."""
    out = {}
    for case in CATALOGUE:
        desc = case.build(TIGHT)
        out[case.name] = (desc, solve_step(desc, backend="clarabel"), solve_step(desc, backend="cvxpy"))
    return out


@pytest.mark.parametrize("case", CATALOGUE, ids=lambda c: c.name)
def test_both_backends_agree(solved, case):
    """Property: the direct assembly and the CVXPY form of one description reach the same optimum:
    objective (OBJ_RTOL), positions of every UAV not silent at the expansion point (Q_ATOL_M) and
    powers (P_ATOL_REL P_max)."""
    desc, direct, cvx = solved[case.name]
    assert direct.ok and cvx.ok, (direct.info.status, cvx.info.status)
    assert direct.info.solver == "clarabel" and cvx.info.solver == "clarabel", (direct.info, cvx.info)
    assert direct.objective == pytest.approx(cvx.objective, rel=OBJ_RTOL, abs=1e-9)
    # A UAV silent at the expansion point (a_bar = 0) enters no objective term of a rate step, so
    # its position there is not unique; every other position is compared.
    placed = np.ones(direct.q.shape[1:], dtype=bool) if desc.kind == "fpp" else desc.a_bar > 0.0  # [K, M]
    assert placed.any()
    np.testing.assert_allclose(direct.q[:, placed], cvx.q[:, placed], rtol=0, atol=Q_ATOL_M)
    if desc.kind == "rate":
        p_max = desc.block.scenario.p_max_w
        np.testing.assert_allclose(direct.p, cvx.p, rtol=0, atol=P_ATOL_REL * p_max)
    else:
        assert direct.slack.shape == cvx.slack.shape == desc.separation.sq.shape  # [P, M], also on a working set
        np.testing.assert_allclose(direct.slack, cvx.slack, rtol=0, atol=1e-6)


@pytest.mark.parametrize("case", CATALOGUE, ids=lambda c: c.name)
def test_both_backends_pose_the_same_cone_program(case):
    """What CVXPY hands Clarabel for the description has the direct assembly's shape: the same
    number of variables and rows, zero and nonnegative rows, exponential cones and second-order
    cone sizes (so neither backend has a cone or row family the other lacks)."""
    import cvxpy as cp

    from tpc.conic import clarabel_direct, cvxpy_backend

    desc = case.build(TIGHT)
    if getattr(desc, "moving_uavs", None) is not None:
        pytest.skip("a group step: CVXPY pins the held variables by equalities, the direct assembly "
                    "removes their columns (their optima agree: test_both_backends_agree)")
    cvx = (cvxpy_backend.rate_problem if desc.kind == "rate" else cvxpy_backend.fpp_problem)(desc).problem
    data, _, _ = cvx.get_problem_data(cp.CLARABEL)
    direct = (clarabel_direct.rate_program if desc.kind == "rate" else clarabel_direct.fpp_program)(desc)
    assert data["A"].shape == direct.A.shape
    dims = data["dims"]
    assert (dims.zero, dims.nonneg, dims.exp) == (direct.dims["zero"], direct.dims["nonneg"], direct.dims["exp"])
    assert sorted(dims.soc) == sorted(direct.dims["soc"])


@pytest.mark.parametrize("case", CATALOGUE, ids=lambda c: c.name)
def test_both_backends_agree_at_the_default_tolerance(case):
    """The same description under Settings(): both backends' objectives within OBJ_RTOL_DEFAULT."""
    desc = case.build(Settings())
    direct, cvx = solve_step(desc, backend="clarabel"), solve_step(desc, backend="cvxpy")
    assert direct.ok and cvx.ok, (direct.info.status, cvx.info.status)
    assert direct.objective == pytest.approx(cvx.objective, rel=OBJ_RTOL_DEFAULT, abs=1e-9)


@pytest.mark.parametrize("case", CATALOGUE, ids=lambda c: c.name)
def test_every_point_passes_the_exact_check(solved, case):
    """Both backends' points satisfy (1)-(4) on the block, in SI units, within check_tol."""
    desc, direct, cvx = solved[case.name]
    for res in (direct, cvx):
        assert block_worst_residual(desc.block, res.q, res.p) <= CHECK_TOL


@pytest.mark.parametrize("K", [1, 2, 4])
def test_flight_speed_rows_bind(solved, K):
    """The flight cases are the ones they claim to be: every UAV has a level-speed transition at
    its (margin-tightened) limit, so the speed rows are active in the compared optimum."""
    name = {1: "flight-k1-m5", 2: "flight-k2-m5", 4: "flight-k4-m4"}[K]
    desc, direct, _ = solved[name]
    full = desc.block.with_anchors(direct.q)
    hop = np.hypot(*np.diff(full[:2], axis=2))  # [K, transitions] m
    limit = desc.scaled.step_level * desc.scaled.L  # [transitions] m
    np.testing.assert_allclose(np.max(hop / limit[None, :], axis=1), 1.0, rtol=0, atol=1e-6)


def test_fpp_case_has_positive_slack(solved):
    """The FPP case cannot reach d_min: a positive optimal slack that both backends agree on."""
    desc, direct, cvx = solved["fpp-k2"]
    assert direct.objective > 1.0 and cvx.objective > 1.0  # m^2


def test_fixed_variants_hold_what_they_fix(solved):
    desc, direct, cvx = solved["fix-power-k2"]
    p_fixed = desc.block.scenario.p_max_w * desc.fix_a**2
    for res in (direct, cvx):
        np.testing.assert_allclose(res.p, p_fixed, rtol=1e-7, atol=1e-9)
    desc, direct, cvx = solved["fix-trajectory-k4"]
    for res in (direct, cvx):
        np.testing.assert_allclose(res.q, desc.x_bar * desc.scaled.L, rtol=0, atol=1e-6)


def test_pairs_subset_builds_only_those_rows(solved):
    """pairs=[[0, 1]]: one separation row per slot, in both backends; pair (0, 1) keeps d_min."""
    desc, direct, cvx = solved["pairs-subset-k4"]
    assert desc.separation.j.tolist() == [0] and desc.separation.k.tolist() == [1]
    for res in (direct, cvx):
        gap = np.linalg.norm(res.q[:, 1, :] - res.q[:, 0, :], axis=0)  # [M] m
        assert np.all(gap >= desc.block.scenario.d_min_m * (1.0 - 1e-9))
    full = describe_rate_step(dataclasses.replace(desc.block, pairs=None), desc.x_bar * desc.scaled.L,
                              desc.block.scenario.p_max_w * desc.a_bar**2, TIGHT)
    assert full.separation.j.size == 6
    from tpc.conic.clarabel_direct import rate_program

    n_sub = rate_program(desc).A.shape[0]
    n_all = rate_program(full).A.shape[0]
    assert n_all - n_sub == 5 * desc.block.M  # five pairs fewer, one row per slot each


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_pairs_none_and_all_pairs_give_the_same_step(backend):
    """Block.pairs = None and = every pair (j < k, triu order) pose the same program: the same
    step, bit for bit."""
    sc = _line(3, spacing=25.0)
    start = sc.uav_start_m.T.copy()
    M = 3
    q_bar = np.repeat(start[:, :, None], M, axis=2)
    p_bar = np.full((3, M), 0.6)
    settings = Settings(backend=backend)
    steps = [solve_rate_step(Block(scenario=sc, M=M, left=start, right=None, pairs=pairs), q_bar, p_bar, settings)
             for pairs in (None, all_pairs(3))]
    assert steps[0].ok and steps[1].ok
    np.testing.assert_array_equal(steps[0].q, steps[1].q)
    np.testing.assert_array_equal(steps[0].p, steps[1].p)
    assert steps[0].objective == steps[1].objective
    assert model.min_separation_m(Block(scenario=sc, M=M, left=start, right=None).with_anchors(steps[0].q)).min() \
        >= sc.d_min_m * (1.0 - 1e-9)


@pytest.mark.parametrize("pairs, message", [
    (np.array([[1, 0]]), "j < k"),
    (np.array([[0, 3]]), "j < k"),
    (np.array([0, 1]), "shape"),
    (np.array([[0.0, 1.0]]), "integer"),
    (np.array([[0, 1], [0, 1]]), "twice"),
])
def test_bad_pairs_are_refused_with_the_field_name(pairs, message):
    sc = _line(3)
    with pytest.raises(ValueError, match="Block.pairs") as err:
        Block(scenario=sc, M=1, left=sc.uav_start_m.T.copy(), right=None, pairs=pairs)
    assert message in str(err.value)


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_no_pairs_builds_no_separation_rows(backend):
    """pairs = an empty [0, 2] array: no separation rows; the FPP step has no slack (objective 0)
    and the rate step still solves."""
    sc = _line(3, spacing=25.0)
    start = sc.uav_start_m.T.copy()
    M = 2
    block = Block(scenario=sc, M=M, left=start, right=None, pairs=np.zeros((0, 2), dtype=int))
    q_bar = np.repeat(start[:, :, None], M, axis=2)
    fpp = solve_step(describe_fpp_step(block, q_bar, TIGHT), backend=backend)
    assert fpp.ok and fpp.slack.shape == (0, M) and fpp.objective == 0.0
    rate = solve_step(describe_rate_step(block, q_bar, np.full((3, M), 0.5), TIGHT), backend=backend)
    assert rate.ok and rate.objective > 0.0


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_unequilibrated_attempt_reaches_the_same_optimum(backend):
    """The second attempt of the policy (Clarabel without equilibration, tpc.conic.step_solver) is the same
    program: on flight-k4 and a group step of it, both backends agree with the first attempt."""
    from tpc.conic import clarabel_direct, cvxpy_backend
    from tpc.conic.step_solver import SOLVE_ATTEMPTS, attempt_options

    ST = Settings()
    assert SOLVE_ATTEMPTS[1] == "clarabel-unequilibrated"
    opts = attempt_options("clarabel-unequilibrated", ST)
    assert not opts.equilibrate and attempt_options("clarabel", ST).equilibrate
    solve = (clarabel_direct if backend == "clarabel" else cvxpy_backend).solve_attempt
    base = _flight(4, ST, M=4)
    for desc in (base, describe_rate_step(base.block, base.x_bar * base.scaled.L, np.full((4, 4), 0.5), ST,
                                          moving_uavs=np.array([True, False, False, True]))):
        a = solve(dataclasses.replace(desc, cache={}), attempt_options("clarabel", ST))
        b = solve(dataclasses.replace(desc, cache={}), opts)
        assert a.status == "optimal" and b.status == "optimal", (a.status, b.status)
        assert b.objective == pytest.approx(a.objective, rel=OBJ_RTOL_DEFAULT, abs=1e-9)


def test_held_powers_are_an_array_and_fix_power_a_flag_in_every_layer():
    """Issue 28, item 3: no parameter changes type between layers. The conic layer takes the held
    powers as ``held_power`` ([K, M] W), the loops' and the flight choice's ``fix_power`` is a
    bool; no function of tpc/ annotates ``fix_power`` as anything but bool, and the held step
    keeps exactly those powers."""
    import ast
    import inspect

    from tests.helpers import REPO_ROOT

    for fn in (describe_rate_step, solve_rate_step):
        params = inspect.signature(fn).parameters
        assert "held_power" in params and "fix_power" not in params, fn.__name__
    seen = set()
    for path in sorted((REPO_ROOT / "tpc").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for a in node.args.args + node.args.kwonlyargs:
                    if a.arg in ("fix_power", "held_power") and a.annotation is not None:
                        seen.add((a.arg, ast.unparse(a.annotation)))
    assert {t for n, t in seen if n == "fix_power"} == {"bool"}, seen
    assert {t for n, t in seen if n == "held_power"} == {"np.ndarray | None"}, seen
    desc = _held_power(TIGHT)
    step = solve_step(desc)
    p = np.array([[1.0, 0.4, 0.7], [0.2, 0.9, 0.5]]) * desc.block.scenario.p_max_w
    np.testing.assert_allclose(step.p, p, rtol=1e-12)
