"""One backend-neutral description of each convex subproblem of the SCA (model §4, §8).

A description holds everything the cone program is made of, computed once: the block's data in
solver units (:class:`Scaled`: lengths / L, powers / P_max), the variable layout, and for each
constraint family its coefficients and cone kind, with every rescaling already applied (the
exponential cones see u / u_bar, the interference terms V_hat = s V of
:func:`interference_scaling`; both in :mod:`tpc.conic.scaling`). Both backends consume the same object: :mod:`tpc.conic.clarabel_direct`
lays it out as ``min c'x  s.t.  A x + slk = b,  slk in K`` for Clarabel, :mod:`tpc.conic.cvxpy_backend` writes it
as a readable ``cvxpy.Problem`` (and hands that to Clarabel or SCS). So the two are one cone
program, and a catalogue test (``tests/test_subproblems.py``) checks that they agree. Which
attempts run, and what their statuses mean, is :mod:`tpc.conic.step_solver`; what an attempt is asked and
answers, :mod:`tpc.conic.attempt`.

Subproblem kinds:

- :class:`RateStep`, problem (18) linearised at (q_bar, p_bar): maximise sum_n w_n sum_k R_tilde
  subject to (1), (2a), (2b), (4) and the linearised (3); ``held_power`` (the powers held) and
  ``fix_trajectory`` give the trajectory-only and power-only variants.
- :class:`FppStep`, the FPP-SCA step (seed eq. 22): minimise the slack of the linearised
  separation subject to (1), (2a), (2b).

A rate step may move only a group of UAVs (``moving_uavs``, the parallel flight mode of
:mod:`tpc.algorithms.jacobi`, model §6c): the other UAVs' positions and amplitudes are held at the
expansion point, so their terms of the surrogate are constants, and the separation rows of a pair
with one UAV in the group are split (:func:`_separation`) so that the groups' steps, taken at
once, still satisfy the linearised (3). The description keeps the full layout; the Clarabel
backend removes the held columns and every cone they alone make up.

Separation rows are built over ``Block.pairs`` (all pairs by default).

Variable layout (column blocks, each in (k, n) row-major order, index k*M + n):
    rate: x, y, z (K M each) | a (K M) | w (K M) | v (K (K-1) M, order (k, j != k, n)) | t (K M)
    FPP:  x, y, z | slack (P M) for the P pairs of the block.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from tpc.conic.scaling import InterferenceScaling, Scaled, interference_scaling
from tpc.model.block import Block
from tpc.model.settings import Settings

# ---- variable layout and constraint families ---------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Layout:
    """Column indices of each variable block (see the module docstring); None = block absent."""

    n_var: int
    x: tuple[np.ndarray, np.ndarray, np.ndarray]  # [K, M] each: scaled x, y, z
    a: np.ndarray | None = None  # [K, M] amplitudes
    w: np.ndarray | None = None  # [K, M] epigraph of ||x_k - x_bar_k||^2
    v: np.ndarray | None = None  # [K, K-1, M] interference epigraphs V_hat (k, j != k, n)
    t: np.ndarray | None = None  # [K, M] log terms, t <= ln u
    slack: np.ndarray | None = None  # [P, M] separation slack (FPP)
    extra: np.ndarray | None = None  # the objective form's own columns (ObjectiveForm), after all others


@dataclasses.dataclass(frozen=True, eq=False)
class Separation:
    """Linearised separation (eq. 17) over the block's pairs, one nonnegative row per (pair, slot):

    sum_c 2 db[c] (x_k - x_j)[c] - sq >= dmin2 (- slack in the FPP step),
    with db = x_bar_k - x_bar_j and sq = ||db||^2."""

    j: np.ndarray  # [P] int
    k: np.ndarray  # [P] int
    db: np.ndarray  # [3, P, M]
    sq: np.ndarray  # [P, M]
    dmin2: float
    pair: np.ndarray | None = None  # [P] int, each pair's index in the block's pair list (Block.pair_index)
    rows: np.ndarray | None = None  # [P, M] bool, the rows the program builds (None: all); a group step's working set

    def n_built(self) -> int:
        """How many rows the program builds."""
        return self.sq.size if self.rows is None else int(self.rows.sum())

    def slack(self, x: np.ndarray) -> np.ndarray:
        """[P, M] every row's value minus its bound at the scaled positions x [3, K, M] (>= 0:
        satisfied), built or not."""
        return np.einsum("cpm,cpm->pm", 2.0 * self.db, x[:, self.k, :] - x[:, self.j, :]) - self.sq - self.dmin2


@dataclasses.dataclass(frozen=True, eq=False)
class Interference:
    """The linearised interference terms (model §4) for K > 1, after :func:`interference_scaling`.

    For each (k, j != k, n), ell = lconst + 2 sum_c gl[c] x_j[c] (the tangent of d_jk). Where
    ``keep``: a rotated cone (V_hat + ell, 2 root a_j, V_hat - ell) in SOC3, i.e.
    V_hat ell >= root^2 a_j^2. Elsewhere (a silent transmitter): V_hat = 0 and, with
    ``ell_floor``, ell >= 0, the one constraint the cone still imposed on the positions. A group
    step (model §6c) goes without it: a_j = 0 there, so the term is 0 whatever ell, and the row
    would only keep the UAV behind a tangent plane of a BS it does not transmit to.
    Objective: minus norm sum w_n coef[k, n] V_hat[k, j, n]."""

    jj: np.ndarray  # [K, K-1] int, the transmitters j != k of each receiver k
    lconst: np.ndarray  # [K, K-1, M]
    gl: tuple[np.ndarray, np.ndarray, np.ndarray]  # [K, K-1, M] each
    keep: np.ndarray  # [K, K-1, M] bool
    root: np.ndarray  # [K, K-1, M] sqrt(scale_k)
    coef: np.ndarray  # [K, M] gamma_hat / (1 + I_bar_k) / scale_k
    ell_floor: bool = True  # a silent transmitter's cone becomes ell >= 0 (else nothing)


@dataclasses.dataclass(frozen=True, eq=False)
class RateCones:
    """The rate terms: one exponential cone (t - ln u_bar, 1, u / u_bar) per (k, n), i.e.
    t <= ln u, where u / u_bar = u0 + sum_j (ca a_j - cw w_j - sum_c cx[c] x_j[c]) is the first
    log argument of the surrogate divided by its value u_bar at the expansion point (model §8)."""

    u_bar: np.ndarray  # [K, M]
    log_u_bar: np.ndarray  # [K, M]
    u0: np.ndarray  # [K, M]
    ca: np.ndarray  # [j, k, M]
    cw: np.ndarray  # [j, k, M]
    cx: tuple[np.ndarray, np.ndarray, np.ndarray]  # [j, k, M] each


@dataclasses.dataclass(frozen=True, eq=False)
class ObjectiveForm:
    """A step's objective other than the seed's sum (model §10), over the surrogate average rates

        A_k = sum_n avg_t[k, n] t_kn - sum_n avg_v[k, n] sum_{j != k} V_hat_kjn + avg_const[k]   (nats),

    the block's weighted average sum_n w_n R_tilde_k[n] / sum_n w_n of each UAV's concave rate
    surrogate: a global lower bound of its true average rate, tight at the expansion point. The
    form adds to the rate step:

    - ``sum`` / ``weighted``: maximise sum_k uav_w_k A_k / sum_k uav_w_k (no extra column);
    - ``max-min``: one column tau, rows A_k >= uav_w_k tau, maximise tau;
    - ``proportional``: K columns s_k, exponential cones s_k <= ln A_k, maximise
      sum_k uav_w_k s_k / sum_k uav_w_k;
    - with ``min_nats``: rows A_k >= min_nats_k for every UAV with a minimum rate;
    - with a ``penalty`` (``sum`` / ``weighted``, soft minimum rates): instead, K columns s_k >= 0,
      rows A_k + s_k >= min_nats_k, and ``penalty * sum_k s_k / sum_k uav_w_k`` subtracted.

    Each is concave and nondecreasing in every A_k, so it is a lower bound of the objective at the
    true average rates, tight at the expansion point: a minorise-maximise step (tested)."""

    kind: str
    uav_w: np.ndarray  # [K]
    avg_t: np.ndarray  # [K, M] coefficient of t_kn in A_k
    avg_v: np.ndarray  # [K, M] coefficient of each V_hat_kjn (j != k) in A_k, with the minus sign taken out
    avg_const: np.ndarray  # [K] nats
    min_nats: np.ndarray | None  # [K] nats (0: no constraint), with the solver margin added
    penalty: float | None = None  # soft minimum rates: the cost of a shortfall (bit/s/Hz per bit/s/Hz)

    def value_bps_hz(self, raw: float) -> float:
        """The step's optimal (maximised) value in the objective's units (bit/s/Hz; ``proportional``:
        sum_k w_k ln of bit/s/Hz), from the program's ``raw`` value."""
        ws = float(np.sum(self.uav_w))
        if self.kind == "max-min":
            return raw / np.log(2.0)
        if self.kind == "proportional":
            return raw * ws - ws * np.log(np.log(2.0))
        return (raw * ws + float(np.dot(self.uav_w, self.avg_const))) / np.log(2.0)


#: Relative and absolute margin (nats) a step adds to a minimum rate, so that the solver's feasibility
#: tolerance cannot leave the true average rate below it.
MIN_RATE_MARGIN = (1e-6, 1e-9)


def objective_form(objective, weights: np.ndarray, rate_const: np.ndarray, coef: np.ndarray | None) -> ObjectiveForm:
    """The :class:`ObjectiveForm` of ``objective`` on a block with slot weights ``weights`` [M];
    ``rate_const`` [K, M] the surrogate's constant per (k, n) in nats, ``coef`` [K, M] the cost per
    unit of V_hat (:class:`Interference`; None for K = 1)."""
    K, M = rate_const.shape
    share = weights / float(np.sum(weights))  # [M]
    avg_t = np.broadcast_to(share[None, :], (K, M)).copy()
    avg_v = np.zeros((K, M)) if coef is None else share[None, :] * coef
    r = objective.min_rates(K) * np.log(2.0)
    min_nats = None
    if objective.min_rates_bps_hz is not None:
        min_nats = np.where(r > 0, r * (1.0 + MIN_RATE_MARGIN[0]) + MIN_RATE_MARGIN[1], 0.0)
    return ObjectiveForm(kind=objective.kind, uav_w=objective.uav_weights(K), avg_t=avg_t, avg_v=avg_v,
                         avg_const=rate_const @ share, min_nats=min_nats, penalty=objective.penalty)


@dataclasses.dataclass(frozen=True, eq=False)
class RateStep:
    """Problem (18) on a block, linearised at (x_bar, a_bar), in solver units.

    The objective is ``norm * (sum_{k,n} w_n t_kn - sum cost V_hat)`` (maximised); its optimal
    value ``raw`` maps to sum_n w_n sum_k R_tilde in nats as ``raw / norm + const``.
    """

    block: Block
    settings: Settings
    scaled: Scaled
    x_bar: np.ndarray  # [3, K, M] scaled
    a_bar: np.ndarray  # [K, M]
    weights: np.ndarray  # [M]
    layout: Layout
    fix_a: np.ndarray | None  # [K, M] amplitudes held fixed, or None
    fix_trajectory: bool
    silent: np.ndarray  # [K, M] bool, amplitudes fixed to 0 (interference_scaling)
    moving_uavs: np.ndarray | None  # [K] bool, the UAVs whose variables move (None: all); others held at the expansion point
    linearised_others: bool  # the linearised group step (the setting parallel_group_step = "linearised")
    separation: Separation | None  # None when fix_trajectory or K = 1
    interference: Interference | None  # None when K = 1
    rates: RateCones
    norm: float  # 1 / (K sum w)
    const: float  # nats
    scaling: InterferenceScaling
    objective: ObjectiveForm | None = None  # None: the seed's sum_n w_n sum_k R_tilde
    build_time_s: float = 0.0  # s, computing this description
    cache: dict[str, Any] = dataclasses.field(default_factory=dict, repr=False)  # per-backend builds
    kind: str = "rate"

    def objective_nats(self, raw: float) -> float:
        """sum_n w_n sum_k R_tilde in nats from the scaled program's optimal (maximised) value."""
        return raw / self.norm + self.const

    def objective_value(self, raw: float) -> float:
        """The step's optimal value in the caller's units: sum_n w_n sum_k R_tilde in bit/s/Hz for
        the seed's objective, else :meth:`ObjectiveForm.value_bps_hz`."""
        if self.objective is None:
            return self.objective_nats(raw) / np.log(2.0)
        return self.objective.value_bps_hz(raw)


@dataclasses.dataclass(frozen=True, eq=False)
class FppStep:
    """The FPP-SCA step (seed eq. 22) on a block, linearised at x_bar, in solver units: minimise
    sum(slack) / dmin2 over (1), (2a), (2b) and the slackened separation, slack >= 0."""

    block: Block
    settings: Settings
    scaled: Scaled
    x_bar: np.ndarray  # [3, K, M] scaled
    layout: Layout
    separation: Separation
    build_time_s: float = 0.0  # s, computing this description
    cache: dict[str, Any] = dataclasses.field(default_factory=dict, repr=False)  # per-backend builds
    kind: str = "fpp"

    def full_slack(self, s: np.ndarray) -> np.ndarray:
        """[P, M] the slack of every row from the solution's slack columns (a row left out of a
        working set: 0)."""
        rows = self.separation.rows
        if rows is None:
            return s
        out = np.zeros(rows.shape)
        out[rows] = s
        return out


def _separation(scaled: Scaled, block: Block, x_bar: np.ndarray, moving_uavs: np.ndarray | None = None,
                rows: np.ndarray | None = None) -> Separation:
    """The block's pairs; with a group ``moving_uavs`` [K] bool, only the pairs with a UAV in the group,
    and a pair with exactly one UAV in it split in halves (model §6c). ``rows`` [P_block, M] bool:
    only those rows are built (a working set, :func:`tpc.conic.step_solver.solve_working_set`).

    In the displacements D = x - x_bar the linearised (3) reads 2 db.(D_k - D_j) >= dmin2 - sq. A
    split pair asks each side for half: 2 db.D_k >= (dmin2 - sq) / 2 in k's group and
    -2 db.D_j >= (dmin2 - sq) / 2 in j's, so the two groups' steps taken at once satisfy the
    whole row. With the other UAV held at x_bar, the row 2 db.(x_k - x_j) - sq' >= dmin2 says
    exactly that for sq' = 1.5 sq - 0.5 dmin2."""
    j, k = block.pair_index()
    if rows is not None:
        _check_point("separation_rows", rows, (j.size, block.M))
    pair = np.arange(j.size)
    if moving_uavs is not None:
        touch = moving_uavs[j] | moving_uavs[k]
        j, k, pair = j[touch], k[touch], pair[touch]
    db = x_bar[:, k, :] - x_bar[:, j, :]  # [3, P, M]
    sq = np.einsum("cpm,cpm->pm", db, db)
    if moving_uavs is not None:
        split = moving_uavs[j] != moving_uavs[k]
        sq = np.where(split[:, None], 1.5 * sq - 0.5 * scaled.dmin2, sq)
    return Separation(j=j, k=k, db=db, sq=sq, dmin2=scaled.dmin2, pair=pair,
                      rows=None if rows is None else np.asarray(rows, dtype=bool)[pair])


def _check_point(name: str, x: np.ndarray, shape: tuple[int, ...]) -> None:
    """A wrong shape would otherwise surface as a broadcasting error deep in the assembly."""
    if np.shape(x) != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {np.shape(x)}")


def describe_rate_step(
    block: Block, q_bar: np.ndarray, p_bar: np.ndarray, settings: Settings, *, held_power: np.ndarray | None = None,
    fix_trajectory: bool = False, moving_uavs: np.ndarray | None = None, linearised_others: bool = False,
    separation_rows: np.ndarray | None = None,
) -> RateStep:
    """The rate step (problem 18) on ``block``, linearised at (q_bar, p_bar).

    Parameters
    ----------
    block : Block
        The free slots, their anchors, weights and separation pairs.
    q_bar : np.ndarray
        [3, K, M] expansion positions in metres.
    p_bar : np.ndarray
        [K, M] expansion powers in W.
    settings : Settings
        Length scale, margin, solver tolerances and backend.
    held_power : np.ndarray or None
        [K, M] powers in W held fixed (trajectory-only variant; the loops' flag ``fix_power``).
    fix_trajectory : bool
        Hold the positions at q_bar (power-only variant).
    moving_uavs : np.ndarray or None
        [K] bool: only these UAVs' positions and amplitudes are variables, the others are held at
        (q_bar, p_bar), and split separation rows (:func:`_separation`); None = every UAV.
    linearised_others : bool
        With ``moving_uavs``: the linearised group step of model §6c (the setting
        ``parallel_group_step = "linearised"``). The rate term of every BS
        whose own UAV is held (its exponential cone, t <= ln u) enters by the tangent of ln at
        the expansion point, t <= ln u_bar + u / u_bar - 1, instead of the cone; everything else is
        the group step. The program keeps the group's own BSs' exponential cones only (g M of
        K M for a group of g UAVs). Direct Clarabel backend only.
    separation_rows : np.ndarray or None
        [P, M] bool over the block's pairs (:meth:`Block.pair_index`) and slots: only these
        separation rows are built (None: all). A relaxation: its optimum is the full step's when it
        satisfies every row left out (:meth:`Separation.slack`), which the caller must check
        (:func:`tpc.algorithms.jacobi.group_step` does).

    Returns
    -------
    RateStep
        The cone program, with its coefficients computed once.
    """
    t0 = time.perf_counter()
    sc = block.scenario
    K, M = sc.K, block.M
    _check_point("q_bar", q_bar, (3, K, M))
    _check_point("p_bar", p_bar, (K, M))
    if held_power is not None:
        _check_point("held_power", held_power, (K, M))
    moving = None
    if moving_uavs is not None:
        _check_point("moving_uavs", moving_uavs, (K,))
        moving = np.asarray(moving_uavs, dtype=bool)
        if not moving.any():
            raise ValueError("moving_uavs: at least one UAV must move")
        if moving.all():
            moving = None
    if linearised_others and moving is None:
        raise ValueError("linearised_others: only for a group step (moving_uavs with at least one UAV held)")
    scaled = Scaled.from_block(block, settings)
    x_bar = q_bar / scaled.L
    a_bar = np.sqrt(np.clip(p_bar / sc.p_max_w, 0.0, 1.0))  # [K, M]
    fix_a = None if held_power is None else np.sqrt(np.clip(held_power / sc.p_max_w, 0.0, 1.0))
    w = block.w()

    KM = K * M
    idx = np.arange(KM).reshape(K, M)
    nV = K * (K - 1) * M
    objective = block.objective if block.objective is not None and not block.objective.is_plain_sum else None
    if objective is not None and held_power is not None:
        raise ValueError(f"objective '{objective.name}': only steps with every power a variable (not the "
                         "trajectory-only ablation)")
    n_extra = 0 if objective is None else {"max-min": 1, "proportional": K}.get(
        objective.kind, K if objective.penalty is not None else 0)
    layout = Layout(
        n_var=6 * KM + nV + n_extra, x=tuple(idx + c * KM for c in range(3)), a=idx + 3 * KM, w=idx + 4 * KM,
        v=(np.arange(nV) + 5 * KM).reshape(K, K - 1, M) if K > 1 else None, t=idx + 5 * KM + nV,
        extra=np.arange(n_extra) + 6 * KM + nV if objective is not None else None,
    )
    separation = _separation(scaled, block, x_bar, moving, separation_rows) if (not fix_trajectory and K > 1) else None
    scaling = interference_scaling(scaled, x_bar, a_bar, fix_power=fix_a is not None, mark_silent=moving is not None)

    g = x_bar[:, :, None, :] - scaled.bs.T[:, None, :, None]  # [3, j, k, M]
    d_bar = np.einsum("cjkm,cjkm->jkm", g, g)  # [j, k, M]
    off = ~np.eye(K, dtype=bool)
    i_bar = scaled.gamma * np.sum(np.where(off[:, :, None], a_bar[:, None, :] ** 2 / d_bar, 0.0), axis=0)  # [k, M]
    c1 = 2.0 * scaled.gamma * a_bar[:, None, :] / d_bar  # [j, k, M]
    c2 = scaled.gamma * a_bar[:, None, :] ** 2 / d_bar**2  # [j, k, M]
    gx = np.einsum("cjkm,cjm->jkm", g, x_bar)  # g . x_bar_j  [j, k, M]

    interference = None
    if K > 1:
        jj = np.array([[j for j in range(K) if j != k] for k in range(K)])  # [K, K-1]
        kk = np.repeat(np.arange(K)[:, None], K - 1, axis=1)
        keep = ~scaling.silent[jj, :]  # [K, K-1, M]
        interference = Interference(
            jj=jj, lconst=(d_bar - 2.0 * gx)[jj, kk, :], gl=tuple(g[c][jj, kk, :] for c in range(3)), keep=keep,
            root=np.broadcast_to(np.sqrt(scaling.scale)[:, None, :], keep.shape),
            coef=scaled.gamma / (1.0 + i_bar) / scaling.scale, ell_floor=moving is None,
        )

    # u / u_bar: u_bar = 1 + gamma sum_j a_bar_j^2 / d_bar_jk is u at the expansion point (1 +
    # SNR-like, up to ~1e3), so the cone sees u / u_bar ~ 1: the same feasible set, better
    # conditioned (Clarabel's equilibration scales a whole exp cone by one factor, so it cannot do
    # this per entry); about 20% fewer interior-point iterations.
    u_bar = 1.0 + scaled.gamma * np.sum(a_bar[:, None, :] ** 2 / d_bar, axis=0)  # [k, M]
    inv = (1.0 / u_bar)[None, :, :]  # [1, k, M]
    rates = RateCones(
        u_bar=u_bar, log_u_bar=np.log(u_bar), u0=(1.0 + np.sum(2.0 * c2 * gx - c2 * d_bar, axis=0)) / u_bar,
        ca=c1 * inv, cw=c2 * inv, cx=tuple(2.0 * c2 * g[c] * inv for c in range(3)),
    )
    form = None
    if objective is not None:
        form = objective_form(objective, w, -np.log1p(i_bar) + i_bar / (1.0 + i_bar),
                              None if interference is None else interference.coef)
    return RateStep(
        block=block, settings=settings, scaled=scaled, x_bar=x_bar, a_bar=a_bar, weights=w, layout=layout, fix_a=fix_a,
        fix_trajectory=fix_trajectory, silent=scaling.silent, moving_uavs=moving,
        linearised_others=bool(linearised_others), separation=separation, interference=interference,
        rates=rates, norm=1.0 / (K * float(np.sum(w))),
        const=float(np.sum(w[None, :] * (-np.log1p(i_bar) + i_bar / (1.0 + i_bar)))), scaling=scaling,
        objective=form, build_time_s=time.perf_counter() - t0,
    )


def regroup(desc: RateStep, moving_uavs: np.ndarray, *, separation_rows: np.ndarray | None = None,
            linearised_others: bool = False) -> RateStep:
    """``desc``, a group step's description, for the group ``moving_uavs`` [K] bool at the same
    expansion point: what :func:`describe_rate_step` returns for it (the parallel mode describes
    a worker's groups this way), without recomputing the terms of every UAV and BS, which do not
    depend on the group; only the separation rows do."""
    if desc.moving_uavs is None:
        raise ValueError("regroup: desc must describe a group step (moving_uavs with at least one UAV held)")
    K = desc.scaled.K
    _check_point("moving_uavs", moving_uavs, (K,))
    moving = np.asarray(moving_uavs, dtype=bool)
    if not moving.any() or moving.all():
        raise ValueError("moving_uavs: a group step moves at least one UAV and holds at least one")
    t0 = time.perf_counter()
    sep = None if desc.separation is None else _separation(desc.scaled, desc.block, desc.x_bar, moving, separation_rows)
    return dataclasses.replace(desc, moving_uavs=moving, separation=sep, linearised_others=bool(linearised_others), cache={},
                               build_time_s=time.perf_counter() - t0)


def describe_fpp_step(block: Block, q_bar: np.ndarray, settings: Settings,
                      separation_rows: np.ndarray | None = None) -> FppStep:
    """The FPP-SCA step (seed eq. 22) on ``block``, linearised at q_bar.

    Parameters
    ----------
    block : Block
        The free slots, their anchors and separation pairs.
    q_bar : np.ndarray
        [3, K, M] expansion positions in metres.
    settings : Settings
        Length scale, margin, solver tolerances and backend.
    separation_rows : np.ndarray or None
        [P, M] bool over the block's pairs and slots: only these rows, each with its slack, are
        built (None: all); a relaxation, see :func:`tpc.conic.step_solver.solve_working_set`.

    Returns
    -------
    FppStep
    """
    t0 = time.perf_counter()
    K, M = block.scenario.K, block.M
    _check_point("q_bar", q_bar, (3, K, M))
    scaled = Scaled.from_block(block, settings)
    x_bar = q_bar / scaled.L
    separation = _separation(scaled, block, x_bar, rows=separation_rows)
    KM = K * M
    idx = np.arange(KM).reshape(K, M)
    P = separation.j.size
    n_slack = P * M if separation.rows is None else int(separation.rows.sum())
    slack = np.arange(n_slack) + 3 * KM  # [P, M], or [n] for the rows of a working set in (pair, slot) order
    layout = Layout(n_var=3 * KM + n_slack, x=tuple(idx + c * KM for c in range(3)),
                    slack=slack.reshape(P, M) if separation.rows is None else slack)
    return FppStep(block=block, settings=settings, scaled=scaled, x_bar=x_bar, layout=layout, separation=separation,
                   build_time_s=time.perf_counter() - t0)


#: Either description: what a solver interface is given (:mod:`tpc.conic.attempt`: what it answers).
Description = RateStep | FppStep
