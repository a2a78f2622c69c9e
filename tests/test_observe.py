"""Live progress (issue 26, items 2 and 3): the ETA of a single solve's stages, computed from the
iteration budget and the measured step times, tested with a fake clock; and no gap longer than
5 s between progress lines on a K = 8 solve whose solver is slowed on that fake clock."""

from __future__ import annotations

import dataclasses
import io
import re

import pytest

from tpc.conic import step_solver
from tpc.model.observe import ProgressPrinter, remaining_steps, stage_kind
from tpc.core.records import POWER_PASS, IterationRecord


class FakeClock:
    """Seconds that move only when told (``advance``)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


def _record(it: int, value: float, accepted: bool = True, status: str = "optimal") -> IterationRecord:
    return IterationRecord(iteration=it, true_objective=value, surrogate_objective=None, slack_m2=None,
                           min_separation_m=30.0, solver_status=status, accepted=accepted, solve_time_s=0.0,
                           compile_time_s=0.0, wall_time_s=0.0, solver_iterations=10)


def _printer(clock, **budgets):
    out = io.StringIO()
    budgets = budgets or {"hover": (1e-6, 100), "sca": (1e-4, 200)}
    return ProgressPrinter(out, budgets=budgets, clock=clock), out


def _run_loop(printer, clock, stage, changes, step_s, weight=2.0, start=10.0):
    """A loop whose true objective rises by the relative ``changes``, each step taking ``step_s[i]``
    seconds on the fake clock; returns the values reported."""
    printer.stage_started(stage, {"free_slots": 5, "slot_weight": weight})
    f = start
    printer.iteration(stage, _record(0, f), None, None)
    values = [f]
    for i, (c, s) in enumerate(zip(changes, step_s), start=1):
        clock.advance(s)
        f *= 1.0 + c
        values.append(f)
        printer.iteration(stage, _record(i, f), None, None)
    return values


def test_remaining_steps_extrapolates_the_geometric_rate_down_to_the_tolerance():
    # changes halving: rho = 1/2; 0.01 -> 1e-4 takes log(1e-2)/log(1/2) = 6.64, so 7 more steps
    assert remaining_steps([0.08, 0.04, 0.02, 0.01], 1e-4, 196) == (7, False)
    # the rate over the last ETA_RATE_WINDOW changes only (an early slow start does not count)
    assert remaining_steps([0.5, 0.5, 0.08, 0.04, 0.02, 0.01], 1e-4, 194) == (7, False)
    assert remaining_steps([0.08, 0.04, 0.02, 0.01], 1e-4, 3) == (3, False)  # at most the budget left
    assert remaining_steps([0.01, 0.02], 1e-4, 50) == (50, True)  # not shrinking: the budget, a bound
    assert remaining_steps([0.01], 1e-4, 50) == (50, True)  # one change: no rate yet
    assert remaining_steps([0.01, 5e-5], 1e-4, 50) == (0, False)  # converged: the loop stops
    assert remaining_steps([0.08, 0.04], 1e-4, 0) == (0, False)  # budget used up


def test_stage_kind_picks_the_budget_of_each_stage():
    assert [stage_kind(s) for s in ("hover", "hover/on-off-at-sca", "candidate-2/fpp/m=101", "fpp-back/m=3",
                                    "candidate-1/flight", "candidate-1/flight-detour-uav2", "candidate-3/refine",
                                    "flight", "full-horizon")] == \
        ["hover", "hover", "fpp", "fpp", "sca", "sca", "sca", "sca", "sca"]


def test_eta_is_remaining_steps_times_median_step_time_on_a_fake_clock():
    """Item 2: after each step the line shows ~(remaining steps) x (median step time so far); the
    median ignores one slow step; a converged step shows no ETA, nor does the power pass."""
    clock = FakeClock()
    printer, out = _printer(clock)
    _run_loop(printer, clock, "candidate-1/flight", [0.08, 0.04, 0.02, 0.01], [0.5, 3.0, 0.4, 0.5])
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("progress: S/slot") and lines[1].startswith("progress: ~N s left")
    its = [ln for ln in lines if "] it " in ln]
    assert "left in stage" not in its[0]  # the initial point: no step timed yet
    assert "left in stage" not in its[1]  # one change: no rate yet
    # step 2: the change halved: 0.04 -> 1e-4 in ceil(log(400) / log(2)) = 9 steps; median(0.5, 3.0) s
    assert its[2].endswith(", ~16 s left in stage (9 steps x 1.75 s)"), its[2]
    # step 4: rate 1/2, 7 more steps; median of 0.5, 3.0, 0.4, 0.5 s is 0.5 s
    assert its[4].endswith(", ~3.5 s left in stage (7 steps x 0.50 s)"), its[4]
    clock.advance(0.5)
    printer.iteration("candidate-1/flight", _record(5, 20.0 * (1 + 1e-9)), None, None)  # a jump, then:
    clock.advance(0.5)
    printer.iteration("candidate-1/flight", _record(6, 20.0 * (1 + 2e-9)), None, None)  # converged
    printer.iteration("candidate-1/flight", _record(6, 20.0 * (1 + 3e-9), status=POWER_PASS), None, None)
    last = out.getvalue().splitlines()[-2:]
    assert all("left in stage" not in ln for ln in last), last


def test_eta_uses_each_stage_kinds_budget_and_none_for_fpp():
    clock = FakeClock()
    printer, out = _printer(clock, hover=(1e-6, 10), sca=(1e-4, 200))
    _run_loop(printer, clock, "hover", [0.01, 0.02], [1.0, 1.0])  # not shrinking: hover's budget 10
    assert out.getvalue().splitlines()[-1].endswith(", <=8.0 s left in stage (8 budget steps x 1.00 s)")
    # rate sqrt(0.02) = 0.141: 2e-3 -> 1e-6 in log(5e-4) / log(0.141) = 3.9, so 4 more steps
    _run_loop(printer, clock, "hover/on-off", [0.1, 0.01, 0.002], [1.0, 1.0, 1.0])
    assert out.getvalue().splitlines()[-1].endswith(", ~4.0 s left in stage (4 steps x 1.00 s)")
    _run_loop(printer, clock, "hover/on-off-2", [0.1, 0.002], [1.0, 1.0])  # rate 0.02: 1.9, so 2
    assert out.getvalue().splitlines()[-1].endswith(", ~2.0 s left in stage (2 steps x 1.00 s)")
    _run_loop(printer, clock, "hover/on-off-3", [0.1, 2e-5], [1.0, 1.0])  # rate 2e-4: 0.35, so 1
    assert out.getvalue().splitlines()[-1].endswith(", ~1.0 s left in stage (1 step x 1.00 s)")
    printer.stage_started("candidate-1/fpp/m=12", {"free_slots": 11})
    printer.iteration("candidate-1/fpp/m=12", _record(0, None), None, None)
    clock.advance(1.0)
    printer.iteration("candidate-1/fpp/m=12", _record(1, None), None, None)
    assert "left in stage" not in out.getvalue().splitlines()[-1]


def test_concurrent_candidates_are_timed_each_on_its_own_steps():
    """Two candidates' lines interleave (worker processes): each stage's step time is the time
    between its own steps, not between any two lines."""
    clock = FakeClock()
    printer, out = _printer(clock)
    a, b = "candidate-1/flight", "candidate-2/flight"
    for s in (a, b):
        printer.stage_started(s, {"free_slots": 5, "slot_weight": 1.0})
        printer.iteration(s, _record(0, 10.0), None, None)
    fa = fb = 10.0
    for i, c in enumerate([0.08, 0.04, 0.02, 0.01], start=1):
        clock.advance(0.25)
        fa *= 1 + c
        printer.iteration(a, _record(i, fa), None, None)
        clock.advance(0.75)
        fb *= 1 + c
        printer.iteration(b, _record(i, fb), None, None)
    lines = out.getvalue().splitlines()
    assert lines[-2].startswith(f"[{a}] it   4") and lines[-2].endswith("(7 steps x 1.00 s)"), lines[-2]
    assert lines[-1].startswith(f"[{b}] it   4") and lines[-1].endswith("(7 steps x 1.00 s)"), lines[-1]


def test_without_budgets_the_lines_are_as_before():
    clock = FakeClock()
    out = io.StringIO()
    printer = ProgressPrinter(out, clock=clock)
    _run_loop(printer, clock, "flight", [0.08, 0.04, 0.02], [0.5, 0.5, 0.5])
    assert "left in stage" not in out.getvalue() and "progress: ~N s" not in out.getvalue()


def test_cli_progress_shows_the_eta_and_quiet_shows_nothing(tmp_path, capsys):
    """``tpc solve`` passes the settings' budgets (the hover stage runs ~20 steps on this layout);
    ``--quiet`` prints no progress at all."""
    from tests.helpers import small_toml
    from tpc.cli import main

    scen = tmp_path / "s.toml"
    scen.write_text(small_toml("progress-eta"))
    assert main(["solve", str(scen), "--out", str(tmp_path / "a"), "--scheme", "pipeline"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"^\[hover\] it +\d+ .*, (~|<=)[0-9.]+ (s|min) left in stage \(\d+ (budget )?steps x [0-9.]+ s\)$",
                     err, re.M), err[:3000]
    assert main(["solve", str(scen), "--out", str(tmp_path / "b"), "--scheme", "pipeline", "--quiet"]) == 0
    assert "progress" not in capsys.readouterr().err


def test_heartbeat_prints_a_status_line_when_no_line_came_for_heartbeat_s():
    """Item 3: ``beat`` (the heartbeat thread's call) prints a ``[status]`` line naming what runs
    only once no line came for ``heartbeat_s`` on the clock, and that line restarts the wait."""
    clock = FakeClock()
    out = io.StringIO()
    printer = ProgressPrinter(out, budgets={"sca": (1e-4, 200)}, clock=clock, heartbeat_s=3.5)
    assert not printer.beat()  # nothing printed yet: nothing to keep alive
    printer.stage_started("candidate-1/flight", {"free_slots": 5, "slot_weight": 1.0})
    printer.iteration("candidate-1/flight", _record(0, 10.0), None, None)
    clock.advance(3.4)
    assert not printer.beat()
    clock.advance(0.2)
    assert printer.beat()
    assert out.getvalue().splitlines()[-1] == ("[status] 3.6 s since the last line; running: "
                                               "candidate-1/flight step 1 (3.6 s so far)")
    clock.advance(3.0)
    assert not printer.beat()  # the status line counts as a line
    clock.advance(1.0)
    printer.iteration("candidate-1/flight", _record(1, 11.0), None, None)
    printer.stage_finished("candidate-1/flight", "converged", {})
    clock.advance(4.0)
    assert printer.beat()
    assert out.getvalue().splitlines()[-1] == ("[status] 4.0 s since the last line; between stages "
                                               "(after candidate-1/flight)")
    assert not ProgressPrinter(io.StringIO(), clock=clock).beat()  # no heartbeat_s: never


def test_heartbeat_thread_starts_and_stops():
    printer = ProgressPrinter(io.StringIO(), heartbeat_s=3.5).start()
    thread = printer._thread
    assert thread is not None and thread.daemon and thread.is_alive()
    printer.close()
    assert not thread.is_alive()


# --- item 3: no gap longer than 5 s between progress lines on a K = 8 solve -------------------

#: Fake seconds per solver attempt: longer than the 5 s target, as a step of this layout can take on a
#: loaded machine (BENCHMARKS.md's issue-26 profile, measured at a load of 12-15 on 2 cores: the
#: pipeline's flight steps there); the heartbeat covers it.
FAKE_ATTEMPT_S = 8.0
#: The heartbeat thread's wake-ups, simulated on the fake clock during each slowed attempt.
TICK_S = 0.5
GAP_TARGET_S = 5.0


class _StampedStream(io.StringIO):
    """Records the fake clock's time of every line written."""

    def __init__(self, clock):
        super().__init__()
        self.clock, self.times = clock, []

    def write(self, text):
        self.times.extend([self.clock()] * text.count("\n"))
        return super().write(text)


@pytest.mark.slow
def test_k8_solve_never_goes_5_s_without_a_progress_line(monkeypatch):
    """Item 3: a K = 8 solve (the default scheme, its candidates in this process so the patch
    reaches them) whose every solver attempt takes FAKE_ATTEMPT_S on a fake clock, the heartbeat
    checked every TICK_S of it (as its thread wakes): the progress lines, stamped with that clock,
    are never more than GAP_TARGET_S apart. Only the solver moves the clock (Python time between
    steps reaches the real heartbeat thread the same way)."""
    from replication.bench import random_scenario
    from tpc.model.observe import HEARTBEAT_S
    from tpc.schemes.pipeline import solve
    from tpc.model.settings import Settings

    clock = FakeClock()
    stream = _StampedStream(clock)
    st = Settings(candidate_workers=1)
    printer = ProgressPrinter(stream, budgets={"hover": (st.hover_tol, st.hover_max_iter),
                                               "sca": (st.sca_tol, st.sca_max_iter)}, clock=clock,
                              heartbeat_s=HEARTBEAT_S)
    real = step_solver._run_attempt

    def slowed(desc, attempt):
        for _ in range(round(FAKE_ATTEMPT_S / TICK_S)):
            clock.advance(TICK_S)
            printer.beat()
        return real(desc, attempt)

    monkeypatch.setattr(step_solver, "_run_attempt", slowed)
    sol = solve(random_scenario(8, 201, 9017), st, printer)
    assert sol.check.ok
    stamps = [0.0] + stream.times + [clock()]
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    lines = stream.getvalue().splitlines()
    assert clock() / FAKE_ATTEMPT_S > 100  # the solver ran (and moved the clock) over 100 times
    assert any(line.startswith("[status] ") for line in lines)  # the heartbeat spoke: steps are longer
    assert max(gaps) <= GAP_TARGET_S, (max(gaps), lines[max(0, gaps.index(max(gaps)) - 2):][:4])


def test_stage_payloads_are_typed_and_read_as_the_mappings_of_before():
    """Issue 28 item 5: stage_started / stage_finished get typed records (StageStart, StageEnd)
    whose set fields also read as a mapping in field order (None fields left out), so an observer
    written against the dicts of earlier versions (``info.items()``, ``info.get``) still works;
    the progress line is built from them; they pickle (worker processes send them)."""
    import pickle

    from tpc.model.observe import StageEnd, StageStart

    start = StageStart(41, slot_weight=40.5, flight_mode="segments", segment_slots=20, schedule="alternate")
    assert start.free_slots == 41 and start.objective is None and start.groups is None
    assert list(start.items()) == [("free_slots", 41), ("slot_weight", 40.5), ("flight_mode", "segments"),
                                   ("segment_slots", 20), ("schedule", "alternate")]
    assert start.get("objective") is None and start["slot_weight"] == 40.5 and len(start) == 5
    assert dict(StageEnd(7)) == {"iterations": 7}
    assert pickle.loads(pickle.dumps(start)) == start
    with pytest.raises(dataclasses.FrozenInstanceError):
        start.free_slots = 3
    out = io.StringIO()
    pp = ProgressPrinter(out)
    pp.stage_started("flight", StageStart(41, objective="max-min"))
    pp.stage_finished("flight", "converged", StageEnd(7, 1.5))
    lines = out.getvalue().splitlines()
    assert lines[-2].endswith("[flight] start free_slots=41, objective=max-min")
    assert lines[-1].endswith("[flight] converged iterations=7, objective=1.5")


def test_every_loop_reports_typed_stage_payloads():
    """The solver's own loops send StageStart / StageEnd, never bare dicts (a tiny solve under
    each objective kind, every event seen)."""
    from tests.helpers import tiny
    from tpc.model.objective import Objective
    from tpc.model.observe import Observer, StageEnd, StageStart
    from tpc.model.settings import Settings
    from tpc.schemes.pipeline import solve

    seen = []

    class Types(Observer):
        def stage_started(self, stage, info):
            seen.append(type(info))

        def stage_finished(self, stage, outcome, info):
            seen.append(type(info))

    sc = tiny(K=2, N=7)
    solve(sc, Settings(sca_max_iter=3, hover_max_iter=10, hover_candidates=1, candidate_workers=1,
                       objective_workers=1), Types(), objective=Objective("max-min"))
    assert seen and set(seen) == {StageStart, StageEnd}
