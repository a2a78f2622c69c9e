"""Step 2: the fewest flying slots m (seed eq. 12, model §6)."""

from __future__ import annotations

import numpy as np

from tpc.scenario import Scenario


def slots_needed(scenario: Scenario, q_h: np.ndarray) -> np.ndarray:
    """[K] m_k: the fewest steps in which UAV k can go from its start to q_h [3, K] ignoring (3),
    max(ceil(|dxy|/(V_L T_s)), ceil(dz+/(V_A T_s)), ceil(dz-/(V_D T_s))), at least 1. When
    V_A != V_D the return leg (same length, reversed) must fit too, so both directions count."""
    start = scenario.uav_start_m.T
    dxy = np.linalg.norm(q_h[0:2] - start[0:2], axis=0)
    dz = q_h[2] - start[2]
    ts = scenario.slot_s
    up = np.maximum(dz, 0.0)
    down = np.maximum(-dz, 0.0)

    def ceil(x: np.ndarray) -> np.ndarray:
        # tolerate round-off of points placed exactly on a reach boundary
        return np.ceil(x - 1e-7)

    need = np.maximum.reduce([
        ceil(dxy / (scenario.v_level_mps * ts)),
        ceil(up / (scenario.v_ascend_mps * ts)),
        ceil(down / (scenario.v_descend_mps * ts)),
        ceil(up / (scenario.v_descend_mps * ts)),  # return leg descends what the out leg climbs
        ceil(down / (scenario.v_ascend_mps * ts)),
        np.ones_like(dxy),
    ])
    return need.astype(int)


def lower_bound_m(scenario: Scenario, q_h: np.ndarray) -> int:
    """m_L = max_k m_k: a closed-form lower bound on m (no bisection needed for the relaxation)."""
    return int(np.max(slots_needed(scenario, q_h)))


def candidate_order(m_lo: int, m_hi: int) -> list[int]:
    """Galloping order m_L, m_L+1, m_L+3, m_L+7, ... capped at m_hi (then bisection fills in)."""
    out, gap = [], 1
    m = m_lo
    while m < m_hi:
        out.append(m)
        m = m_lo + gap
        gap = 2 * gap + 1
    out.append(m_hi)
    return sorted(set(x for x in out if m_lo <= x <= m_hi))



