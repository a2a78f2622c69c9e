"""What a solve maximises: the objective seam (model §10).

An :class:`Objective` is a function of the UAVs' average rates R_bar_k = (1/N) sum_n R_k[n]
(bit/s/Hz) plus optional minimum-rate constraints R_bar_k >= r_k:

- ``sum``: sum_k R_bar_k, the seed's objective and the default (per-slot separable);
- ``weighted``: sum_k w_k R_bar_k (per-slot separable);
- ``max-min``: min_k R_bar_k / w_k (weights optional; Wu, Zeng and Zhang, IEEE TWC 2018);
- ``proportional``: sum_k w_k ln R_bar_k (proportional fairness; -inf when some R_bar_k = 0).

The object says how it is evaluated exactly (:meth:`Objective.value`, from average rates the
exact model computes); its cone form in a convex step is :class:`tpc.conic.subproblem.ObjectiveForm`.
Sum and weighted sum are sums over slots of one per-slot function, so Lemmas 1-2 hold for them
(model §10). The plain ``sum`` without minimum rates
(:attr:`Objective.is_plain_sum`) runs the code paths of the seed's objective unchanged, so its
results are bit-identical to a solve that names no objective.

This module imports only the scenario's errors and NumPy: every layer may use it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from tpc.core.errors import ScenarioError, did_you_mean

#: The objective kinds, in the order the CLI lists them.
KINDS = ("sum", "weighted", "max-min", "proportional")

#: Fields of the scenario file's ``[objective]`` table.
TABLE_FIELDS = ("kind", "weights", "min_rates_bps_hz")


@dataclasses.dataclass(frozen=True)
class Objective:
    """An objective over the UAVs' average rates (module docstring).

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    weights : tuple of float or None
        [K] positive per-UAV weights (``weighted``, ``max-min``, ``proportional``); None = all 1.
    min_rates_bps_hz : tuple of float or None
        [K] minimum average rates r_k >= 0 in bit/s/Hz (0 = no constraint for that UAV); None =
        no constraint.
    penalty : float or None
        Soft minimum rates (``sum`` / ``weighted`` only, the objective stage's penalty phase,
        model §10): the value is the objective minus ``penalty`` times the total shortfall
        sum_k max(r_k - R_bar_k, 0), and a shortfall is allowed. None (the scenario file's only
        choice): the minimum rates are constraints.
    """

    kind: str = "sum"
    weights: tuple[float, ...] | None = None
    min_rates_bps_hz: tuple[float, ...] | None = None
    penalty: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ScenarioError(f"objective.kind: '{self.kind}' is not one of {', '.join(KINDS)}")
        for field in ("weights", "min_rates_bps_hz"):
            value = getattr(self, field)
            if value is None:
                continue
            try:
                arr = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise ScenarioError(f"objective.{field}: expected a list of numbers, got {value!r}") from None
            if not all(math.isfinite(v) for v in arr):
                raise ScenarioError(f"objective.{field}: every entry must be finite, got {list(arr)}")
            if field == "weights" and not all(v > 0 for v in arr):
                raise ScenarioError(f"objective.weights: every weight must be > 0, got {list(arr)}")
            if field == "min_rates_bps_hz" and not all(v >= 0 for v in arr):
                raise ScenarioError(f"objective.min_rates_bps_hz: every rate must be >= 0, got {list(arr)}")
            object.__setattr__(self, field, arr)
        if self.kind == "sum" and self.weights is not None:
            raise ScenarioError("objective.weights: 'sum' takes no weights (use kind = \"weighted\")")
        if self.min_rates_bps_hz is not None and not any(self.min_rates_bps_hz):
            object.__setattr__(self, "min_rates_bps_hz", None)
        if self.penalty is not None and not (self.separable and self.min_rates_bps_hz is not None
                                             and math.isfinite(self.penalty) and self.penalty > 0):
            raise ScenarioError(f"objective.penalty: a finite penalty > 0 on 'sum' or 'weighted' with minimum "
                                f"rates only, got {self.penalty!r} on {self.kind}")

    # ---- what it is -------------------------------------------------------------------------

    @property
    def is_plain_sum(self) -> bool:
        """The seed's objective with no rate constraint: solved by the unchanged code paths."""
        return self.kind == "sum" and self.min_rates_bps_hz is None

    @property
    def separable(self) -> bool:
        """Sum or weighted sum: one per-slot function summed over the slots (model §10), the
        objectives that Lemmas 1-2 and the penalised first phase apply to."""
        return self.kind in ("sum", "weighted")

    @property
    def symmetric_optimum_proved(self) -> bool:
        """Lemma 1 holds (model §10): a separable objective (sum or weighted) without minimum rates,
        so some best trajectory is symmetric and the half horizon loses nothing."""
        return self.separable and self.min_rates_bps_hz is None

    @property
    def name(self) -> str:
        """Short label for messages and tables, e.g. ``max-min`` or ``weighted+min-rate``."""
        if self.min_rates_bps_hz is None:
            return self.kind
        return self.kind + ("+soft-min-rate" if self.penalty is not None else "+min-rate")

    def check_size(self, K: int) -> None:
        """Raise a one-line :class:`ScenarioError` unless every per-UAV list has K entries."""
        for field in ("weights", "min_rates_bps_hz"):
            value = getattr(self, field)
            if value is not None and len(value) != K:
                raise ScenarioError(f"objective.{field}: expected {K} entries (one per UAV), got {len(value)}")

    def uav_weights(self, K: int) -> np.ndarray:
        """[K] the weights (all 1 when none are given)."""
        return np.ones(K) if self.weights is None else np.asarray(self.weights, dtype=float)

    def min_rates(self, K: int) -> np.ndarray:
        """[K] bit/s/Hz, the minimum rates (all 0 when none are given)."""
        return np.zeros(K) if self.min_rates_bps_hz is None else np.asarray(self.min_rates_bps_hz, dtype=float)

    # ---- exact evaluation -----------------------------------------------------------------------

    def value(self, avg_bps_hz: np.ndarray) -> float:
        """The objective at average rates ``avg_bps_hz`` [K] (bit/s/Hz; ``proportional``: ln of it;
        with a ``penalty``, minus it times the total shortfall).

        Exact: the rates come from :func:`tpc.model.rates.rates_bps_hz`, not from a solver."""
        avg = np.asarray(avg_bps_hz, dtype=float)
        w = self.uav_weights(avg.size)
        soft = 0.0 if self.penalty is None else self.penalty * float(np.sum(self.shortfall(avg)))
        if self.kind == "sum":
            return float(np.sum(avg)) - soft
        if self.kind == "weighted":
            return float(np.dot(w, avg)) - soft
        if self.kind == "max-min":
            return float(np.min(avg / w))
        with np.errstate(divide="ignore"):
            return float(np.dot(w, np.log(np.maximum(avg, 0.0))))

    def shortfall(self, avg_bps_hz: np.ndarray) -> np.ndarray:
        """[K] bit/s/Hz by which each UAV's average rate misses its minimum (0 where met)."""
        avg = np.asarray(avg_bps_hz, dtype=float)
        return np.maximum(self.min_rates(avg.size) - avg, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """The ``[objective]`` table's fields (None where not set)."""
        return {"kind": self.kind, "weights": None if self.weights is None else list(self.weights),
                "min_rates_bps_hz": None if self.min_rates_bps_hz is None else list(self.min_rates_bps_hz)}


SUM = Objective()


def objective_from_table(table: Any, K: int | None = None) -> Objective:
    """An :class:`Objective` from a scenario file's ``[objective]`` table (one-line errors naming
    the field). ``K``: check the per-UAV lists' length."""
    if not isinstance(table, dict):
        raise ScenarioError("objective: [objective] must be a table")
    unknown = sorted(set(table) - set(TABLE_FIELDS))
    if unknown:
        raise ScenarioError(f"objective.{unknown[0]}: unknown field{did_you_mean(unknown[0], TABLE_FIELDS)} "
                            f"(known: {', '.join(TABLE_FIELDS)})")
    kind = table.get("kind", "sum")
    if not isinstance(kind, str):
        raise ScenarioError(f"objective.kind: expected a string, got {kind!r}")
    obj = Objective(kind=kind, weights=table.get("weights"), min_rates_bps_hz=table.get("min_rates_bps_hz"))
    if K is not None:
        obj.check_size(K)
    return obj


def average_rates_from_slots(rates_bps_hz: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """[K] average rates from per-slot rates [K, M] with slot weights [M] (None: all 1)."""
    r = np.asarray(rates_bps_hz, dtype=float)
    if weights is None:
        return r.mean(axis=1)
    w = np.asarray(weights, dtype=float)
    return r @ w / float(np.sum(w))


__all__ = ["KINDS", "Objective", "SUM", "objective_from_table", "average_rates_from_slots"]
