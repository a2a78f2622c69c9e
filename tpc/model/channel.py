"""The channel of the model (model §3): free-space gains UAV j -> BS k, in one place.

The gain of UAV j's signal at BS k over the noise power is ``gamma0 / d_jk^2`` per watt
(``Scenario.gamma0_per_w``; d in metres), the same for every slot and every stage. Every module
that needs gains asks this one: the exact rates (:mod:`tpc.model.rates`), the power passes, the
silent-link detours, the certificates' bounds over position boxes, and the cone programs and the
IPOPT baseline, which work in length units of ``L`` metres and powers as a share of P_max
(:func:`scaled_gain`).

Shapes: positions ``q`` [3, K, T] metres, BS positions ``bs_m`` [K, 3] metres; gains and squared
distances are [K_j, K_k, T] (UAV j, BS k, slot t).
"""

from __future__ import annotations

import numpy as np

from tpc.model.scenario import Scenario


def sq_distances_m2(q: np.ndarray, bs_m: np.ndarray) -> np.ndarray:
    """d[j, k, t] = ||q[:, j, t] - s_k||^2 in m^2 (UAV j to BS k). q: [3, K, T], bs_m: [K, 3]."""
    diff = q[:, :, None, :] - bs_m.T[:, None, :, None]  # [3, K_j, K_k, T]
    return np.einsum("ijkt,ijkt->jkt", diff, diff)


def gains_per_w(scenario: Scenario, q: np.ndarray) -> np.ndarray:
    """g[j, k, t] = gamma0 / d_jk[t]^2 in 1/W: UAV j's received SNR at BS k per watt it sends."""
    return scenario.gamma0_per_w / sq_distances_m2(q, scenario.bs_m)


def scaled_gain(scenario: Scenario, length_scale_m: float) -> float:
    """gamma0 P_max / L^2: the gain coefficient when lengths are in units of ``length_scale_m``
    and powers a share of P_max (the cone programs' and the IPOPT baseline's variables)."""
    return scenario.gamma0_per_w * scenario.p_max_w / length_scale_m**2


def gain_bounds(xlo: np.ndarray, xhi: np.ndarray, bs_m: np.ndarray, gamma0_per_w: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Interval bounds of the channel gains over position boxes.

    Parameters
    ----------
    xlo, xhi : numpy.ndarray
        [B, 3, K] corners of each UAV's position box, metres.
    bs_m : numpy.ndarray
        [K, 3] BS positions, metres.
    gamma0_per_w : float
        gamma0 (1/W): the gain at 1 m over the noise power.

    Returns
    -------
    g_up, g_lo : numpy.ndarray
        [B, K_j, K_k] gamma0 / d^2 from the box point of UAV j nearest BS k (``g_up``) and from
        the farthest (``g_lo``), per watt.
    """
    s = bs_m.T[None, :, None, :]  # [1, 3, 1, K_k]
    lo, hi = xlo[:, :, :, None], xhi[:, :, :, None]  # [B, 3, K_j, 1]
    near = np.maximum(np.maximum(lo - s, s - hi), 0.0)  # [B, 3, K_j, K_k]
    far = np.maximum(np.abs(lo - s), np.abs(hi - s))
    d_near = np.maximum(np.einsum("bijk,bijk->bjk", near, near), 1e-300)
    d_far = np.maximum(np.einsum("bijk,bijk->bjk", far, far), 1e-300)
    with np.errstate(over="ignore"):  # a box that reaches its BS: no finite upper bound, g_up = inf
        return gamma0_per_w / d_near, gamma0_per_w / d_far


__all__ = ["sq_distances_m2", "gains_per_w", "scaled_gain", "gain_bounds"]
