"""tpc.core.units: dB, dBm and nats to SI values and back."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tpc.core import units


def test_units_known_values():
    assert units.dbm_to_w(30.0) == pytest.approx(1.0, rel=1e-15)
    assert units.dbm_to_w(0.0) == pytest.approx(1e-3, rel=1e-15)
    assert units.noise_power_w(-160.0, 1e7) == pytest.approx(1e-12, rel=1e-12)
    assert units.db_to_linear(-50.0) == pytest.approx(1e-5, rel=1e-15)
    assert units.linear_to_db(100.0) == pytest.approx(20.0, rel=1e-15)
    assert units.w_to_dbm(1.0) == pytest.approx(30.0, rel=1e-15)
    assert units.nats_to_bits(math.log(8.0)) == pytest.approx(3.0, rel=1e-15)
    np.testing.assert_allclose(units.nats_to_bits(np.array([0.0, math.log(2.0)])), [0.0, 1.0])


@given(st.floats(-200.0, 100.0))
def test_dbm_round_trip(value_dbm):
    """Property: w_to_dbm inverts dbm_to_w and linear_to_db inverts db_to_linear."""
    assert units.w_to_dbm(units.dbm_to_w(value_dbm)) == pytest.approx(value_dbm, rel=1e-12, abs=1e-12)
    assert units.linear_to_db(units.db_to_linear(value_dbm)) == pytest.approx(value_dbm, rel=1e-12, abs=1e-12)


@given(st.floats(1e-20, 1e6))
def test_w_round_trip(power_w):
    """Property: dbm_to_w inverts w_to_dbm."""
    assert units.dbm_to_w(units.w_to_dbm(power_w)) == pytest.approx(power_w, rel=1e-12)
