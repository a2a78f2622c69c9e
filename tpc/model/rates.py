"""The TPC model in SI units (model §2-§3): rates and constraint residuals, vectorised in NumPy.

Layout (model §2): positions ``q`` have shape (3, K, T) in metres and powers ``p`` shape (K, T) in
watts, for any run of T consecutive slots. Rates are in bit/s/Hz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpc.core.units import nats_to_bits
from tpc.model.channel import sq_distances_m2
from tpc.model.scenario import Scenario


def rates_nats(q: np.ndarray, p_w: np.ndarray, gamma0_per_w: float, bs_m: np.ndarray) -> np.ndarray:
    """R[k, t] in nat/s/Hz: ln(1 + gamma0 p_k/d_kk / (1 + gamma0 sum_{j!=k} p_j/d_jk)) (model §3)."""
    d = sq_distances_m2(q, bs_m)  # [K_j, K_k, T] (tpc.model.channel)
    # gamma0 p / d, in this order (not channel.gains_per_w * p, which rounds differently)
    return rates_from_received(gamma0_per_w * p_w[:, None, :] / d)


def rates_from_received(rx: np.ndarray) -> np.ndarray:
    """R[k, t] in nat/s/Hz from rx[j, k, t], the SNR of UAV j's signal at BS k (gamma0 p_j / d_jk)."""
    own = np.einsum("kkt->kt", rx)  # [K_k, T]
    # I_k summed over j != k directly (not total - own, which cancels), and ln(1 + S/(1+I)) by
    # log1p: accurate to a few ulps relative for strong links and for weak links under strong
    # interference alike (ln(1+S+I) - ln(1+I) loses all relative accuracy when S << I).
    off = ~np.eye(rx.shape[0], dtype=bool)  # [K_j, K_k]
    interference = np.where(off[:, :, None], rx, 0.0).sum(axis=0)  # [K_k, T]
    return np.log1p(own / (1.0 + interference))


def rates_bps_hz(scenario: Scenario, q: np.ndarray, p_w: np.ndarray) -> np.ndarray:
    """Per-UAV rates R[k, t] in bit/s/Hz. q: [3, K, T] metres, p_w: [K, T] watts."""
    return nats_to_bits(rates_nats(q, p_w, scenario.gamma0_per_w, scenario.bs_m))


def sum_rate_bps_hz(scenario: Scenario, q: np.ndarray, p_w: np.ndarray) -> np.ndarray:
    """Sum rate S[t] = sum_k R[k, t] in bit/s/Hz, shape [T]."""
    return rates_bps_hz(scenario, q, p_w).sum(axis=0)


@dataclass(frozen=True)
class Residuals:
    """Worst relative violation of each constraint over a run of slots (<= 0 means satisfied).

    Each is (value - bound) / |bound| maximised over UAVs, pairs and slots, so a tolerance of 1e-6
    means "within one part per million of the bound".
    """

    altitude: float
    speed_level: float
    speed_vertical: float
    separation: float
    power: float

    def worst(self) -> float:
        return max(self.altitude, self.speed_level, self.speed_vertical, self.separation, self.power)

    def as_dict(self) -> dict[str, float]:
        return {
            "altitude": self.altitude,
            "speed_level": self.speed_level,
            "speed_vertical": self.speed_vertical,
            "separation": self.separation,
            "power": self.power,
        }


def _worst(x: np.ndarray) -> float:
    if x.size == 0:
        return -np.inf
    if not np.all(np.isfinite(x)):
        return np.inf
    return float(np.max(x))


def min_separation_m(q: np.ndarray) -> np.ndarray:
    """Smallest pairwise UAV distance per slot, shape [T] (inf for K = 1). q: [3, K, T]."""
    K = q.shape[1]
    if K < 2:
        return np.full(q.shape[2], np.inf)
    j, k = np.triu_indices(K, 1)
    return np.linalg.norm(q[:, j, :] - q[:, k, :], axis=0).min(axis=0)


def _over(excess: np.ndarray, bound: np.ndarray, scale_m: float) -> np.ndarray:
    """``excess / bound`` (a residual relative to its bound); where the bound is 0 (V_A = 0 or
    V_D = 0, allowed at a fixed altitude) relative to ``scale_m`` instead."""
    bound = np.broadcast_to(bound, np.shape(excess))
    return np.divide(excess, np.where(bound > 0, bound, max(scale_m, 1.0)))


def residuals(
    scenario: Scenario,
    q: np.ndarray,
    p_w: np.ndarray | None,
    *,
    free_slots: slice = slice(None),
    steps: np.ndarray | None = None,
) -> Residuals:
    """Relative residuals of constraints (1)-(4) on a run of slots.

    q: [3, K, T]; p_w: [K, T] or None (power not checked). ``free_slots`` selects the decision slots
    (altitude, separation, power apply there; model §2 exempts the fixed start and end slots).
    Speed constraints apply to every transition t -> t+1; ``steps[t]`` (shape [T-1], default 1)
    is how many slots that transition may take (used for hover-point reachability).
    """
    T = q.shape[2]
    steps = np.ones(T - 1) if steps is None else np.asarray(steps, dtype=float)
    qf = q[:, :, free_slots]
    z = qf[2]
    alt = np.maximum(scenario.h_min_m - z, z - scenario.h_max_m) / scenario.h_max_m
    dxy = np.linalg.norm(np.diff(q[0:2], axis=2), axis=0)  # [K, T-1]
    lvl = (dxy - scenario.v_level_mps * scenario.slot_s * steps) / (
        scenario.v_level_mps * scenario.slot_s * steps
    )
    dz = np.diff(q[2], axis=1)
    up = scenario.v_ascend_mps * scenario.slot_s * steps
    down = scenario.v_descend_mps * scenario.slot_s * steps
    vert = np.maximum(_over(dz - up, up, scenario.h_max_m), _over(-dz - down, down, scenario.h_max_m))
    sep = (scenario.d_min_m - min_separation_m(qf)) / scenario.d_min_m
    if p_w is None:
        pw = -np.inf
    else:
        pf = p_w[:, free_slots]
        pw = _worst(np.maximum(pf - scenario.p_max_w, -pf) / scenario.p_max_w)
    return Residuals(
        altitude=_worst(alt),
        speed_level=_worst(lvl),
        speed_vertical=_worst(vert),
        separation=_worst(sep) if scenario.K > 1 else -np.inf,
        power=pw,
    )
