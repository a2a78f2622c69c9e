"""The layout of a Rerun recording (tpc.viz.rerun_layout): stage slugs and timelines, the packed UAV
colours, and the blueprint read back from a recording file (its tabs, views and the tab it opens on)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tpc.viz.palette import UAV_COLOURS
from tpc.viz.rerun_layout import FINAL_TIMELINE, build_blueprint, packed_colours, stage_slug, timeline_of, uav_colour
from tpc.viz.rrd_reader import read_rrd


@pytest.mark.parametrize("stage, slug", [("fpp/m=101", "fpp_m101"), ("flight-back", "flight_back"),
                                         ("hover", "hover"), ("candidate 3/flight", "candidate_3_flight"),
                                         ("", "stage"), ("//==", "stage")])
def test_stage_slug_is_one_entity_path_part(stage, slug):
    assert stage_slug(stage) == slug
    assert timeline_of(slug) == f"iter_{slug}"


def test_packed_colours_are_the_palette_as_rgba_words():
    K = len(UAV_COLOURS) + 3  # past the palette: it repeats
    packed = packed_colours(K)
    assert packed.dtype == np.uint32 and packed.shape == (K,)
    for k, word in enumerate(packed.tolist()):
        rgba = ((word >> 24) & 0xFF, (word >> 16) & 0xFF, (word >> 8) & 0xFF, word & 0xFF)
        assert rgba == (*UAV_COLOURS[k % len(UAV_COLOURS)], 0xFF) == (*uav_colour(k), 0xFF)


def _stage(name: str, **flags) -> SimpleNamespace:
    return SimpleNamespace(name=name, slug=stage_slug(name), **{f"has_{f}": flags.get(f, False)
                                                               for f in ("power", "slack", "segments", "step_size")})


def _blueprint_rows(tmp_path, blueprint):
    import rerun as rr

    path = tmp_path / "bp.rrd"
    rec = rr.RecordingStream(application_id="tpc-layout-test", recording_id="layout")
    rec.save(path)
    rec.send_blueprint(blueprint)
    rec.flush()
    rec.disconnect()
    return read_rrd(path, blueprint=True)


def _field(rows, suffix: str) -> dict[str, object]:
    """{entity: value} of every blueprint row holding a component whose name ends in ``suffix``."""
    out = {}
    for r in rows:
        for name, value in r.data.items():
            if name.endswith(suffix):
                out[r.entity] = value[0] if isinstance(value, list) and len(value) == 1 else value
    return out


def test_blueprint_has_a_tab_per_stage_and_opens_on_the_flight(tmp_path):
    stages = [_stage("hover"), _stage("fpp/m=11", slack=True), _stage("flight", power=True, segments=True)]
    rows = _blueprint_rows(tmp_path, build_blueprint(stages, final=True, K=3))
    tabs = _field(rows, "ContainerBlueprint:display_name")
    assert sorted(tabs.values()) == sorted(["hover", "fpp/m=11", "flight", "final (playback)"])
    (active,) = _field(rows, "active_tab").values()
    assert tabs[active] == "flight"
    assert list(_field(rows, "TimePanelBlueprint:timeline").values()) == ["iter_flight"]
    views = _field(rows, "ViewBlueprint:display_name")
    origins = _field(rows, "ViewBlueprint:space_origin")
    by_name: dict[str, list[object]] = {}
    for entity, name in views.items():
        by_name.setdefault(name, []).append(origins[entity])
    assert by_name["FPP slack sum (m^2)"] == ["plots/fpp_m11"]  # only the stage with a slack
    assert by_name["separation pairs kept per sweep"] == ["plots/flight"]
    assert "parallel mode: step length kept" not in by_name
    assert [by_name[f"UAV {k} power (W)"] for k in (1, 2, 3)] == [[f"plots/flight/power/uav{k}"] for k in (1, 2, 3)]
    assert sorted(by_name["log"]) == ["logs/flight", "logs/fpp_m11", "logs/hover"]
    assert by_name["final trajectory"] == ["world"]


def test_blueprint_without_a_flight_opens_on_the_last_stage_and_without_stages_on_the_scene(tmp_path):
    rows = _blueprint_rows(tmp_path, build_blueprint([_stage("hover"), _stage("whole")], final=False, K=2))
    tabs = _field(rows, "ContainerBlueprint:display_name")
    (active,) = _field(rows, "active_tab").values()
    assert tabs[active] == "whole" and "final (playback)" not in tabs.values()
    assert list(_field(rows, "TimePanelBlueprint:timeline").values()) == ["iter_whole"]
    empty = _blueprint_rows(tmp_path, build_blueprint([], final=False, K=2))
    assert list(_field(empty, "ViewBlueprint:display_name").values()) == ["scenario"]
    final_only = _blueprint_rows(tmp_path, build_blueprint([], final=True, K=2))
    assert list(_field(final_only, "TimePanelBlueprint:timeline").values()) == [FINAL_TIMELINE]
