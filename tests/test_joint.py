"""Issue 11: the per-slot power allocation (tpc.algorithms.power.allocate_power) and the default
scheme ``joint`` (tpc.schemes.joint): exactness of the power pass, never below the seed's method,
checked output, independence from the worker count."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tests.helpers import JOINT_FAST as FAST
from tests.helpers import JOINT_LAYOUTS as SMALL
from tests.helpers import coord_m as coord
from tests.helpers import fraction as frac
from tests.helpers import joint_layout as _small
from tests.helpers import tiny
from tpc.model import channel
from tpc.model import rates as model
from tpc.algorithms.power import _patterns, allocate_power
from tpc.model.observe import Fanout, Observer
from tpc.schemes.pipeline import DEFAULT_SCHEME, SCHEMES, solve
from tpc.model.settings import Settings

#: Relative tolerance of the power pass against a dense grid of the power box (issue 11).
RTOL_GRID = 1e-6


def _positions(data, K, T):
    xy = data.draw(arrays(float, (2, K, T), elements=coord))
    z = data.draw(arrays(float, (1, K, T), elements=st.floats(100.0, 200.0)))
    return np.concatenate([xy, z])


def _slot_rate(sc, q, p):
    return model.sum_rate_bps_hz(sc, q, p)


@settings(max_examples=30)
@given(K=st.integers(1, 6), T=st.integers(1, 6), data=st.data())
def test_power_pass_never_lowers_a_slot_and_stays_in_the_box(K, T, data):
    """Property: for any positions and powers in [0, P_max], the power pass returns powers in
    [0, P_max] whose sum rate is at least the input's in every slot."""
    sc = tiny(K=K, N=4)
    q = _positions(data, K, T)
    p = data.draw(arrays(float, (K, T), elements=frac)) * sc.p_max_w
    out = allocate_power(sc, q, p)
    assert out.shape == p.shape
    assert np.all(out >= 0.0) and np.all(out <= sc.p_max_w)
    assert np.all(_slot_rate(sc, q, out) >= _slot_rate(sc, q, p) - 1e-12 * np.abs(_slot_rate(sc, q, p)))


@settings(max_examples=30)
@given(T=st.integers(1, 6), data=st.data())
def test_power_pass_reaches_the_binary_optimum_for_two_links(T, data):
    """Property: for K = 2 (where binary power control is the sum-rate optimum) the pass is at
    least as good as every on/off pattern in every slot, from any start."""
    sc = tiny(K=2, N=4)
    q = _positions(data, 2, T)
    p = data.draw(arrays(float, (2, T), elements=frac)) * sc.p_max_w
    out = _slot_rate(sc, q, allocate_power(sc, q, p))
    on = _patterns(2)
    best = np.max([_slot_rate(sc, q, np.repeat(on[:, i:i + 1], T, axis=1) * sc.p_max_w) for i in range(3)], axis=0)
    assert np.all(out >= best * (1 - 1e-12))


def _grid_best(sc, q, points):
    """Per-slot best sum rate over a dense grid of [0, P_max]^K (bit/s/Hz), positions q [3, K, T]."""
    K, T = q.shape[1], q.shape[2]
    axis = np.linspace(0.0, sc.p_max_w, points)
    grid = np.array(list(itertools.product(axis, repeat=K))).T  # [K, G]
    G = grid.shape[1]
    best = np.empty(T)
    for t in range(T):
        qq = np.repeat(q[:, :, t:t + 1], G, axis=2)
        best[t] = _slot_rate(sc, qq, grid).max()
    return best


@settings(max_examples=12, deadline=None)
@given(K=st.integers(2, 3), data=st.data())
@example(K=3, data=None)
def test_power_pass_matches_a_dense_grid_for_up_to_three_links(K, data):
    """Property: for K <= 3 the pass is within 1e-6 (relative) of the best point of a dense grid
    of the power box (201^2 points for K = 2, 61^3 for K = 3), or above it."""
    sc = tiny(K=K, N=4, spacing=60.0)
    if data is None:  # a crowded layout: interference-limited, interior optima possible
        q = np.array([[[0.0], [40.0], [80.0]], [[0.0], [10.0], [-10.0]], [[120.0], [150.0], [180.0]]])[:, :K]
    else:
        q = _positions(data, K, 2)
    p = np.full((K, q.shape[2]), 0.5 * sc.p_max_w)
    out = _slot_rate(sc, q, allocate_power(sc, q, p))
    grid = _grid_best(sc, q, 201 if K == 2 else 61)
    assert np.all(out >= grid * (1 - RTOL_GRID)), (out, grid)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), K=st.integers(13, 18))
def test_greedy_on_off_search_makes_the_best_single_flip_each_round(seed, K):
    """Above EXHAUSTIVE_ON_OFF_MAX_K the on/off candidate is a greedy search: from all links on,
    per slot, the single flip that raises the slot's sum rate most, while one does. The
    vectorised search (every flip scored at once from the current signal and interference) picks
    the same pattern as scoring each flipped pattern on its own by the exact rates."""
    from tpc.algorithms.power import EXHAUSTIVE_ON_OFF_MAX_K, _binary_candidates, slot_rates

    assert K > EXHAUSTIVE_ON_OFF_MAX_K
    rng = np.random.default_rng(seed)
    sc = tiny(K=K, N=4, spacing=60.0)
    q = np.concatenate([rng.uniform(-300, 300, (2, K, 6)), rng.uniform(100, 120, (1, K, 6))])
    g = channel.gains_per_w(sc, q)
    pm, T = sc.p_max_w, q.shape[2]
    on = np.ones((K, T))
    cur = slot_rates(g, on * pm)
    while True:
        r = np.full((K, T), -np.inf)
        for i in range(K):
            trial = on.copy()
            trial[i] = 1.0 - trial[i]
            r[i] = np.where(trial.sum(axis=0) > 0, slot_rates(g, trial * pm), -np.inf)
        best = np.argmax(r, axis=0)
        gain = r[best, np.arange(T)] > cur * (1.0 + 1e-12)
        if not gain.any():
            break
        cols = np.flatnonzero(gain)
        on[best[cols], cols] = 1.0 - on[best[cols], cols]
        cur = np.where(gain, r[best, np.arange(T)], cur)
    assert np.array_equal(_binary_candidates(sc, g, 1)[:, 0, :], on)


def test_schemes_and_cli_choices_agree():
    """`tpc solve --help` offers the registry's schemes, joint the default (read off the help
    text a user sees, not the parser's internals)."""
    from tests.helpers import cli_scheme_choices, solve_help

    assert cli_scheme_choices() == SCHEMES and DEFAULT_SCHEME == "joint"
    assert "joint (the default" in " ".join(solve_help().split())


# ---- the joint scheme end to end -----------------------------------------------------------------


@pytest.mark.parametrize("K,seed", SMALL)
def test_joint_is_never_below_the_seed_scheme(K, seed):
    """On a fixed set of small scenarios the default scheme's S-bar is at least the seed
    method's (pipeline), and both results passed the exact checker."""
    sc = _small(K, seed)
    joint = solve(sc, FAST)
    seed_sol = solve(sc, FAST, scheme="seed")
    assert joint.scheme == "joint" and seed_sol.scheme == "seed"
    assert not seed_sol.settings.hover_on_off_starts and seed_sol.settings.power_polish_steps == 0
    assert joint.check.ok and seed_sol.check.ok
    assert joint.average_sum_rate_bps_hz >= seed_sol.average_sum_rate_bps_hz * (1 - 1e-9)


def test_joint_result_does_not_depend_on_the_worker_count():
    """The same answer, bit for bit, with the candidates solved in this process or in two
    worker processes; and the candidate table lists every candidate."""
    sc = _small(3, 3)
    one = solve(sc, FAST.replace(candidate_workers=1))
    two = solve(sc, FAST.replace(candidate_workers=2))
    assert np.array_equal(one.q, two.q) and np.array_equal(one.p, two.p)
    table = two.stages["candidates"].info.table
    assert two.stages["candidates"].info.workers == min(2, len(table))
    assert max(r.sbar_bps_hz for r in table if r.ok) == pytest.approx(two.average_sum_rate_bps_hz)


class _Tap(Observer):
    """Counts how each event arrives: live (as it happens) or in the replay after the candidates."""

    def __init__(self, shows_live: bool):
        self.shows_live = shows_live
        self.arrived: list[tuple[str, str, str]] = []  # (how, event, stage)
        self._how = "direct"

    def live(self, event, args):
        self._how = "live"
        super().live(event, args)
        self._how = "direct"

    def stage_started(self, stage, info):
        self.arrived.append((self._how, "stage_started", stage))

    def iteration(self, stage, record, q, p):
        self.arrived.append((self._how, "iteration", stage))

    def stage_finished(self, stage, outcome, info):
        self.arrived.append((self._how, "stage_finished", stage))


@pytest.mark.parametrize("workers", [1, 2])
def test_candidate_progress_arrives_live_once_and_the_recording_keeps_its_order(workers):
    """Issue 26 (live progress): with the candidates in worker processes (or in this one), a
    progress observer gets every candidate event as it happens and not again in the replay; an
    observer that does not show live events (a recording) gets the same events, in candidate
    order, from the replay; both see the same sequence as a serial run's recording."""
    sc = _small(3, 3)
    printer, recorder = _Tap(shows_live=True), _Tap(shows_live=False)
    solve(sc, FAST.replace(candidate_workers=workers), Fanout(printer, recorder))
    shown = [(e, st) for how, e, st in printer.arrived if st.startswith("candidate-")]
    assert shown and all(how == "live" for how, _, st in printer.arrived if st.startswith("candidate-"))
    replayed = [(e, st) for how, e, st in recorder.arrived if st.startswith("candidate-")]
    assert sorted(shown) == sorted(replayed)  # each event once, none lost
    order = [int(st.split("/")[0].split("-")[1]) for _, st in replayed]
    assert order == sorted(order)  # the replay: candidate by candidate
    serial = _Tap(shows_live=False)
    solve(sc, FAST.replace(candidate_workers=1), serial)
    assert replayed == [(e, st) for _, e, st in serial.arrived if st.startswith("candidate-")]


def test_joint_with_unequal_vertical_speeds_is_checked():
    """V_A != V_D: the legs are solved apart with the hover point fixed, the refinement runs over
    the full horizon; the result passes the exact checker."""
    sc = _small(2, 1).replace(v_descend_mps=3.0)
    sol = solve(sc, FAST.replace(candidate_workers=1))
    assert sol.check.ok
    assert sol.stages["flight_sca"].info.hover_slot_free is False


@pytest.mark.slow
def test_seed_k4_default_reaches_the_issue_11_target():
    """seed-k4 with the default scheme: S-bar >= 11.94 bit/s/Hz (issue 11), above the seed's
    method, with a detour taken for the UAV silent at the hover; every hover candidate finished
    (candidate pruning is off by default: sweep prune-k4) and S-bar >= 11.9448 (11.944866)."""
    from tests.helpers import seed_k4

    sol = solve(seed_k4())
    assert sol.check.ok and sol.average_sum_rate_bps_hz >= 11.94
    assert sol.settings.candidate_prune == math.inf and sol.average_sum_rate_bps_hz >= 11.9448
    assert not any(r.pruned for r in sol.stages["candidates"].info.table)
    assert sol.stages["flight_sca"].info.detours


@pytest.mark.parametrize("K,N", [(1, 4), (2, 1), (3, 2), (2, 3)])
def test_joint_on_degenerate_horizons(K, N):
    """One UAV, no flight slots (m = 1) or a horizon of a few slots: checked, and not below the
    seed's method."""
    sc = tiny(K=K, N=N)
    sol = solve(sc, FAST)
    assert sol.check.ok
    assert sol.average_sum_rate_bps_hz >= solve(sc, FAST, scheme="pipeline").average_sum_rate_bps_hz * (1 - 1e-9)


def test_joint_recording_has_every_candidate_stage(tmp_path):
    """A Rerun recording of the default scheme holds the hover stage and, replayed from the
    worker processes in candidate order, every candidate's flight and refinement."""
    from tpc.viz.recording import RerunRecorder
    from tpc.viz.rrd_reader import read_rrd

    sc = _small(3, 3)
    path = tmp_path / "joint.rrd"
    with RerunRecorder(sc, path) as rec:
        sol = solve(sc, FAST.replace(candidate_workers=2), rec)
        rec.record_final(sol.q, sol.p, sc.slot_s)
    timelines = {t for row in read_rrd(path) for t in row.times}
    table = sol.stages["candidates"].info.table
    assert "iter_hover" in timelines
    for r in table:  # a candidate dropped by candidate_prune has its flight but no refinement
        assert f"iter_candidate_{r.candidate}_flight" in timelines
        assert (f"iter_candidate_{r.candidate}_refine" in timelines) == (not r.pruned)


def test_a_failing_candidate_leaves_the_others_and_all_failing_keeps_the_error_type(monkeypatch):
    """A candidate whose steps raise a package error is recorded as failed and the best of the
    others is returned; when every candidate fails, the first one's error is raised as it was
    (so the CLI's exit code still tells a solver failure from an infeasible scenario)."""
    import tpc.schemes.joint as joint
    from tpc.core.errors import InfeasibleScenarioError, SolverError

    sc = _small(3, 3)
    real = joint.candidate_steps

    def second_fails(scenario, settings, hp, index, obs):
        if index == 1:
            raise SolverError("injected: stage 'flight' failed")
        return real(scenario, settings, hp, index, obs)

    monkeypatch.setattr(joint, "candidate_steps", second_fails)
    sol = solve(sc, FAST.replace(candidate_workers=1))
    table = sol.stages["candidates"].info.table
    assert len(table) >= 2 and table[1].ok is False and "injected" in table[1].error
    assert sol.check.ok and sol.stages["candidates"].info.chosen != 2
    # a solver failure of an unchosen candidate degrades the run (never silent) ...
    assert table[1].solver_failed and sol.outcome.outcome == "degraded"
    assert "candidates: candidate-2 solver_failed" in sol.outcome.line()

    def second_infeasible(scenario, settings, hp, index, obs):
        if index == 1:
            raise InfeasibleScenarioError("injected: no slot count found for this hover point")
        return real(scenario, settings, hp, index, obs)

    # ... while an infeasible candidate is a finding of the search, not a failure
    monkeypatch.setattr(joint, "candidate_steps", second_infeasible)
    sol = solve(sc, FAST.replace(candidate_workers=1))
    assert not sol.stages["candidates"].info.table[1].solver_failed and sol.outcome.outcome == "ok"

    def all_fail(scenario, settings, hp, index, obs):
        raise SolverError(f"injected: candidate {index + 1}")

    monkeypatch.setattr(joint, "candidate_steps", all_fail)
    with pytest.raises(SolverError, match="candidate 1"):
        solve(sc, FAST.replace(candidate_workers=1))


def test_workers_fork_unless_rerun_is_loaded():
    """A progress printer alone keeps the cheap "fork" start of local workers; once Rerun is
    loaded in the process (a recording may be open, with threads of its own) they come from a
    fork server (issue 27 item 7: the fork server cost a small solve seconds of waiting)."""
    import subprocess
    import sys

    code = ("import sys; from tpc.run.pool import start_method; a = start_method(True); b = start_method(False); "
            "import rerun; print(a, b, start_method(True), start_method(False))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["fork", "fork", "forkserver", "fork"]


# --- issue 26: early candidate pruning (candidate_prune) ----------------------------------------


def _flight_state(index: int, sbar: float, m: int = 4, shift: float = 0.0):
    """A phase-1 state of candidate ``index`` with S-bar ``sbar``; ``shift`` moves its flight."""
    import tpc.schemes.joint_candidate as joint_candidate

    q, p = np.full((3, 2, 8), shift), np.ones((2, 8))
    return joint_candidate.FlightState(index, f"c{index}", m, 1, {}, q, p, q, p, 0.0, 0.0, q, p, sbar, 0.0, [])


def test_prune_rule_is_by_value_and_index_never_by_order():
    """The rule keeps the candidates within ``candidate_prune`` (relative) of the best S-bar after
    the first flight loop, inf keeps all, failed candidates are ignored, the decision does not
    depend on the order the states arrive in, and a bit-identical flight shares the first one's
    finish instead of running it again."""
    import tpc.schemes.joint as joint
    import tpc.schemes.joint_candidate as joint_candidate

    states = [_flight_state(0, 10.0), _flight_state(1, 9.95, shift=1.0), _flight_state(2, 9.0, shift=2.0),
              joint_candidate.CandidateResult(3, "failed", False, "injected")]
    assert set(joint.prune_candidates(states, 0.01)) == {2}
    assert joint.prune_candidates(states[::-1], 0.01) == joint.prune_candidates(states, 0.01)
    assert joint.prune_candidates(states, math.inf) == {}
    assert set(joint.prune_candidates(states, 0.0)) == {1, 2}
    assert set(joint.prune_candidates(states, 0.2)) == set()
    twins = [_flight_state(0, 10.0), _flight_state(1, 10.0), _flight_state(2, 10.0, m=5)]
    shared = joint.prune_candidates(twins[::-1], math.inf)
    assert set(shared) == {1} and shared[1][1] == 0  # same m, q and p: shares candidate 1's result


#: The pruning rule the tests below measure: the default until the fairness sweep (sweep prune-k4,
#: REPLICATION.md) showed what it drops; the default is now inf (every candidate finished).
PRUNE_RULE = 0.025


def _full_and_pruned(sc, settings):
    full = solve(sc, settings.replace(candidate_prune=math.inf))
    pruned = solve(sc, settings.replace(candidate_prune=PRUNE_RULE))
    return full, pruned


@pytest.mark.parametrize("K,seed", SMALL)
def test_pruning_keeps_the_full_runs_choice_on_small_layouts(K, seed):
    """With the rule at PRUNE_RULE the chosen candidate and its trajectory are the full run's, bit
    for bit, on these layouts (the rule drops only candidates the full run did not choose; on 3 of
    the 100 sweep layouts it does not: sweep prune-k4)."""
    full, pruned = _full_and_pruned(_small(K, seed), FAST)
    assert Settings().candidate_prune == math.inf  # off by default
    assert pruned.stages["candidates"].info.chosen == full.stages["candidates"].info.chosen
    assert np.array_equal(pruned.q, full.q) and np.array_equal(pruned.p, full.p) and pruned.check.ok


def test_pruned_results_do_not_depend_on_the_worker_count():
    """The strictest rule (only the best first-loop S-bar is finished) drops candidates, and gives
    the same answer bit for bit with the candidates in this process or in two workers."""
    sc = _small(3, 3)
    strict = FAST.replace(candidate_prune=0.0)
    one = solve(sc, strict.replace(candidate_workers=1))
    two = solve(sc, strict.replace(candidate_workers=2))
    assert np.array_equal(one.q, two.q) and np.array_equal(one.p, two.p) and two.check.ok
    table = two.stages["candidates"].info.table
    assert [r.pruned for r in table] == [r.pruned for r in one.stages["candidates"].info.table]
    assert len(table) >= 2 and sum(bool(r.pruned) for r in table) == len(table) - 1
    kept = next(r for r in table if not r.pruned)
    assert kept.flight_sbar_bps_hz == max(r.flight_sbar_bps_hz for r in table)
    assert all(r.sbar_bps_hz is None and not r.solver_failed for r in table if r.pruned)


@pytest.mark.slow
def test_pruning_keeps_todays_sbar_on_the_small_quality_layouts():
    """The K = 2 and 3 layouts of BENCHMARKS.md's quality table (N = 201): S-bar with the rule at
    PRUNE_RULE >= the full run's within 1e-4 relative (the issue's bar; BENCHMARKS.md's issue-26 block
    has all 40 layouts)."""
    from replication import bench_quality
    from replication.bench import random_scenario

    for K, seed in bench_quality.LAYOUTS[:8]:
        full, pruned = _full_and_pruned(random_scenario(K, bench_quality.LAYOUT_SLOTS, seed), Settings())
        assert pruned.check.ok
        assert pruned.average_sum_rate_bps_hz >= full.average_sum_rate_bps_hz * (1 - 1e-4), (K, seed)


def test_dropped_candidates_are_finished_when_every_kept_one_fails(monkeypatch):
    """With the strictest rule only the best first-loop candidate is kept; when its phase 2 fails
    the dropped candidates are finished after all, and the answer is the best of them (checked)."""
    import tpc.schemes.joint as joint
    from tpc.core.errors import SolverError

    sc = _small(3, 3)
    strict = FAST.replace(candidate_prune=0.0, candidate_workers=1)
    kept = next(r.candidate - 1 for r in solve(sc, strict).stages["candidates"].info.table if not r.pruned)
    real = joint.finish_steps

    def kept_fails(scenario, settings, st, obs):
        if st.index == kept:
            raise SolverError("injected: refinement failed")
        return real(scenario, settings, st, obs)

    monkeypatch.setattr(joint, "finish_steps", kept_fails)
    sol = solve(sc, strict)
    table = sol.stages["candidates"].info.table
    assert sol.check.ok and sol.stages["candidates"].info.chosen != kept + 1
    assert table[kept].solver_failed and not any(r.pruned for r in table)
