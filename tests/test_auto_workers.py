"""Issue 26, item 5 ("every core by default"): tpc.run.cores.usable_cores (CPU affinity and cgroup
quota, never the host's count), the worker settings' and hover_candidates' 0 (auto), results
bit-identical for any worker count, the default equal to the swarm preset at K >= parallel_min_k,
and settings that only choose where work runs kept out of cache keys and sweep task ids
(tpc.run.cores itself: tests/test_cores.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.helpers import tiny
from tpc.model.observe import Observer
from tpc.run import cores
from tpc.schemes.pipeline import solve
from tpc.model.settings import (PRESETS, WHERE_SETTINGS, Settings, hover_candidates_for, result_fields,
                          settings_from_table)

#: Quick settings for the small solves below (results compared bit for bit, not judged).
FAST = dict(sca_max_iter=6, hover_max_iter=30)


def test_hover_candidates_auto_by_k():
    st = Settings()
    assert st.hover_candidates == 0
    assert [hover_candidates_for(st, K) for K in (2, 4, 15, 16, 32)] == [3, 3, 3, 1, 1]
    assert hover_candidates_for(st.replace(parallel_min_k=4), 4) == 1
    assert hover_candidates_for(st.replace(hover_candidates=2), 32) == 2


def _small(K: int, seed: int, N: int = 41):
    rng = np.random.default_rng(seed)
    starts = [[30.0 * (k % 2), 30.0 * (k // 2), 100.0] for k in range(K)]
    bss = np.column_stack([rng.uniform(-60, 180, K), rng.uniform(-60, 180, K), np.zeros(K)]).tolist()
    return tiny(K=K, N=N, uav_start_m=starts, bs_m=bss, name=f"auto-k{K}-s{seed}")


def _same(a, b) -> bool:
    return np.array_equal(a.q, b.q) and np.array_equal(a.p, b.p)


@pytest.mark.parametrize("setting, base", [
    ("candidate_workers", dict(hover_candidates=2)),
    ("parallel_workers", dict(flight_mode="parallel", hover_candidates=1, candidate_workers=1)),
    ("segment_workers", dict(flight_mode="segments", segment_slots=6, hover_candidates=1, candidate_workers=1)),
])
def test_results_are_bit_identical_for_any_worker_count(setting, base):
    """Each worker setting at 1, 2 and 0 (auto): the same q and p, bit for bit, each checked."""
    sc = _small(3, 3)
    runs = {w: solve(sc, Settings(**FAST, **base, **{setting: w})) for w in (1, 2, 0)}
    assert all(r.check.ok for r in runs.values())
    assert _same(runs[1], runs[2]) and _same(runs[1], runs[0])


class _Events(Observer):
    def __init__(self):
        self.seen = []

    def stage_started(self, stage, info):
        self.seen.append(("started", stage))

    def iteration(self, stage, record, q, p):
        self.seen.append(("iteration", stage, record.iteration, record.true_objective, float(np.sum(q))))

    def stage_finished(self, stage, outcome, info):
        self.seen.append(("finished", stage, outcome))


def test_objective_stage_runs_are_bit_identical_for_any_worker_count():
    """objective_workers at 1, 2 and 0 (auto) under max-min (two starts, two horizons: four runs):
    the same q and p bit for bit, the same stage records but for times, the same events in the
    same order; auto is one worker per run, at most twice the usable cores."""
    from tpc.model.objective import Objective
    from tpc.schemes.objective_stage import run_workers

    sc = _small(3, 5, N=21)
    runs, seen = {}, {}
    for w in (1, 2, 0):
        obs = _Events()
        runs[w] = solve(sc, Settings(**FAST, candidate_workers=1, objective_workers=w), obs, objective=Objective("max-min"))
        seen[w] = obs.seen
    assert all(r.check.ok for r in runs.values())
    assert _same(runs[1], runs[2]) and _same(runs[1], runs[0])
    assert seen[1] == seen[2] == seen[0] and any(e[1].startswith("objective/tdma") for e in seen[1])
    info = [r.stages["objective"].info for r in runs.values()]
    assert all(i == info[0] for i in info) and info[0].horizons == ["half", "whole"]
    assert run_workers(Settings(), 4) == min(4, 2 * cores.usable_cores()) and run_workers(Settings(objective_workers=1), 4) == 1


def test_the_tdma_branch_beside_the_scheme_gives_the_same_answer_and_events(monkeypatch):
    """Max-min on one horizon with workers: the TDMA start's branch (the seed's method's solve,
    the split, its run) runs in a worker beside the scheme's solve and its run
    (tpc.schemes.objective_stage.solve_objective_beside); with one worker, in sequence. The same q
    and p bit for bit, the same stage records but for times, the same events in the same order,
    with the scheme's own candidate workers too; the branch is taken exactly where it applies."""
    from tpc.model.objective import Objective
    from tpc.schemes import objective_stage, pipeline

    taken = []
    real = objective_stage.solve_objective_beside
    monkeypatch.setattr(pipeline, "solve_objective_beside", lambda *a, **k: taken.append(1) or real(*a, **k))
    sc = _small(3, 5, N=21)
    one = dict(FAST, objective_whole_max_slots=0)  # the half horizon only: one run per start
    runs, seen, used = {}, {}, {}
    for w, cw in ((1, 1), (2, 1), (0, 2)):
        obs = _Events()
        taken.clear()
        runs[w] = solve(sc, Settings(**one, candidate_workers=cw, objective_workers=w, hover_candidates=2), obs,
                        objective=Objective("max-min"))
        seen[w], used[w] = obs.seen, bool(taken)
    assert used == {1: False, 2: True, 0: True}
    assert all(r.check.ok for r in runs.values())
    assert _same(runs[1], runs[2]) and _same(runs[1], runs[0])
    assert seen[1] == seen[2] == seen[0]
    stages = [e[1] for e in seen[1] if e[0] == "started"]
    assert "objective" in stages and "objective/tdma" in stages and stages.index("objective") < stages.index("objective/tdma")
    info = [r.stages["objective"].info for r in runs.values()]
    assert all(i == info[0] for i in info) and info[0].horizons == ["half"]
    assert set(info[0].start_values) == {"sum", "tdma", "jump"}  # the jump (objective_jump) after both runs
    assert stages.index("objective/tdma") < stages.index("objective/jump")
    # a live display (tpc solve's progress) is shown every event once, the branch's as they happen
    class Live(_Events):
        shows_live = True

        def iteration(self, stage, record, q, p):
            self.seen.append(("iteration", stage, record.iteration, record.true_objective))

    shown = {}
    for w in (1, 2):
        obs = Live()
        solve(sc, Settings(**one, candidate_workers=1, objective_workers=w, hover_candidates=2), obs,
              objective=Objective("max-min"))
        shown[w] = obs.seen
    assert sorted(shown[1], key=repr) == sorted(shown[2], key=repr) and len(shown[1]) == len(seen[1])
    # where it does not apply: two horizons, minimum rates, another objective, the parallel flight mode
    st = Settings(**one, objective_workers=2)
    assert objective_stage.beside_applies(sc, st, Objective("max-min"))
    assert not objective_stage.beside_applies(sc, Settings(**FAST, objective_workers=2), Objective("max-min"))
    assert not objective_stage.beside_applies(sc, st, Objective("max-min", min_rates_bps_hz=(0.1, 0.1, 0.1)))
    assert not objective_stage.beside_applies(sc, st, Objective("proportional"))
    assert not objective_stage.beside_applies(sc, st.replace(flight_mode="parallel"), Objective("max-min"))
    assert not objective_stage.beside_applies(sc, st.replace(objective_tdma_start=False), Objective("max-min"))


def test_default_equals_the_swarm_preset_from_parallel_min_k_and_three_candidates_below():
    """At K >= parallel_min_k the default resolves to the swarm preset (parallel mode, one
    candidate; the worker count changes nothing): the same q and p. Below it, auto is exactly
    hover_candidates = 3 (what the default was before issue 26: seed-k4 and K < 16 unchanged)."""
    sc = _small(3, 4)
    low = dict(FAST, parallel_min_k=3)
    default = solve(sc, Settings(**low))
    swarm = solve(sc, settings_from_table({"preset": "swarm", **low}))
    assert default.check.ok and _same(default, swarm)
    assert len(default.stages["candidates"].info.table) == 1
    small_default = solve(sc, Settings(**FAST))
    three = solve(sc, Settings(**FAST, hover_candidates=3))
    assert _same(small_default, three)
    assert len(small_default.stages["candidates"].info.table) == len(three.stages["candidates"].info.table) > 1


#: One changed value per setting that only chooses where work runs.
WHERE_CHANGES = {"candidate_workers": 1, "parallel_workers": 2, "segment_workers": 3, "objective_workers": 2,
                 "segment_scheduler": "tcp://127.0.0.1:8786", "parallel_scheduler": "tcp://127.0.0.1:8787"}


def test_where_settings_are_the_worker_and_scheduler_settings():
    assert set(WHERE_SETTINGS) == set(WHERE_CHANGES)
    assert "sca_tol" in result_fields(Settings().to_dict())
    assert not set(WHERE_SETTINGS) & set(result_fields(Settings().to_dict()))


@pytest.mark.parametrize("name, value", list(WHERE_CHANGES.items()))
def test_cache_keys_and_task_ids_ignore_where_work_runs(name, value):
    """The sweep's task id, its pipeline cache key and the replication cache key are unchanged
    when only a worker count or scheduler changes, and change with sca_tol."""
    from replication.common import cache_key
    from tpc import sweep as sw
    from tpc.sweep.tasks import pipeline_cache_key

    sc = _small(2, 1)
    st = Settings(**FAST)
    where, tol = st.replace(**{name: value}), st.replace(sca_tol=2e-4)
    ids = [sw.task_id("s", sc, "joint", s) for s in (st, where, tol)]
    assert ids[0] == ids[1] != ids[2]
    keys = [pipeline_cache_key({"source_hash": "x", "scenario": sc.to_dict(), "settings": s.to_dict()})
            for s in (st, where, tol)]
    assert keys[0] == keys[1] != keys[2]
    keys = [cache_key(sc, s, "joint") for s in (st, where, tol)]
    assert keys[0] == keys[1] != keys[2]


def test_pre_issue26_rows_migrate_to_the_sweep_files_ids(tmp_path):
    """A joint-vs-seed-k4 row stored before issue 26 (its id hashing candidate_workers = 1, its
    settings stored with the old defaults hover_candidates = 3, parallel_workers = 1) gets the id
    the sweep file gives that task now, and a second migration changes nothing."""
    import pandas as pd

    from replication import migrate_task_ids as mig
    from replication.common import REPO
    from replication.sweep_numbers import TABLE
    from tpc import sweep as sw
    from tpc.model.scenario import Scenario

    table = pd.read_parquet(TABLE)
    rows = table[table.sweep == "joint-vs-seed-k4"].head(4).copy()
    settings = [json.loads(s) for s in rows.settings_json]
    assert all(s["hover_candidates"] == 3 and s["candidate_workers"] == 1 for s in settings)
    current = rows.task_id.tolist()
    tasks = {t.task_id for t in sw.load_sweep(REPO / "replication" / "sweeps" / "joint-vs-seed-k4.toml").tasks()}
    assert set(current) <= tasks
    known = [mig._known(Settings, s) for s in settings]
    old = [mig.pre_issue26_task_id(r.sweep, Scenario(**mig._known(Scenario, json.loads(r.scenario_json))), r.scheme, k)
           for r, k in zip(rows.itertuples(), known)]
    assert not set(old) & set(current)  # the old rule hashed candidate_workers = 1
    path = tmp_path / "t.parquet"
    rows.assign(task_id=old).to_parquet(path, index=False)
    assert mig.migrate(path) == 4
    assert pd.read_parquet(path).task_id.tolist() == current
    assert mig.migrate(path) == 0


def test_swarm_preset_is_still_exactly_its_settings():
    """The swarm preset keeps its listed settings (it differs from the default in them: the
    default resolves to it only from parallel_min_k on, and only on 2 usable cores)."""
    assert dict(PRESETS["swarm"]) == {"flight_mode": "parallel", "hover_candidates": 1, "parallel_workers": 2}
    got = settings_from_table({"preset": "swarm"})
    changed = {k for k, v in got.to_dict().items() if v != Settings().to_dict()[k]}
    assert changed == set(PRESETS["swarm"])


def test_one_side_family_is_seeded_and_on_one_side():
    from replication.bench_scale_default import one_side_scenario

    a, b = one_side_scenario(16, 401, 3), one_side_scenario(16, 401, 3)
    assert a == b and a != one_side_scenario(16, 401, 4)
    starts, bss = np.array(a.uav_start_m), np.array(a.bs_m)
    assert bss[:, 0].min() > starts[:, 0].max() and len(bss) == 16
