"""Neutral data that the convex steps and the algorithms share: a :class:`Block` of free slots and
the :class:`SolveInfo` of one convex step. This module imports only the scenario, so every other
module (the subproblem descriptions, both solver backends, the SCA loops, the pipeline) can use
it without importing an upper one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tpc.core.records import Retry
from tpc.model.objective import Objective
from tpc.model.scenario import Scenario


def all_pairs(K: int) -> np.ndarray:
    """[K (K - 1) / 2, 2] int: every UAV pair (j, k) with j < k, in ``np.triu_indices`` order."""
    j, k = np.triu_indices(K, 1)
    return np.column_stack([j, k]).astype(np.intp)


@dataclasses.dataclass(frozen=True)
class Block:
    """M consecutive free slots between fixed anchors (model §4).

    The flight phase (anchors: start and hover point), the whole horizon (start and start), or one
    hover slot (start and start, with ``left_steps = right_steps = c`` slots of travel).

    Parameters
    ----------
    scenario : Scenario
        The scenario the slots belong to.
    M : int
        Number of free slots.
    left : np.ndarray
        [3, K] position in metres before the first free slot.
    right : np.ndarray or None
        [3, K] position in metres after the last free slot; None = no right anchor.
    left_steps, right_steps : int
        Slots of travel the first / last transition may take.
    weights : np.ndarray or None
        [M] objective weight of each free slot; None = all ones.
    pairs : np.ndarray or None
        [P, 2] int, the UAV pairs (j, k), j < k, whose collision-separation constraints (eq. 17)
        the convex steps build; None = all K (K - 1) / 2 pairs. The exact checker always checks
        every pair.
    objective : Objective or None
        What the block's steps maximise (model §10); None = the seed's sum_n w_n S[n], through the
        code paths of the seed's objective. Any other objective is a function of the UAVs' average
        rates over the block's slots, sum_n w_n R_k[n] / sum_n w_n.
    """

    scenario: Scenario
    M: int
    left: np.ndarray  # [3, K] m
    right: np.ndarray | None  # [3, K] m
    left_steps: int = 1
    right_steps: int = 1
    weights: np.ndarray | None = None  # [M]
    pairs: np.ndarray | None = None  # [P, 2] int, j < k
    objective: Objective | None = None

    def __post_init__(self) -> None:
        if self.pairs is None:
            return
        K = self.scenario.K
        pairs = np.asarray(self.pairs)
        if pairs.ndim != 2 or pairs.shape[1] != 2 or (pairs.size and not np.issubdtype(pairs.dtype, np.integer)):
            raise ValueError(f"Block.pairs: expected an integer array of shape [P, 2], got shape {pairs.shape} "
                             f"and dtype {pairs.dtype}")
        pairs = pairs.astype(np.intp).reshape(-1, 2)
        if pairs.size and not (np.all(pairs[:, 0] < pairs[:, 1]) and pairs.min() >= 0 and pairs.max() < K):
            raise ValueError(f"Block.pairs: every row must be (j, k) with 0 <= j < k < K = {K}")
        if len({tuple(r) for r in pairs.tolist()}) != len(pairs):
            raise ValueError("Block.pairs: a pair is listed twice")
        object.__setattr__(self, "pairs", pairs)

    def w(self) -> np.ndarray:
        """[M] objective weight of each free slot."""
        return np.ones(self.M) if self.weights is None else np.asarray(self.weights, dtype=float)

    def pair_index(self) -> tuple[np.ndarray, np.ndarray]:
        """(j [P], k [P]): the pairs whose separation rows are built (all pairs when ``pairs`` is None,
        in ``np.triu_indices`` order)."""
        if self.pairs is None:
            return np.triu_indices(self.scenario.K, 1)
        return self.pairs[:, 0], self.pairs[:, 1]

    def with_anchors(self, q_free: np.ndarray) -> np.ndarray:
        """[3, K, M + 1 (+1)]: the free slots [3, K, M] with their anchors attached."""
        parts = [self.left[:, :, None], q_free]
        if self.right is not None:
            parts.append(self.right[:, :, None])
        return np.concatenate(parts, axis=2)

    def steps(self) -> np.ndarray:
        """[transitions]: slots each transition may take."""
        n = self.M + (1 if self.right is not None else 0)
        steps = np.ones(n)
        steps[0] = self.left_steps
        if self.right is not None:
            steps[-1] = self.right_steps if self.M > 0 else max(self.left_steps, self.right_steps)
        return steps

    def free_slice(self) -> slice:
        """The free slots' positions within :meth:`with_anchors`' slot axis."""
        return slice(1, 1 + self.M)


@dataclasses.dataclass(frozen=True)
class SolveInfo:
    """What one convex step cost and returned.

    status: the last attempt's status in CVXPY's names (``tpc.conic.step_solver.STATUS_POLICY``);
    objective: the step's optimal value in the caller's units (rate step: sum_n w_n sum_k R_tilde
    in bit/s/Hz; FPP step: slack sum in m^2), None without a usable point; times in seconds;
    retries: every failed attempt before the used one (attempt, status, detail, decision);
    solver: the attempt whose point was used (None if none was).
    """

    status: str
    objective: float | None
    solve_time_s: float
    compile_time_s: float
    wall_time_s: float
    solver_iterations: int | None
    retries: list[Retry] = dataclasses.field(default_factory=list)
    solver: str | None = None
