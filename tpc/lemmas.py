"""The structural lemmas of model §5 as operations on full-horizon trajectories.

Layout as in :mod:`tpc.checker`: q [3, K, N+2] metres, p [K, N+2] watts, slots 0 and N+1 fixed.
"""

from __future__ import annotations

import numpy as np

from tpc import model
from tpc.checker import validate_trajectory
from tpc.scenario import Scenario


def mirror_better_half(scenario: Scenario, q: np.ndarray, p_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lemma 1 (model §5): overwrite the worse half of the horizon with the mirror of the better.

    With h = floor(N/2), compare sum_{n=1..h} S[n] with sum_{n=N+1-h..N} S[n]; the worse half's
    slots n get q[:, :, N+1-n] and p[:, N+1-n] (ties keep the first half). For odd N the middle
    slot c = ceil(N/2) stays; for even N the step across the middle becomes zero. Returns new
    arrays (q', p') of the same shapes; the inputs are not modified.

    The result is feasible whenever (q, p) is and V_A = V_D (``scenario.symmetric``); with
    V_A != V_D a mirrored climb becomes a descent at the wrong limit, so the caller must check it
    (this function does not refuse, so that the counterexample can be built).
    """
    q, p_w = validate_trajectory(scenario, q, p_w)
    N = scenario.N
    h = N // 2
    if h == 0:
        return q, p_w
    s = model.sum_rate_bps_hz(scenario, q[:, :, 1:N + 1], p_w[:, 1:N + 1])  # [N], slot n at n-1
    first, second = float(s[:h].sum()), float(s[N - h:].sum())
    target = np.arange(N + 1 - h, N + 1) if first >= second else np.arange(1, h + 1)  # [h]
    source = N + 1 - target
    q[:, :, target] = q[:, :, source]
    p_w[:, target] = p_w[:, source]
    return q, p_w
