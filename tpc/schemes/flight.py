"""The schemes' flight-mode choice: which SCA loop moves a block's flight
(``settings.flight_mode``), the whole-flight rate SCA (:mod:`tpc.algorithms.sca`), the segment
sweeps (:mod:`tpc.algorithms.segments`) or the parallel group iterations
(:mod:`tpc.algorithms.jacobi`). Every stage that moves a flight (the pipeline's step 3, the joint
scheme's flights, refinements and detours) asks here.
"""

from __future__ import annotations

import numpy as np

from tpc.algorithms.jacobi import jacobi_sca
from tpc.algorithms.sca import StopWhen, rate_sca
from tpc.algorithms.segments import segment_sca
from tpc.core.errors import SettingsError
from tpc.core.records import LoopResult
from tpc.model.block import Block
from tpc.model.observe import Observer
from tpc.model.settings import Settings


def use_segments(block: Block, settings: Settings) -> bool:
    """Whether ``flight_sca`` runs the segment method on this block (settings.flight_mode)."""
    if settings.flight_mode != "segments":
        return False
    return block.M > settings.segment_slots  # one segment: the whole-flight SCA is the same step


def use_jacobi(block: Block, settings: Settings) -> bool:
    """Whether ``flight_sca`` runs the Jacobi group iterations (:mod:`tpc.algorithms.jacobi`, the
    flight mode "parallel") on this block (settings.flight_mode; "auto" from K >= parallel_min_k)."""
    K = block.scenario.K
    if K < 2 or block.M == 0:
        return False
    return settings.flight_mode == "parallel" or (settings.flight_mode == "auto" and K >= settings.parallel_min_k)


def flight_sca(block: Block, q0: np.ndarray, p0: np.ndarray, settings: Settings, *, stage: str, tol: float,
               max_iter: int, observer: Observer, polish: bool = False, power_pass: bool = False,
               fix_power: bool = False, fix_trajectory: bool = False, patience: int = 1,
               stop_when: StopWhen | None = None) -> LoopResult:
    """The flight / refinement SCA of a block in the mode ``settings.flight_mode`` selects:
    :func:`tpc.algorithms.segments.segment_sca`, :func:`tpc.algorithms.jacobi.jacobi_sca` or the
    whole-block :func:`tpc.algorithms.sca.rate_sca` (always for the ablations: ``fix_power`` holds
    the powers at ``p0``, ``fix_trajectory`` the positions at ``q0``)."""
    ablation = fix_power or fix_trajectory
    if not ablation and use_jacobi(block, settings):
        return jacobi_sca(block, q0, p0, settings, stage=stage, tol=tol, max_iter=max_iter, observer=observer,
                          polish=polish, power_pass=power_pass, patience=patience, stop_when=stop_when)
    plain = block.objective is None or block.objective.is_plain_sum
    if ablation or not plain or not use_segments(block, settings):
        return rate_sca(block, q0, p0, settings, stage=stage, tol=tol, max_iter=max_iter, observer=observer,
                        polish=polish, power_pass=power_pass, fix_power=fix_power, fix_trajectory=fix_trajectory,
                        patience=patience, stop_when=stop_when)
    if settings.segment_scheduler and settings.segment_schedule != "red-black":
        raise SettingsError("setting 'segment_scheduler' needs segment_schedule = \"red-black\"")
    return segment_sca(block, q0, p0, settings, stage=stage, tol=tol, max_iter=max_iter, observer=observer,
                       polish=polish, power_pass=power_pass)


__all__ = ["flight_sca", "use_jacobi", "use_segments"]
