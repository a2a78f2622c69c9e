"""Initial trajectories (seed §V.B, model §6): layered full-power paths from start to hover."""

from __future__ import annotations

import numpy as np

from tpc.model.scenario import Scenario


#: The two readings of the seed's initial route (§V.B: "each UAV first ascend[s] to different
#: altitudes, then straightly head[s] to their destinations"). "h_min": layers d_min apart from
#: H_min up, so the UAV with the shortest flight stays at H_min (what the solver uses; every
#: published number of the package rests on it). "ascend": the text read literally, every UAV
#: climbs first, layers d_min apart from d_min above the highest start altitude (and H_min).
LAYER_READINGS = ("h_min", "ascend")


def layer_altitudes_m(scenario: Scenario, q_h: np.ndarray, reading: str = "h_min") -> np.ndarray | None:
    """[K] cruise altitude of each UAV: layers d_min apart, the highest layer to the longest
    horizontal flight. ``reading`` (one of :data:`LAYER_READINGS`) says where the lowest layer is:
    "h_min" at H_min (the default, what every solve uses), "ascend" d_min above the highest of
    H_min and the start altitudes, so that every UAV first ascends as the seed's text says. None
    when the layers do not fit below h_max and in level flight
    (:attr:`tpc.model.scenario.Scenario.level_flight`: every UAV at its start altitude); the slot search
    then starts from FPP-SCA on the straight paths (model §6)."""
    if reading not in LAYER_READINGS:
        raise ValueError(f"layer reading {reading!r}: must be one of {', '.join(LAYER_READINGS)}")
    K = scenario.K
    base = scenario.h_min_m
    if reading == "ascend":
        base = max(scenario.h_min_m, float(np.max(scenario.uav_start_m[:, 2]))) + scenario.d_min_m
    if scenario.level_flight or base + (K - 1) * scenario.d_min_m > scenario.h_max_m:
        return None
    dist = np.linalg.norm(q_h[0:2] - scenario.uav_start_m.T[0:2], axis=0)  # [K]
    rank = np.empty(K, dtype=int)
    rank[np.argsort(dist, kind="stable")] = np.arange(K)
    return base + rank * scenario.d_min_m


def layered_path(scenario: Scenario, q_h: np.ndarray, m: int, layers_m: np.ndarray | None) -> np.ndarray:
    """[3, K, m+1] positions in slots 0..m: start -> hover point q_h [3, K] in m slots.

    Horizontally each UAV flies straight at full level speed and waits above its hover point.
    Vertically it climbs to its layer at full rate and descends to the hover altitude in time to
    arrive at slot m: z[n] = clip(layer, lo[n], hi[n]), where [lo, hi] is the set reachable from
    the start in n slots and from which q_h is reachable in m - n slots. Every step is within the
    speed limits when m is at least each UAV's m_k; with ``layers_m`` None the altitude moves
    straight from start to hover altitude instead.
    """
    start = scenario.uav_start_m.T  # [3, K]
    n = np.arange(m + 1)[None, :]  # [1, m+1]
    step = scenario.v_level_mps * scenario.slot_s
    delta = q_h[0:2] - start[0:2]  # [2, K]
    dist = np.linalg.norm(delta, axis=0)  # [K]
    frac = np.minimum(1.0, n * step / np.where(dist > 0, dist, 1.0)[:, None])  # [K, m+1]
    frac = np.where(dist[:, None] > 0, frac, 1.0)
    xy = start[0:2, :, None] + delta[:, :, None] * frac[None]  # [2, K, m+1]
    z0, zh = start[2][:, None], q_h[2][:, None]
    up, down = scenario.v_ascend_mps * scenario.slot_s, scenario.v_descend_mps * scenario.slot_s
    lo = np.maximum(z0 - down * n, zh - up * (m - n))
    hi = np.minimum(z0 + up * n, zh + down * (m - n))
    if layers_m is None:
        target = z0 + (zh - z0) * n / m
    else:
        target = np.broadcast_to(layers_m[:, None], lo.shape)
    z = np.clip(target, lo, np.maximum(lo, hi))
    z = np.clip(z, scenario.h_min_m, scenario.h_max_m)
    q = np.concatenate([xy, z[None]], axis=0)
    q[:, :, 0] = start
    q[:, :, m] = q_h
    return q
