"""Issue 26, item 3 (cheaper SCA steps), changes 2 and 3: inexact early steps (the solver tolerance
tied to the SCA's progress, ``solver_tol_early``) and Clarabel's solver reused across a loop's steps
(``solver_reuse``). Every accepted step still passes the exact checks and the true objective stays
monotone; the defaults leave both off."""

from __future__ import annotations

import dataclasses

import clarabel
import numpy as np
import pytest

from tests.helpers import CHECK_TOL, Collect, crossing_flight, crossing_scenario
from tpc.conic import clarabel_direct, step_solver
from tpc.algorithms import sca
from tpc.algorithms.loop import MONOTONE_SLACK
from tpc.algorithms.sca import (TOL_PER_CHANGE, block_worst_residual, rate_sca, step_tolerance)
from tpc.core.errors import SettingsError
from tpc.model.settings import PRESETS, Settings


def _flight(K=3, N=41):
    """A feasible flight block of the crossing scenario and its start (q0 [3, K, M], p0 [K, M])."""
    sc = crossing_scenario(K, [(60.0, 80.0), (-40.0, 60.0), (10.0, -90.0)][:K], N=N)
    q_h = np.array([[60.0, 80.0, 100.0], [-40.0, 60.0, 120.0], [10.0, -90.0, 140.0]][:K]).T
    return crossing_flight(sc, q_h)


def test_step_tolerance_follows_the_progress():
    """The first step at solver_tol_early, then TOL_PER_CHANGE x the last relative change, never
    below solver_tol; with solver_tol_early = 0 (the default) always solver_tol."""
    st = Settings(solver_tol_early=1e-5)
    assert step_tolerance(st, np.inf) == 1e-5
    assert step_tolerance(st, 0.5) == 1e-5
    assert step_tolerance(st, 1e-3) == pytest.approx(TOL_PER_CHANGE * 1e-3)
    assert step_tolerance(st, 1e-9) == st.solver_tol
    assert step_tolerance(Settings(), np.inf) == Settings().solver_tol
    assert Settings().solver_tol_early == 0.0 and Settings().solver_reuse is False
    with pytest.raises(SettingsError, match="solver_tol_early"):
        Settings(solver_tol_early=0.1)


def _run(settings, monkeypatch, power_pass=False, patch=None):
    """rate_sca on the flight block (made first; then ``patch()``); the tolerance of every
    Clarabel attempt of the loop recorded."""
    block, q0, p0 = _flight()
    if patch is not None:
        patch()
    tols = []
    inner = step_solver._run_attempt

    def spy(desc, attempt):
        tols.append(step_solver.attempt_options(attempt, desc.settings).tol)
        return inner(desc, attempt)

    monkeypatch.setattr(step_solver, "_run_attempt", spy)
    obs = Collect()
    res = rate_sca(block, q0, p0, settings, stage="flight", tol=1e-6, max_iter=12, observer=obs,
                   power_pass=power_pass)
    return block, res, obs, tols


def _assert_checked_and_monotone(block, obs):
    accepted = [(r, q, p) for r, q, p in obs.iterates if r.accepted]
    m = block.M
    for r, q, p in accepted:
        assert block_worst_residual(block, q[:, :, 1:m + 1], p) <= CHECK_TOL
    f = [r.true_objective for r, _, _ in accepted]
    assert all(b >= a - MONOTONE_SLACK * max(1.0, abs(a)) for a, b in zip(f, f[1:]))


def test_inexact_early_steps_are_loose_first_tight_near_convergence(monkeypatch):
    """With solver_tol_early the first step is solved at that tolerance and the last at
    solver_tol or near it; every accepted step passes the exact checks, the objective is monotone,
    and it ends within 1e-6 (relative) of the exact-step run's objective or above it."""
    st = Settings(solver_tol_early=1e-5)
    block, res, obs, tols = _run(st, monkeypatch)
    assert tols[0] == 1e-5
    assert tols[-1] <= 1e-7
    assert sorted(tols, reverse=True)[:1] == [1e-5] and min(tols) >= st.solver_tol
    _assert_checked_and_monotone(block, obs)
    block2, exact, _, tols2 = _run(Settings(), monkeypatch)
    assert set(tols2) == {Settings().solver_tol}
    f_inexact, f_exact = res.objective_history()[-1], exact.objective_history()[-1]
    assert f_inexact >= f_exact * (1 - 1e-6)


def test_a_rejected_inexact_step_is_solved_again_at_solver_tol(monkeypatch):
    """An inexact step whose point fails the exact checks is not the loop's end: the step is solved
    again at solver_tol, the record counts both solves and names the inexact one among its retries."""
    inner = step_solver.solve_step
    spoiled = []

    def spoil(desc, **kw):
        out = inner(desc, **kw)
        if desc.settings.solver_tol > Settings().solver_tol and not spoiled and out.q is not None:
            spoiled.append(True)  # the first inexact step: its point moved 1 km off (fails the checks)
            return dataclasses.replace(out, q=out.q + 1000.0)
        return out

    block, res, obs, tols = _run(Settings(solver_tol_early=1e-5), monkeypatch,
                                 patch=lambda: monkeypatch.setattr(step_solver, "solve_step", spoil))
    assert spoiled
    first = res.history[1]
    assert first.accepted
    assert any(r["attempt"].startswith("inexact") for r in first.retries)
    assert tols[:2] == [1e-5, Settings().solver_tol]
    _assert_checked_and_monotone(block, obs)


def test_solver_reuse_updates_one_solver_per_pattern(monkeypatch):
    """With solver_reuse a loop builds a Clarabel solver only when a step's sparsity pattern is new
    (the flight block's steps share one) and updates it otherwise; its answers pass the same checks
    and end within 1e-6 (relative) of fresh solvers' objective. Without it, one solver per attempt."""
    built = []
    real = clarabel.DefaultSolver

    def counting(*args):
        built.append(args[5].presolve_enable)
        return real(*args)

    def patch():
        built.clear()
        monkeypatch.setattr(clarabel_direct.clarabel, "DefaultSolver", counting)

    block, res, obs, tols = _run(Settings(solver_reuse=True), monkeypatch, patch=patch)
    n_steps = len(tols)
    assert n_steps >= 3
    assert 1 <= len(built) < n_steps and not any(built)  # presolve off on every kept solver
    _assert_checked_and_monotone(block, obs)
    _, fresh, _, tols2 = _run(Settings(), monkeypatch, patch=patch)
    assert len(built) == len(tols2) and all(built)
    assert res.objective_history()[-1] >= fresh.objective_history()[-1] * (1 - 1e-6)
    assert clarabel_direct._REUSE.get() is None  # the scope ended with the loop


def test_seed_preset_and_defaults_keep_exact_fresh_steps():
    """The seed's algorithm (preset ``seed``) and the defaults solve every step at solver_tol on a
    fresh solver: both new settings are off there."""
    for values in (PRESETS["seed"], PRESETS["default"]):
        st = Settings().replace(**values)
        assert step_tolerance(st, np.inf) == st.solver_tol and not st.solver_reuse
    assert sca.TOL_PER_CHANGE < 1.0
