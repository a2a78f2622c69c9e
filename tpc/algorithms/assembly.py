"""Assembly of the full horizon from the flight phase by Lemmas 1 and 2 (model §5).

Lemma 1 (time symmetry): slot N+1-n mirrors slot n; :func:`mirror_half` builds a full horizon from
its first half, :func:`mirror_better_half` replaces the worse half of a trajectory by the mirror of
the better one. Lemma 2 (fly-hover-fly): :func:`assemble` puts an out leg, the hover and a return
leg together; :func:`assemble_at_p_max` does it with every transmitter at P_max (the initial
trajectory).

Layout as in :mod:`tpc.model.checker`: q [3, K, N+2] metres, p [K, N+2] watts, slots 0 and N+1 fixed.
"""

from __future__ import annotations

import numpy as np

from tpc.model import rates as model
from tpc.model.checker import validate_trajectory
from tpc.model.scenario import Scenario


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

    Parameters
    ----------
    scenario : Scenario
    q_out, p_out : numpy.ndarray
        [3, K, m-1] metres and [K, m-1] watts: the out leg's slots 1..m-1.
    q_h, p_h : numpy.ndarray
        [3, K] metres and [K] watts: the hover points and powers.
    m : int
        Flying slots, 1 <= m <= ceil(N/2).
    q_back, p_back : numpy.ndarray, optional
        The return leg in time-reversed order, shapes as ``q_out``/``p_out``.

    Returns
    -------
    q : numpy.ndarray
        [3, K, N+2] metres.
    p : numpy.ndarray
        [K, N+2] watts.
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


def assemble_at_p_max(scenario: Scenario, q_h: np.ndarray, m: int, out_q: np.ndarray,
                      back_q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The fly-hover-fly trajectory of :func:`assemble` with every link at P_max (flight and hover).

    Parameters
    ----------
    scenario : Scenario
    q_h : numpy.ndarray
        [3, K] hover points, metres.
    m : int
        Flying slots.
    out_q : numpy.ndarray
        [3, K, m-1] the out leg, metres.
    back_q : numpy.ndarray, optional
        [3, K, m-1] the return leg in time-reversed order (V_A != V_D); default its mirror.

    Returns
    -------
    q : numpy.ndarray
        [3, K, N+2] metres.
    p : numpy.ndarray
        [K, N+2] watts (P_max on the decision slots).
    """
    K = scenario.K
    pm = np.full((K, m - 1), scenario.p_max_w)
    return assemble(scenario, out_q, pm, q_h, np.full(K, scenario.p_max_w), m,
                    back_q, None if back_q is None else pm)


def mirror_half(scenario: Scenario, q_half: np.ndarray, p_half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The full horizon from its slots 1..c = ceil(N/2) (Lemma 1: slot N+1-n mirrors slot n).

    Parameters
    ----------
    scenario : Scenario
    q_half : numpy.ndarray
        [3, K, c] metres.
    p_half : numpy.ndarray
        [K, c] watts.

    Returns
    -------
    q : numpy.ndarray
        [3, K, N+2] metres; slots 0 and N+1 at the starts.
    p : numpy.ndarray
        [K, N+2] watts; 0 at slots 0 and N+1.
    """
    N, K, c = scenario.slots, scenario.K, scenario.half_slots
    start = scenario.uav_start_m.T
    q = np.empty((3, K, N + 2))
    p = np.zeros((K, N + 2))
    q[:, :, 0] = q[:, :, N + 1] = start
    q[:, :, 1:c + 1] = q_half
    p[:, 1:c + 1] = p_half
    h = N // 2
    q[:, :, N + 1 - np.arange(1, h + 1)] = q_half[:, :, :h]
    p[:, N + 1 - np.arange(1, h + 1)] = p_half[:, :h]
    return q, p


def mirror_better_half(scenario: Scenario, q: np.ndarray, p_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lemma 1 (model §5): overwrite the worse half of the horizon with the mirror of the better.

    With h = floor(N/2), compare sum_{n=1..h} S[n] with sum_{n=N+1-h..N} S[n]; the worse half's
    slots n get q[:, :, N+1-n] and p[:, N+1-n] (ties keep the first half). For odd N the middle
    slot c = ceil(N/2) stays; for even N the step across the middle becomes zero.

    The result is feasible whenever (q, p) is and V_A = V_D (``scenario.symmetric``); with
    V_A != V_D a mirrored climb becomes a descent at the wrong limit, so the caller must check it
    (this function does not refuse, so that the counterexample can be built).

    Parameters
    ----------
    scenario : Scenario
    q : numpy.ndarray
        [3, K, N+2] metres.
    p_w : numpy.ndarray
        [K, N+2] watts.

    Returns
    -------
    q : numpy.ndarray
        [3, K, N+2] metres, a new array (the input is not modified).
    p : numpy.ndarray
        [K, N+2] watts, a new array.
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


__all__ = ["assemble", "assemble_at_p_max", "mirror_half", "mirror_better_half"]
