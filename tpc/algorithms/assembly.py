"""Assembly of the full horizon from the flight phase by Lemmas 1 and 2 (model §5)."""

from __future__ import annotations

import numpy as np

from tpc.scenario import Scenario


def assemble(
    scenario: Scenario,
    q_out: np.ndarray,
    p_out: np.ndarray,
    q_h: np.ndarray,
    p_h: np.ndarray,
    m: int,
    q_back: np.ndarray | None = None,
    p_back: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Full (q [3, K, N+2] m, p [K, N+2] W) of the fly-hover-fly form.

    Slots 1..m-1 fly out (q_out [3, K, m-1], p_out [K, m-1]), slots m..N+1-m hover at (q_h [3, K],
    p_h [K]), slots N+2-m..N fly back. The return leg is the mirror image of the out leg
    (Lemma 1) unless ``q_back``/``p_back`` are given: the return leg solved on its own, in
    time-reversed order (its slot i is the return leg's slot N+1-i, i = 1..m-1), as needed
    when V_A != V_D. Power at the fixed slots 0 and N+1 is 0 (they are not transmission slots).
    """
    N, K = scenario.slots, scenario.K
    if not 1 <= m <= scenario.half_slots:
        raise ValueError(f"assembly: m = {m} must lie in [1, ceil(N/2) = {scenario.half_slots}]")
    start = scenario.uav_start_m.T
    q = np.empty((3, K, N + 2))
    p = np.zeros((K, N + 2))
    q[:, :, 0] = start
    q[:, :, N + 1] = start
    q[:, :, 1:m] = q_out
    p[:, 1:m] = p_out
    q[:, :, m:N + 2 - m] = q_h[:, :, None]
    p[:, m:N + 2 - m] = p_h[:, None]
    qb = q_out if q_back is None else q_back
    pb = p_out if p_back is None else p_back
    # slot N+1-i <- reversed leg slot i, for i = 1..m-1
    q[:, :, N + 2 - m:N + 1] = qb[:, :, ::-1]
    p[:, N + 2 - m:N + 1] = pb[:, ::-1]
    return q, p
