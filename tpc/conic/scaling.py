"""A block in solver units and the scaling of its interference terms (model §4, §8): what every
description of :mod:`tpc.conic.subproblem` is built on.

:class:`Scaled` holds a block's data with lengths divided by L (``settings.length_scale_m``) and
powers by P_max, the solver margin applied once; :func:`interference_scaling` decides how the
interference terms of a rate step are posed (V_hat = s V, silent links fixed to 0) so that the cone
program stays well scaled, with the same optimum.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tpc.model import channel
from tpc.model.block import Block
from tpc.model.settings import Settings

# ---- the block in solver units -------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Scaled:
    """A block's data in solver units: lengths / L (``settings.length_scale_m``), powers / P_max.

    Margins (``settings.margin``) are applied here, once: speed and altitude limits are tightened
    by it and the separation distance is widened by it. The motion constraints (1), (2a), (2b)
    are read from these fields by both backends: altitude rows z_lo <= z <= z_hi, one SOC3
    (step_level, dx, dy) per UAV and transition, vertical rows -step_down <= dz <= step_up, with
    the anchors ``left`` / ``right`` as fixed ends of each UAV's sequence.
    """

    L: float  # m, the length unit
    K: int
    M: int
    margin: float  # relative solver margin
    bs: np.ndarray  # [K, 3] BS positions / L
    gamma: float  # gamma_hat = gamma_0 P_max / L^2
    left: np.ndarray  # [3, K] / L
    right: np.ndarray | None  # [3, K] / L
    step_level: np.ndarray  # [transitions] level distance per transition / L
    step_up: np.ndarray  # [transitions]
    step_down: np.ndarray  # [transitions]
    z_lo: float
    z_hi: float
    dmin2: float  # (d_min (1 + margin) / L)^2

    @classmethod
    def from_block(cls, block: Block, settings: Settings) -> "Scaled":
        """Scale ``block`` by ``settings.length_scale_m`` and apply ``settings.margin``."""
        sc = block.scenario
        L = settings.length_scale_m
        margin = settings.margin
        steps = block.steps()
        # level flight (Scenario.level_flight): every altitude held at its anchor's (dz = 0 rows,
        # the band untightened; tpc.conic.step_solver.solve_step sets the answer's z to the anchors' exactly)
        level = 0.0 if sc.level_flight else 1.0
        z_margin = 0.0 if sc.level_flight else margin
        return cls(
            L=L, K=sc.K, M=block.M, margin=margin, bs=sc.bs_m / L, gamma=channel.scaled_gain(sc, L),
            left=block.left / L, right=None if block.right is None else block.right / L,
            step_level=sc.v_level_mps * sc.slot_s * steps / L * (1.0 - margin),
            step_up=level * sc.v_ascend_mps * sc.slot_s * steps / L * (1.0 - margin),
            step_down=level * sc.v_descend_mps * sc.slot_s * steps / L * (1.0 - margin),
            z_lo=(sc.h_min_m + z_margin * sc.h_max_m) / L, z_hi=sc.h_max_m * (1.0 - z_margin) / L,
            dmin2=(sc.d_min_m * (1.0 + margin) / L) ** 2,
        )


# ---- interference scaling (model §8) -----------------------------------------------------------

#: Largest objective coefficient gamma_hat / (1 + I_bar_k) an interference term may carry before
#: the rate step is rewritten (:func:`interference_scaling`). Clarabel's equilibration rescales
#: rows and columns by at most 1e4 (``equilibrate_max_scaling``), so coefficients beyond that
#: relative to the rate terms (O(1)) cannot be balanced. gamma_hat = gamma_0 P_max / L^2 is 1e3
#: for the seed's radio values, so no ordinary scenario reaches it.
INTERFERENCE_COEF_MAX = 1e4


@dataclasses.dataclass(frozen=True)
class InterferenceScaling:
    """How the interference terms of one rate step are posed (:func:`interference_scaling`).

    scale: [K, M] factor s_k[n]: the solver variable is V_hat = s V, so the objective carries
    gamma_hat / ((1 + I_bar) s) per term and the cone V_hat ell >= s a_j^2. silent: [K, M] links
    with a_bar exactly 0 at the expansion point (only marked when rewritten): their a_j is fixed
    to 0 and their interference cones are replaced by ell_jk >= 0."""

    rewritten: bool
    scale: np.ndarray  # [K, M]
    silent: np.ndarray  # [K, M] bool


def interference_scaling(scaled: Scaled, x_bar: np.ndarray, a_bar: np.ndarray,
                         fix_power: bool = False, mark_silent: bool = False) -> InterferenceScaling:
    """Pose the interference terms of a rate step so the cone program stays well scaled; the
    mathematics (optimal value, and an optimal point of the original program) is unchanged.

    The linearised interference term of link k costs gamma_hat / (1 + I_bar_k) per unit of
    V_jk >= a_j^2 / ell_jk. With a huge gamma_hat (P_max = 1e10 W, noise -250 dBm/Hz, ...) and
    the interferers of k (nearly) silent, that coefficient is ~gamma_hat = 1e13 while V is
    ~1e-13 or 0, and Clarabel reports 'unbounded' or a numerical error. When some coefficient
    exceeds :data:`INTERFERENCE_COEF_MAX`, every interference term is rewritten:

    - V_hat = coef_k V (a change of variables): each term's objective coefficient becomes the
      slot weight, and the cone reads V_hat ell >= coef_k a_j^2;
    - a link with a_bar_j = 0 exactly: its amplitude enters no rate term (c1 = 2 gamma a_bar /
      d_bar = 0) and only costs interference, so every optimum has a_j = 0 and V_jk = 0; a_j is
      fixed to 0 and its cones become the one constraint they still imposed, ell_jk >= 0.

    Below the threshold nothing changes (the program is bit-identical), so every result on
    ordinary inputs is as before, except with ``mark_silent`` (a group step of the parallel mode,
    model §6c): then the links with a_bar_j = 0 are marked silent at any scale, by the same
    argument (their a_j = 0 at every optimum), which removes most of a group program's
    interference cones after the power pass.

    Parameters
    ----------
    scaled : Scaled
        The block in solver units.
    x_bar : np.ndarray
        [3, K, M] expansion point, scaled positions.
    a_bar : np.ndarray
        [K, M] expansion amplitudes sqrt(p / P_max) in [0, 1].
    fix_power : bool
        The amplitudes are held fixed (no link is marked silent).
    mark_silent : bool
        Mark the silent links whether or not the terms are rewritten.

    Returns
    -------
    InterferenceScaling
    """
    K, M = a_bar.shape
    ones, none = np.ones((K, M)), np.zeros((K, M), dtype=bool)
    if K < 2:
        return InterferenceScaling(False, ones, none)
    silent = none if fix_power else (a_bar == 0.0)
    g = x_bar[:, :, None, :] - scaled.bs.T[:, None, :, None]  # [3, j, k, M]
    d_bar = np.einsum("cjkm,cjkm->jkm", g, g)  # [j, k, M]
    off = ~np.eye(K, dtype=bool)[:, :, None]
    i_bar = scaled.gamma * np.sum(np.where(off, a_bar[:, None, :] ** 2 / d_bar, 0.0), axis=0)  # [k, M]
    coef = scaled.gamma / (1.0 + i_bar)  # [k, M]
    if not coef.max() > INTERFERENCE_COEF_MAX:
        return InterferenceScaling(False, ones, silent if mark_silent else none)
    return InterferenceScaling(True, coef, silent)
