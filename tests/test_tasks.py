"""One sweep task (tpc.sweep.tasks): its columns, the shared pipeline cache of the derived schemes,
an honest failure as a row."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.helpers import sweep_task_spec as _spec
from tests.helpers import tiny_fields as _tiny_fields
from tpc import sweep as sw
from tpc.model.scenario import Scenario


def test_tdma_power_is_round_robin_at_p_max():
    sc = Scenario(**_tiny_fields(K=3, N=7))
    p = sw.tdma_power(sc)
    assert p.shape == (3, 9)
    assert np.all(p[:, 0] == 0) and np.all(p[:, -1] == 0)
    for n in range(1, 8):
        assert p[n % 3, n] == sc.p_max_w and np.count_nonzero(p[:, n]) == 1


def test_orthogonal_and_initial_from_one_pipeline_solution(tmp_path):
    """In-process: the derived schemes reuse the cached pipeline solution and check their own
    trajectories; orthogonal is TDMA at P_max on the pipeline's q."""
    from tpc.model.checker import check
    from tpc.schemes.pipeline import solve

    spec = _spec("pipeline", cache_dir=str(tmp_path))
    pipe = sw.execute(spec)
    assert pipe["check_ok"] and pipe["iterations"] > 0 and pipe["m"] >= pipe["m_L"]
    assert len(list(tmp_path.glob("*.npz"))) == 1
    orth = sw.execute({**spec, "scheme": "orthogonal"})
    init = sw.execute({**spec, "scheme": "initial"})
    assert orth["pipeline_source"] == init["pipeline_source"] == "cache"
    sc = Scenario(**spec["scenario"])
    sol = solve(sc, sw.Settings(**spec["settings"]), scheme="pipeline")
    assert orth["sbar_bps_hz"] == pytest.approx(check(sc, sol.q, sw.tdma_power(sc)).average_sum_rate_bps_hz, rel=1e-9)
    assert init["sbar_bps_hz"] == pytest.approx(check(sc, sol.initial_q, sol.initial_p).average_sum_rate_bps_hz,
                                                rel=1e-9)
    assert orth["wall_time_s"] == pytest.approx(pipe["wall_time_s"])
    assert orth["outcome"] == pipe["outcome"] == "ok"  # issue 27, item 5: it was missing (NaN in the table)
    stages = json.loads(init["stages_json"])
    assert set(stages) == {"hover", "fewest_slots", "init"}
    nocache = sw.execute({**spec, "scheme": "initial", "cache_dir": None})
    assert nocache["pipeline_source"] == "computed" and nocache["sbar_bps_hz"] == pytest.approx(init["sbar_bps_hz"])


def test_infeasible_scenario_is_a_failed_row_and_its_error_is_cached(tmp_path):
    """An honest failure: two noise-limited UAVs that must swap places in a 0.5 m altitude band
    with 2 flying slots (as in test_cli). The pipeline row carries the InfeasibleScenarioError
    line; a derived scheme then fails with the same line from the cache instead of solving again."""
    fields = {**_tiny_fields(2, 5), "h_max_m": 100.5, "uav_start_m": [[0, 0, 100], [20, 0, 100]],
              "bs_m": [[20, 0, 0], [0, 0, 0]], "p_max_w": 1e-4}
    spec = _spec("pipeline", scenario=Scenario(**fields).to_dict(), settings=sw.Settings().to_dict(),
                 cache_dir=str(tmp_path))
    out = sw.run_task(spec)
    assert out["status"] == "failed" and "\n" not in out["error"]
    assert out["error"].startswith("InfeasibleScenarioError: stage 'fewest slots'")
    derived = sw.run_isolated({**spec, "scheme": "orthogonal"}, 60)
    assert derived["status"] == "failed"
    assert derived["error"] == f"PipelinePrerequisiteError: the pipeline failed on this scenario (cached): {out['error']}"
