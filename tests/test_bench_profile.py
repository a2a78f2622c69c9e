"""replication/bench_profile.py (issue 26, item 1): runs stored by commit, the block's columns (the
first and the latest commit), the stage rows, the function timers, and its place in `make bench`."""

from __future__ import annotations

import re

import numpy as np

from replication import bench_profile as bp
from tests.helpers import REPO_ROOT


def _run(wall: float, clarabel: float, with_parallel: bool = True) -> dict:
    r = {"process_start_s": 0.1, "import_s": 0.9, "heavy_modules": ["numpy", "clarabel"], "serial_wall_s": wall,
         "sbar": 11.9449, "feasible": True, "m": 101,
         "stages": {"hover": {"wall_s": 0.5, "loops": 3, "steps": 40},
                    "flight SCA": {"wall_s": wall / 2, "loops": 2, "steps": 17}},
         "steps": 57, "clarabel_solve_s": clarabel, "program_build_s": 0.4, "ipm_iterations": 1200,
         "timed": {"power pass": 1.0, "detour search": 0.5, "assembly": 0.01, "exact checks": 0.04},
         "profiled_wall_s": wall * 1.3, "profiled_clarabel_s": clarabel,
         "top_tottime": ["ncalls  tottime  percall  cumtime  percall filename:lineno(function)",
                         "55    6.833    0.124    6.844    0.124 {method 'solve' of 'builtins.DefaultSolver' objects}"]}
    if with_parallel:
        r.update(parallel_wall_s=wall * 0.6, parallel_workers=2)
    return r


def _commit(wall: float) -> dict:
    return {"solver_source_hash": f"{int(wall * 1000):08d}abcdef", "date": "2026-12-20", "load": [1.0, 1.0, 1.0],
            "schemes": {"joint": _run(wall, wall / 2), "pipeline": _run(wall / 3, wall / 4, with_parallel=False)}}


def test_the_block_shows_the_first_and_the_latest_commit_side_by_side():
    runs = {"a" * 40: _commit(20.0), "b" * 40: _commit(15.0), "c" * 40: _commit(10.0)}
    assert bp.shown_commits(runs) == ["a" * 40, "c" * 40]
    assert bp.shown_commits({"a" * 40: runs["a" * 40]}) == ["a" * 40]
    lines = bp.render_block({"seed_k4": runs})
    assert lines[0] == bp.BEGIN and lines[-1] == bp.END
    header = next(ln for ln in lines if ln.startswith("| row |"))
    assert header.count("@") == 4 and "aaaaaaa" in header and "ccccccc" in header and "bbbbbbb" not in header
    assert header.index("joint @ aaaaaaa") < header.index("pipeline @ aaaaaaa") < header.index("joint @ ccccccc")
    wall = next(ln for ln in lines if ln.startswith("| **solve wall, serial**"))
    assert [c.strip() for c in wall.split("|")[2:-1]] == ["**20.00**", "**6.67**", "**10.00**", "**3.33**"]
    clar = next(ln for ln in lines if ln.startswith("| Clarabel's own solve"))
    assert "10.00 (50%)" in clar and "5.00 (50%)" in clar  # seconds (share of the serial wall)
    rest = next(ln for ln in lines if ln.startswith("| rest (between stages"))
    # 20 - (0.5 + 10) - (0.5 + 0.01 + 0.04) = 8.95: the wall less the stages and the between-stage timers
    assert "8.95 (45%)" in rest
    assert not any("k8" in ln or "K = 8" in ln for ln in lines)  # a case not run has no table


def test_a_failed_run_is_one_cell_not_a_crash():
    runs = {"a" * 40: {**_commit(20.0), "schemes": {"joint": {"error": "TPCError: boom"}}}}
    lines = bp.render_block({"k8": runs})
    wall = next(ln for ln in lines if ln.startswith("| **solve wall, serial**"))
    assert "failed: TPCError: boom" in wall and "failed: not run" in wall


def test_runs_are_kept_by_commit_and_a_rerun_replaces_its_own(monkeypatch):
    import tpc.io.result_folder

    calls = iter([11.0, 12.0, 13.0])
    monkeypatch.setattr(bp, "run_case", lambda case: {"joint": {"serial_wall_s": next(calls)}})
    monkeypatch.setattr(tpc.io.result_folder, "git_commit", lambda: "before")
    monkeypatch.setattr(tpc.io.result_folder, "solver_source_hash", lambda: "h1")
    first = bp.SECTIONS["k8"](None)
    monkeypatch.setattr(tpc.io.result_folder, "git_commit", lambda: "after")
    monkeypatch.setattr(tpc.io.result_folder, "solver_source_hash", lambda: "h2")
    second = bp.SECTIONS["k8"](first)
    third = bp.SECTIONS["k8"](second)  # the same commit again: its entry replaced, the order kept
    assert list(third) == ["before", "after"]
    assert third["before"]["schemes"]["joint"]["serial_wall_s"] == 11.0
    assert third["after"]["schemes"]["joint"]["serial_wall_s"] == 13.0
    assert (third["before"]["solver_source_hash"], third["after"]["solver_source_hash"]) == ("h1", "h2")


def test_stage_rows_group_every_candidates_loops():
    assert [bp.stage_kind(s) for s in ("hover", "hover/on-off-at-sca-2", "candidate-2/fpp/m=102", "fpp/m=101",
                                       "candidate-1/flight", "flight", "candidate-3/flight-back",
                                       "candidate-1/flight-detour-uav2", "candidate-2/refine")] == [
        "hover", "hover", "fewest slots (FPP-SCA)", "fewest slots (FPP-SCA)", "flight SCA", "flight SCA",
        "flight SCA", "detour restarts (SCA)", "refinement"]


def test_timers_count_outermost_calls_through_every_reference_and_restore_them():
    """The wrapped functions are reached under the names other modules imported them by
    (``tpc.schemes.pipeline.check`` is ``tpc.model.checker.check``), each call timed on the given clock; every
    reference is restored on exit."""
    import tpc.model.checker
    import tpc.schemes.pipeline
    from tests.helpers import tiny

    sc = tiny()
    q = np.repeat(sc.uav_start_m.T[:, :, None], sc.slots + 2, axis=2)
    p = np.zeros((sc.K, sc.slots + 2))
    orig = tpc.model.checker.check
    clock = iter(range(100))
    with bp.Timers(clock=lambda: float(next(clock))) as timers:
        assert tpc.schemes.pipeline.check is not orig and tpc.model.checker.check is tpc.schemes.pipeline.check
        tpc.schemes.pipeline.check(sc, q, p)  # clock 0 -> 1: one second
        tpc.model.checker.check(sc, q, p)  # 2 -> 3
    assert timers.seconds["exact checks"] == 2.0
    assert tpc.schemes.pipeline.check is orig and tpc.model.checker.check is orig


def test_make_bench_runs_the_profile():
    text = (REPO_ROOT / "Makefile").read_text()
    bench = re.search(r"^bench:.*?(?=^\S)", text, re.S | re.M).group(0)
    assert "python -m replication.bench_profile" in bench
