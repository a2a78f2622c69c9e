"""tpc.schemes.flight: the flight-mode choice (whole flight, segments, parallel groups) and the
dispatcher flight_sca."""

from __future__ import annotations

import pytest

from tests.helpers import tiny
from tpc.model.block import Block
from tpc.model.observe import Observer
from tpc.model.settings import Settings
from tpc.schemes.flight import flight_sca, use_jacobi, use_segments


def test_flight_mode_selection():
    sc16, sc8 = tiny(K=16, N=101, spacing=30.0), tiny(K=8, N=101)
    blk = lambda sc, M: Block(scenario=sc, M=M, left=sc.uav_start_m.T.copy(), right=None)  # noqa: E731
    auto = Settings(flight_mode="auto", parallel_min_k=16)
    assert use_jacobi(blk(sc16, 60), auto) and not use_jacobi(blk(sc8, 60), auto)
    assert use_jacobi(blk(sc8, 60), auto.replace(parallel_min_k=8))
    assert not use_segments(blk(sc16, 60), auto)  # auto never picks the segment method
    assert use_segments(blk(sc8, 60), Settings(flight_mode="segments"))
    assert not use_segments(blk(sc8, 20), Settings(flight_mode="segments"))  # one segment: the whole step
    assert not use_segments(blk(sc8, 60), Settings(flight_mode="whole"))
    assert not use_jacobi(blk(sc16, 60), Settings(flight_mode="whole"))


def test_flight_sca_falls_back_to_rate_sca_for_ablations(flight):
    block, q0, p0 = flight
    res = flight_sca(block, q0, p0, Settings(flight_mode="segments", segment_slots=12), stage="x", tol=1e-3,
                     max_iter=2, observer=Observer(), fix_power=True)
    assert res.history[-1].segments is None


def test_unreachable_scheduler_is_a_one_line_settings_error(flight):
    from tpc.core.errors import SettingsError

    block, q0, p0 = flight
    st_ = Settings(segment_slots=12, segment_schedule="red-black", segment_scheduler="tcp://127.0.0.1:1")
    with pytest.raises(SettingsError) as err:
        flight_sca(block, q0, p0, st_.replace(flight_mode="segments"), stage="x", tol=1e-3, max_iter=1,
                   observer=Observer(), power_pass=True)
    assert "'segment_scheduler'" in str(err.value) and "\n" not in str(err.value)


def test_unreachable_parallel_scheduler_is_a_one_line_settings_error(flight):
    from tpc.core.errors import SettingsError

    block, q0, p0 = flight
    st_ = Settings(flight_mode="parallel", parallel_scheduler="tcp://127.0.0.1:1")
    with pytest.raises(SettingsError) as err:
        flight_sca(block, q0, p0, st_, stage="x", tol=1e-3, max_iter=1, observer=Observer(), power_pass=True)
    assert "'parallel_scheduler'" in str(err.value) and "\n" not in str(err.value)


def test_flight_mode_parallel_selection(flight):
    block, q0, p0 = flight
    par = Settings(flight_mode="parallel")
    assert use_jacobi(block, par) and not use_segments(block, par)
    assert not use_jacobi(block, Settings()) and not use_jacobi(block, Settings(flight_mode="auto"))
    res = flight_sca(block, q0, p0, par, stage="x", tol=1e-3, max_iter=2, observer=Observer(), power_pass=True)
    assert res.history[1].groups is not None
    ablation = flight_sca(block, q0, p0, par, stage="x", tol=1e-3, max_iter=2, observer=Observer(), fix_power=True)
    assert ablation.history[-1].groups is None  # the ablations stay whole-flight steps
