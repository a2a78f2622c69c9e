"""Reading a Rerun recording back (tpc.viz.rrd_reader), on a file written here with the Rerun SDK
itself (no solve): rows per entity in logging order, static rows without an index, sequence and
duration timelines, the recording property ``tpc`` and the blueprint count."""

from __future__ import annotations

import pytest

from tpc.viz.rrd_reader import Row, blueprint_count, read_properties, read_rrd

OBJECTIVE = "plots/flight/true_objective"


def _write(path, *, blueprint: bool, properties: dict | None = None):
    import rerun as rr
    import rerun.blueprint as rrb

    rec = rr.RecordingStream(application_id="tpc-rrd-reader-test", recording_id=path.stem)
    rec.save(path)
    rec.set_log_time_enabled(False)
    rec.log("world/bs", rr.Points3D([[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]]), static=True)
    for i, value in enumerate((1.5, 2.5, 4.0)):
        rec.set_time("iter_flight", sequence=10 + i)
        rec.log(OBJECTIVE, rr.Scalars(value))
    rec.reset_time()
    rec.set_time("time_s", duration=0.25)
    rec.log("plots/final/sum_rate_bps_hz", rr.Scalars(7.0))
    if properties is not None:
        rec.send_property("tpc", rr.AnyValues(**properties))
    if blueprint:
        rec.send_blueprint(rrb.Blueprint(rrb.Spatial3DView(origin="world", name="scene")))
    rec.flush()
    rec.disconnect()
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("rrd")
    return (_write(d / "with.rrd", blueprint=True, properties={"scenario": "tiny", "scheme": "pipeline"}),
            _write(d / "without.rrd", blueprint=False))


def _only_value(row: Row):
    (value,) = row.data.values()
    return value


def test_rows_come_per_entity_in_logging_order_with_their_sequence(files):
    rows = [r for r in read_rrd(files[0]) if r.entity == OBJECTIVE]
    assert [r.times for r in rows] == [{"iter_flight": 10}, {"iter_flight": 11}, {"iter_flight": 12}]
    assert [_only_value(r) for r in rows] == [[1.5], [2.5], [4.0]]
    assert not any(r.static for r in rows)
    ids = [r.row_id for r in read_rrd(files[0])]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)


def test_a_static_row_has_no_index_and_a_duration_is_in_nanoseconds(files):
    (bs,) = [r for r in read_rrd(files[0]) if r.entity == "world/bs"]
    assert bs.static and bs.times == {}
    positions = [v for k, v in bs.data.items() if "position" in k.lower()]
    assert positions == [[[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]]], bs.data
    (final,) = [r for r in read_rrd(files[0]) if r.entity == "plots/final/sum_rate_bps_hz"]
    assert final.times == {"time_s": 250_000_000} and _only_value(final) == [7.0]


def test_the_recording_property_is_read_by_name(files):
    assert read_properties(files[0]) == {"scenario": "tiny", "scheme": "pipeline"}
    assert read_properties(files[0], "other") == {}
    assert read_properties(files[1]) == {}


def test_blueprints_are_counted_and_read_apart_from_the_recording(files):
    with_bp, without_bp = files
    assert blueprint_count(with_bp) == 1 and blueprint_count(without_bp) == 0
    assert read_rrd(without_bp, blueprint=True) == []
    blueprint_rows = read_rrd(with_bp, blueprint=True)
    assert blueprint_rows and not {r.entity for r in blueprint_rows} & {OBJECTIVE, "world/bs"}
    # the blueprint is not in the recording's rows (only the property, which the other file lacks, differs)
    assert {r.entity for r in read_rrd(with_bp)} - {"__properties/tpc"} == {r.entity for r in read_rrd(without_bp)}
