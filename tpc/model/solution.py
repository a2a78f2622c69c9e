"""A checked solution of one scheme on one scenario (what :func:`tpc.solve` returns)."""

from __future__ import annotations

import dataclasses

import numpy as np

from tpc.model.checker import CheckReport, ObjectiveReport, evaluate_objective
from tpc.model.objective import SUM, Objective
from tpc.core.run_outcome import RunOutcome, assess
from tpc.core.records import HoverPoints, StageReport
from tpc.model.scenario import Scenario
from tpc.model.settings import Settings


@dataclasses.dataclass
class Solution:
    """A checked solution of one scheme on one scenario.

    Attributes
    ----------
    scenario, settings : Scenario, Settings
        What was solved, with which settings.
    scheme : str
        The scheme's name (``joint``, ``pipeline``, ``seed``, ..., ``full-horizon``).
    q : numpy.ndarray
        [3, K, N+2] positions, metres.
    p : numpy.ndarray
        [K, N+2] transmit powers, watts.
    check : CheckReport
        The exact checker's report of (q, p); it passed.
    stages : dict[str, StageReport]
        Every stage, in run order.
    m, m_l : int or None
        Flying slots and their closed-form lower bound m_L (None: full horizon, fallback).
    hover : HoverPoints or None
        The hover points the flight was built on (None: full horizon, fallback).
    initial_average_sum_rate_bps_hz : float or None
        S-bar of the initial trajectory (layered, at P_max; the start for the full horizon).
    sca_start_average_sum_rate_bps_hz : float or None
        S-bar of the feasible trajectory the SCA started from.
    fallback_reason : str or None
        Why no flight was found, when this is the stay-at-start fallback.
    refined : bool or None
        Scheme ``joint``: whether the refinement over the whole horizon was kept.
    wall_time_s : float or None
        Scheme ``joint``: wall time of the whole solve (its candidates run in parallel, so the
        stages' times do not add up to it).
    initial_q, initial_p, start_q, start_p : numpy.ndarray or None
        [3, K, N+2] / [K, N+2]: the initial trajectory, and the feasible one the SCA started from.
    objective : Objective
        What was maximised (model §10); the seed's sum unless the solve asked for another.
    """

    scenario: Scenario
    settings: Settings
    scheme: str
    q: np.ndarray  # [3, K, N+2] metres
    p: np.ndarray  # [K, N+2] watts
    check: CheckReport
    stages: dict[str, StageReport]
    m: int | None = None
    m_l: int | None = None
    hover: HoverPoints | None = None
    initial_average_sum_rate_bps_hz: float | None = None
    sca_start_average_sum_rate_bps_hz: float | None = None
    fallback_reason: str | None = None
    refined: bool | None = None
    wall_time_s: float | None = None
    initial_q: np.ndarray | None = None  # [3, K, N+2] layered full-power initial trajectory
    initial_p: np.ndarray | None = None
    start_q: np.ndarray | None = None  # [3, K, N+2] the feasible trajectory the SCA started from
    start_p: np.ndarray | None = None
    objective: Objective = SUM

    @property
    def average_sum_rate_bps_hz(self) -> float:
        """S-bar, the objective: the mean over the N decision slots of the sum rate, bit/s/Hz."""
        return self.check.average_sum_rate_bps_hz

    @property
    def objective_report(self) -> ObjectiveReport:
        """The objective (model §10), every UAV's average rate, the minimum rates and the silent
        UAVs, evaluated exactly on the checked rates (:func:`tpc.model.checker.evaluate_objective`)."""
        return evaluate_objective(self.check, self.objective)

    @property
    def outcome(self) -> RunOutcome:
        """The run's :class:`tpc.core.run_outcome.RunOutcome`: ok, degraded (a stage failed on the way) or
        fallback (no flight found; the stay-at-start trajectory)."""
        return assess(self.stages, self.fallback_reason)


__all__ = ["Solution"]
