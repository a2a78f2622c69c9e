"""The one place where dB and dBm become SI values (model §1). Every other function takes SI
values whose unit is in its name."""

from __future__ import annotations

import math


def db_to_linear(value_db: float) -> float:
    """Power ratio in dB -> linear ratio."""
    return 10.0 ** (value_db / 10.0)


def linear_to_db(ratio: float) -> float:
    """Linear power ratio -> dB."""
    return 10.0 * math.log10(ratio)


def dbm_to_w(value_dbm: float) -> float:
    """Power in dBm -> watts (30 dBm = 1 W)."""
    return 10.0 ** ((value_dbm - 30.0) / 10.0)


def w_to_dbm(power_w: float) -> float:
    """Power in watts -> dBm."""
    return 10.0 * math.log10(power_w) + 30.0


def noise_power_w(noise_psd_dbm_per_hz: float, bandwidth_hz: float) -> float:
    """Noise power B * N_0 in watts; -160 dBm/Hz over 10 MHz is 1e-12 W (-90 dBm)."""
    return dbm_to_w(noise_psd_dbm_per_hz) * bandwidth_hz


def nats_to_bits(value_nats):
    """Rates in nat/s/Hz -> bit/s/Hz (works on arrays)."""
    return value_nats / math.log(2.0)
