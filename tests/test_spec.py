"""Sweep files (tpc.sweep.spec): validated drawn scenarios, stable task ids, one-line errors naming the field."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import REPO_ROOT as REPO
from tests.helpers import SWEEP_BASE as BASE
from tests.helpers import sweep_task_spec as _spec
from tests.helpers import write_sweep
from tpc import sweep as sw
from tpc.model.scenario import Scenario, slot_bound_s


def test_sweep_builds_validated_drawn_scenarios(tmp_path):
    s = sw.load_sweep(write_sweep(tmp_path, grid="p_max_w = [0.1, 1.0]\nK = [2, 3]", draws=4))
    assert len(s.scenarios) == 2 * 2 * 4
    assert len(s.tasks()) == 16 * 3
    by = {(d, p["K"], p["p_max_w"]): sc for d, p, sc in s.scenarios}
    for (d, K, p), sc in by.items():
        assert isinstance(sc, Scenario) and sc.K == K and sc.p_max_w == p and sc.N == 21
        starts, bss = sc.uav_start_m, sc.bs_m
        assert np.all(starts[:, 2] == sc.h_min_m) and np.all(bss[:, 2] == 0.0)
        gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1)[np.triu_indices(K, 1)]
        assert gaps.min() >= 30.0 - 1e-9
        centre = starts[:, 0:2].mean(axis=0)
        assert np.all(np.abs(bss[:, 0:2] - centre) <= 80.0)
        # the same draw is the same layout at every P_max; draws differ from each other
        np.testing.assert_array_equal(sc.bs_m, by[(d, K, 0.1)].bs_m)
    assert not np.array_equal(by[(0, 2, 1.0)].bs_m, by[(1, 2, 1.0)].bs_m)
    again = sw.load_sweep(tmp_path / "sweep.toml")
    assert [t.task_id for t in again.tasks()] == [t.task_id for t in s.tasks()]


def test_task_ids_are_stable_unique_and_order_free(tmp_path):
    a = sw.load_sweep(write_sweep(tmp_path, grid="p_max_w = [0.1, 1.0]\nslots = [21, 25]", file="a.toml"))
    b = sw.load_sweep(write_sweep(tmp_path, grid="slots = [25, 21]\np_max_w = [1.0, 0.1]", file="b.toml"))
    ids_a = [t.task_id for t in a.tasks()]
    assert len(set(ids_a)) == len(ids_a) == 2 * 2 * 3 * 3
    assert set(ids_a) == {t.task_id for t in b.tasks()}
    assert all(len(i) == 16 and int(i, 16) >= 0 for i in ids_a)
    c = sw.load_sweep(write_sweep(tmp_path, name="other", grid="p_max_w = [0.1, 1.0]\nslots = [21, 25]",
                                  file="c.toml"))
    assert not set(ids_a) & {t.task_id for t in c.tasks()}


def test_base_layout_and_slot_bound_follow_d_min(tmp_path):
    s = sw.load_sweep(write_sweep(tmp_path, draws=1, draw=None, grid="d_min_m = [10.0, 20.0]"))
    assert [sc.name for _, _, sc in s.scenarios] == ["tiny-base", "tiny-base"]
    for _, point, sc in s.scenarios:
        assert sc.d_min_m == point["d_min_m"]
        assert sc.slot_s == pytest.approx(slot_bound_s(sc.d_min_m, 20.0, 5.0, 5.0), rel=1e-12)
        np.testing.assert_array_equal(sc.bs_m, [[40.0, 60.0, 0.0], [70.0, 60.0, 0.0]])
    assert {t.meta["layout"] for t in s.tasks()} == {"base"}


@pytest.mark.parametrize("edit, needle", [
    (dict(name=""), "'sweep.name'"),
    (dict(schemes=("pipeline", "nope")), "'sweep.schemes' = 'nope'"),
    (dict(schemes=()), "'sweep.schemes'"),
    (dict(schemes=("pipeline", "pipeline")), "lists a scheme twice"),
    (dict(draws=0), "'sweep.draws'"),
    (dict(draws=3, draw=None), "'sweep.draws' = 3: needs a [draw] table"),
    (dict(draws=1, draw=None, grid="K = [2, 3]"), "'grid.K'"),
    (dict(grid="p_max_w = []"), "'grid.p_max_w'"),
    (dict(grid='p_max_w = ["a"]'), "'grid.p_max_w' = 'a'"),
    (dict(grid="slots = [2.5]"), "'grid.slots' = 2.5"),
    (dict(grid="colour = [1]"), "'grid.colour'"),
    (dict(grid="K = [0]"), "'grid.K' = 0"),
    (dict(timeout_s=-1.0), "'sweep.timeout_s' = -1.0"),
    (dict(extra_sweep="colour = 1"), "'sweep.colour'"),
    (dict(draw="start_spacing_m = 30.0"), "'draw.bs_square_m' is missing"),
    (dict(draw="bs_square_m = 100.0\nstart_spacing_m = 10.0"), "'draw.start_spacing_m' = 10.0"),
    (dict(draw="bs_square_m = -5.0"), "'draw.bs_square_m' = -5.0"),
    (dict(settings="[settings]\nsca_tol = 2.0"), "setting 'sca_tol' = 2.0"),
    (dict(settings="[settings]\nwarp = 1"), "'settings.warp'"),
    (dict(grid="h_min_m = [250.0]"), "grid point (h_min_m=250), draw 0: scenario field 'h_min_m'"),
])
def test_sweep_file_errors_are_one_line_naming_the_field(tmp_path, edit, needle):
    path = write_sweep(tmp_path, **edit)
    with pytest.raises(sw.SweepError) as err:
        sw.load_sweep(path)
    msg = str(err.value)
    assert needle in msg and "\n" not in msg, msg


def test_sweep_file_level_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\nname = 1")
    with pytest.raises(sw.SweepError, match="invalid TOML"):
        sw.load_sweep(bad)
    with pytest.raises(sw.SweepError, match="cannot be read"):
        sw.load_sweep(tmp_path / "missing.toml")
    path = write_sweep(tmp_path)
    path.write_text(path.read_text().replace('base = "base.toml"', 'base = "nowhere.toml"'))
    with pytest.raises(sw.SweepError, match=r"'sweep.base' = 'nowhere.toml': scenario file"):
        sw.load_sweep(path)
    with pytest.raises(sw.SweepError, match="'sweep.schemes' = '_test-raise'"):
        sw.load_sweep(write_sweep(tmp_path, schemes=("_test-raise",)))  # no env var: not allowed


def test_replication_sweep_files_load():
    smoke = sw.load_sweep(REPO / "replication" / "sweeps" / "smoke.toml")
    assert len(smoke.tasks()) <= 6
    mc = sw.load_sweep(REPO / "replication" / "sweeps" / "monte-carlo-k4.toml")
    assert mc.draws >= 100 and {sc.K for _, _, sc in mc.scenarios} == {4}
    grid = sw.load_sweep(REPO / "replication" / "sweeps" / "grid-k-pmax.toml")
    assert len({sc.K for _, _, sc in grid.scenarios}) > 1 and len({sc.p_max_w for _, _, sc in grid.scenarios}) > 1


def test_base_scenario_settings_apply_under_the_sweeps_own(tmp_path):
    """The base scenario file's [settings] are the sweep's defaults; the sweep's [settings] win."""
    path = write_sweep(tmp_path, settings="[settings]\nsca_max_iter = 7\n")
    (tmp_path / "base.toml").write_text(BASE + "\n[settings]\nsca_max_iter = 3\nhover_max_iter = 4\n")
    loaded = sw.load_sweep(path)
    assert (loaded.settings.sca_max_iter, loaded.settings.hover_max_iter) == (7, 4)
    (tmp_path / "base.toml").write_text(BASE + "\n[settings]\nhover_max_iter = 0\n")
    with pytest.raises(sw.SweepError, match=r"'sweep.base'.*\[settings\]: setting 'hover_max_iter' = 0"):
        sw.load_sweep(path)


def test_sweep_file_with_byte_order_mark_loads(tmp_path):
    path = write_sweep(tmp_path)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    (tmp_path / "base.toml").write_bytes(b"\xef\xbb\xbf" + (tmp_path / "base.toml").read_bytes())
    assert sw.load_sweep(path).name == "t"


def _with_field(cls, name, default):
    """``cls`` with one more field ``name`` (a default): what adding a setting does to the code."""
    import dataclasses

    params = cls.__dataclass_params__
    return dataclasses.make_dataclass(cls.__name__, [(name, type(default), dataclasses.field(default=default))],
                                      bases=(cls,), frozen=params.frozen, kw_only=True)


def test_a_new_field_with_a_default_leaves_task_ids_unchanged(tmp_path, monkeypatch):
    import tpc.model.setting_specs

    monkeypatch.setitem(tpc.model.setting_specs.SPECS, "dummy_tolerance", tpc.model.setting_specs.SPECS["sca_tol"])  # its rule
    s = sw.load_sweep(write_sweep(tmp_path))
    task = s.tasks()[0]
    sc = Scenario(**task.scenario)
    assert task.task_id == sw.task_id(s.name, sc, task.scheme, s.settings)
    Wider = _with_field(sw.Settings, "dummy_tolerance", 0.5)
    wider = Wider(**s.settings.to_dict())
    assert "dummy_tolerance" in wider.to_dict()
    assert sw.task_id(s.name, sc, task.scheme, wider) == task.task_id
    # ... while a setting that differs from its default, in the old or the new field, is part of the id
    assert sw.task_id(s.name, sc, task.scheme, Wider(**s.settings.to_dict(), dummy_tolerance=0.25)) != task.task_id
    assert sw.task_id(s.name, sc, task.scheme, s.settings.replace(sca_max_iter=6)) != task.task_id
    assert sw.task_id(s.name, sc, task.scheme, s.settings.replace(sca_max_iter=sw.Settings().sca_max_iter)) \
        != task.task_id  # sca_max_iter = 5 in the sweep file; the default is another task
    WiderScenario = _with_field(Scenario, "dummy_margin_m", 0.0)
    assert sw.task_id(s.name, WiderScenario(**task.scenario), task.scheme, s.settings) == task.task_id
    assert sw.defining_fields(s.settings) == {"sca_max_iter": 5, "hover_max_iter": 10}


def test_objective_axis_ids_rows_and_values(tmp_path):
    """[sweep] objectives (model §10): every scheme runs under each objective; a sum task keeps the
    id it had without the axis; a max-min row serves every UAV at least as well as the sum row's
    smallest UAV, and its objective_value is the min of the exact average rates; an unknown
    objective is a one-line error naming the field."""
    plain = sw.load_sweep(write_sweep(tmp_path, schemes=("pipeline", "orthogonal"), draws=1, grid=None))
    axis = sw.load_sweep(write_sweep(tmp_path, schemes=("pipeline", "orthogonal"), draws=1, grid=None,
                                     extra_sweep='objectives = ["sum", "max-min"]', file="axis.toml"))
    ids_plain = {t.task_id for t in plain.tasks()}
    tasks = axis.tasks()
    assert len(tasks) == 4 and ids_plain <= {t.task_id for t in tasks}
    assert {t.objective for t in tasks if t.task_id in ids_plain} == {"sum"}
    spec = _spec("pipeline", cache_dir=str(tmp_path))
    rows = {(s, o): sw.execute({**spec, "scheme": s, "objective": o}) for s in ("pipeline", "orthogonal")
            for o in ("sum", "max-min")}
    for (s, o), row in rows.items():
        assert row["check_ok"], (s, o)
    assert rows["pipeline", "max-min"]["min_rate_bps_hz"] >= rows["pipeline", "sum"]["min_rate_bps_hz"] - 1e-9
    assert rows["pipeline", "max-min"]["objective_value"] == pytest.approx(rows["pipeline", "max-min"]["min_rate_bps_hz"])
    assert rows["pipeline", "sum"]["objective_value"] == pytest.approx(rows["pipeline", "sum"]["sbar_bps_hz"])
    assert rows["orthogonal", "max-min"]["min_rate_bps_hz"] >= rows["orthogonal", "sum"]["min_rate_bps_hz"] - 1e-9
    with pytest.raises(sw.SweepError, match="sweep.objectives"):
        sw.load_sweep(write_sweep(tmp_path, extra_sweep='objectives = ["fairest"]', file="bad.toml"))
