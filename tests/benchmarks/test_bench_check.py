"""Quick benchmark checks. `make test` runs the ones that assert no time, or a ratio of times
with a wide margin (the stage walls accounting for the whole wall); the ones that compare two
timed runs with a narrow margin (a speed-up of 1.2, an overhead of 1.6 against a target of 1.2,
"faster than IPOPT") are marked ``bench``: a loaded machine could fail them, so they run with
`make bench` only (``pytest -m bench tests/benchmarks``). The full set, with the issue's targets,
is `make bench` too (replication/bench.py -> BENCHMARKS.md)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.helpers import tiny
from tpc.algorithms.sca import rate_sca
from tpc.model.observe import Observer
from tpc.algorithms.hover import find_hover_points
from tpc.algorithms.slots import fewest_slots, leg_block
from tpc.schemes.pipeline import solve, solve_full_horizon
from tpc.model.settings import Settings

#: Target (issue 5) is 1.2; the check fails at 1.6, which a 2x slower modelling layer would exceed.
OVERHEAD_LIMIT = 1.6


def k4(N=121):
    starts = [[0.0, 0.0, 100.0], [30.0, 0.0, 100.0], [0.0, 30.0, 100.0], [30.0, 30.0, 100.0]]
    bss = [[250.0, 0.0, 0.0], [60.0, 300.0, 0.0], [330.0, 330.0, 0.0], [-150.0, 200.0, 0.0]]
    return tiny(K=4, N=N, uav_start_m=starts, bs_m=bss, name="bench-k4")


@pytest.mark.bench
def test_modelling_overhead_ratio(benchmark):
    """Wall time per flight-phase SCA iteration over Clarabel's own solve time, median from the
    2nd iteration on (the direct Clarabel backend), with the power polish before every step."""
    sc = k4()
    st = Settings()
    hp, _ = find_hover_points(sc, st, Observer())
    slots = fewest_slots(sc, hp.q_h, st, Observer())
    m, out = slots.m, slots.out
    block = leg_block(sc, hp.q_h, m)

    def run():
        return rate_sca(block, out.q, np.full((sc.K, m - 1), sc.p_max_w), st.replace(power_polish_below=float("inf")),
                        stage="flight", tol=1e-12, max_iter=6, observer=Observer(), polish=True)

    res = benchmark.pedantic(run, rounds=1, iterations=1)
    recs = [r for r in res.history if r.iteration >= 2 and r.solve_time_s > 0]
    ratio = float(np.median([r.wall_time_s / r.solve_time_s for r in recs]))
    benchmark.extra_info.update({"flight_slots": m - 1, "overhead_ratio": ratio})
    assert ratio <= OVERHEAD_LIMIT, f"modelling overhead {ratio:.2f} x solve time (target 1.2)"


def _pipeline_and_full_horizon(sc, st):
    t0 = time.perf_counter()
    sol = solve(sc, st, scheme="pipeline")
    t1 = time.perf_counter()
    full = solve_full_horizon(sc, sol.start_q, sol.start_p, st)
    return sol, full, t1 - t0, time.perf_counter() - t1


def test_pipeline_matches_the_full_horizon_rate(benchmark):
    """Fly-hover-fly versus the full-horizon SCA from the same start: the same S-bar within 0.5 %
    (no time asserted; see the ``bench`` test below)."""
    sc = k4(N=121)
    sol, full, t_pipe, t_full = benchmark.pedantic(_pipeline_and_full_horizon, args=(sc, Settings()), rounds=1,
                                                   iterations=1)
    benchmark.extra_info.update({"speedup": t_full / t_pipe, "pipeline_sbar": sol.average_sum_rate_bps_hz,
                                 "full_horizon_sbar": full.average_sum_rate_bps_hz})
    assert sol.average_sum_rate_bps_hz >= full.average_sum_rate_bps_hz * (1 - 5e-3)


@pytest.mark.bench
def test_pipeline_faster_than_full_horizon_at_equal_rate(benchmark):
    """Fly-hover-fly versus the full-horizon SCA from the same start, side by side."""
    sc = k4(N=121)
    sol, full, t_pipe, t_full = benchmark.pedantic(_pipeline_and_full_horizon, args=(sc, Settings()), rounds=1,
                                                   iterations=1)
    speedup = t_full / t_pipe
    benchmark.extra_info.update({"speedup": speedup, "pipeline_sbar": sol.average_sum_rate_bps_hz,
                                 "full_horizon_sbar": full.average_sum_rate_bps_hz})
    assert speedup >= 1.2, f"pipeline only {speedup:.2f}x faster than the full-horizon SCA"
    assert sol.average_sum_rate_bps_hz >= full.average_sum_rate_bps_hz * (1 - 5e-3)


def test_extrapolation_saves_iterations(benchmark):
    """Iterations to converge (1e-4) on the flight phase, plain versus extrapolated SCA, side by side."""
    sc = k4()

    def both():
        return solve(sc, Settings(extrapolate=False), scheme="pipeline"), solve(sc, Settings(extrapolate=True), scheme="pipeline")

    plain, fast = benchmark.pedantic(both, rounds=1, iterations=1)
    its = {name: sum(lp.iterations for lp in sol.stages["flight_sca"].loops)
           for name, sol in (("plain", plain), ("extrapolated", fast))}
    benchmark.extra_info.update({f"flight_iterations_{k}": v for k, v in its.items()})
    assert its["extrapolated"] <= its["plain"]
    assert fast.average_sum_rate_bps_hz >= plain.average_sum_rate_bps_hz * (1 - 1e-3)


def _ipopt_side_by_side(benchmark):
    """IPOPT (CasADi, the [baselines] extra pinned in requirements.lock) on the full non-convex
    problem from the pipeline's start, side by side: its answer goes through the same checker
    (the times are recorded; the ``bench`` test below compares them). (Rates are recorded, not
    ordered: IPOPT is not tied to the fly-hover-fly form and may end higher or lower;
    BENCHMARKS.md has seed-k4's pair.)"""
    from tpc.schemes.baselines import solve_ipopt

    sc = k4(N=61)
    t0 = time.perf_counter()
    sol = solve(sc, scheme="pipeline")
    t_pipe = time.perf_counter() - t0
    r = benchmark.pedantic(lambda: solve_ipopt(sc, sol.start_q, sol.start_p), rounds=1, iterations=1)
    benchmark.extra_info.update({"ipopt_s": r.wall_time_s, "pipeline_s": t_pipe, "ipopt_feasible": r.check.ok,
                                 "ipopt_sbar": r.check.average_sum_rate_bps_hz})
    assert r.check.sum_rate_bps_hz.shape == (sc.N,) and np.isfinite(r.check.worst_violation)
    benchmark.extra_info["pipeline_sbar"] = sol.average_sum_rate_bps_hz
    return t_pipe, r.wall_time_s


def test_ipopt_side_by_side(benchmark):
    """IPOPT's answer on the pipeline's start goes through the checker (no time asserted)."""
    _ipopt_side_by_side(benchmark)


@pytest.mark.bench
def test_pipeline_faster_than_ipopt(benchmark):
    """The pipeline takes less time than IPOPT from the pipeline's start (the same runs as above)."""
    t_pipe, t_ipopt = _ipopt_side_by_side(benchmark)
    assert t_pipe < t_ipopt, f"pipeline {t_pipe:.1f} s, IPOPT {t_ipopt:.1f} s"


def test_per_stage_times_account_for_the_pipeline(benchmark):
    """Per-stage wall times (hover, fewest slots, init, flight SCA, assembly), recorded; together
    they account for the pipeline's wall time (nothing slow happens between stages)."""
    sc = k4()

    def run():
        t0 = time.perf_counter()
        sol = solve(sc, Settings(), scheme="pipeline")
        return sol, time.perf_counter() - t0

    sol, wall = benchmark.pedantic(run, rounds=1, iterations=1)
    stages = {k: v.wall_time_s for k, v in sol.stages.items()}
    benchmark.extra_info.update({"wall_s": wall, **{f"{k}_s": v for k, v in stages.items()}})
    assert set(stages) == {"hover", "fewest_slots", "init", "flight_sca", "assembly"}
    assert 0.8 * wall <= sum(stages.values()) <= wall


def test_power_polish_saves_iterations(benchmark):
    """Flight-phase iterations to converge (1e-4), with and without the tail power polish, side by
    side; the polish must not cost S-bar beyond the SCA's own tolerance here."""
    sc = k4()

    def both():
        return solve(sc, Settings(power_polish_steps=0), scheme="pipeline"), solve(sc, Settings(), scheme="pipeline")

    off, on = benchmark.pedantic(both, rounds=1, iterations=1)
    its = {name: sum(lp.iterations for lp in sol.stages["flight_sca"].loops) for name, sol in (("off", off), ("on", on))}
    benchmark.extra_info.update({f"flight_iterations_polish_{k}": v for k, v in its.items()})
    assert its["on"] < its["off"]
    assert on.average_sum_rate_bps_hz >= off.average_sum_rate_bps_hz * (1 - 1e-3)
