"""The standard form every solver interface reads, ``min c'x + x'Px/2  s.t.  A x + slk = b,
slk in K`` (:class:`ConeProgram`), the row families it is stacked from (:class:`Rows`,
:func:`assemble`) and its transforms (model §6c): :func:`restrict` holds columns at values (a group
step), :func:`eliminate` substitutes a column that sits at its only bound, :func:`linearise`
replaces exponential cones by their supporting half-spaces.

Cone order: zero | nonnegative | second-order | exponential; the cones are Clarabel's cone
objects, and SCS reads the same program through its ``dims`` (:mod:`tpc.conic.scs_direct`). The
descriptions of :mod:`tpc.conic.subproblem` are laid out in this form by
:mod:`tpc.conic.clarabel_direct`.
"""

from __future__ import annotations

import dataclasses

import clarabel
import numpy as np
import scipy.sparse as sp


@dataclasses.dataclass(frozen=True, eq=False)
class ConeProgram:
    """``min c'x + x'Px/2  s.t.  A x + slk = b,  slk in cones`` (Clarabel's standard form)."""

    P: sp.csc_matrix  # [n, n] (zero: every subproblem here is a cone LP)
    c: np.ndarray  # [n] cost vector
    A: sp.csc_matrix  # [m, n]
    b: np.ndarray  # [m]
    cones: list  # Clarabel cone objects, in row order
    dims: dict  # {"zero": rows, "nonneg": rows, "soc": [size of each cone], "exp": cones}
    build_time_s: float
    columns: np.ndarray | None = None  # a group step (restrict): the layout's columns the program keeps
    held: np.ndarray | None = None  # [layout n_var] the held columns' values (the others are overwritten)
    offset: float = 0.0  # cost of the held columns, c_held . held
    # eliminated columns (eliminate()): (layout columns [u], rows [u, n] over this program's
    # columns, b [u], alpha [u]); each one's value is (b - rows @ x) / alpha
    eliminated: tuple | None = None

    def full_x(self, x: np.ndarray) -> np.ndarray:
        """The layout's whole vector from a solution ``x`` of this program."""
        if self.columns is None:
            return x
        out = self.held.copy()
        out[self.columns] = x
        if self.eliminated is not None:
            cols, rows, b, alpha = self.eliminated
            out[cols] = (b - rows @ x) / alpha
        return out


class Rows:
    """Accumulates constraint rows of one cone family as COO triplets plus b."""

    def __init__(self):
        self.r: list[np.ndarray] = []
        self.c: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.n = 0

    def add(self, n_rows: int, b: np.ndarray, entries: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> int:
        """Append n_rows rows; entries are (local row, column, value) arrays. Returns first row."""
        first = self.n
        for lr, col, val in entries:
            lr, col, val = np.broadcast_arrays(np.asarray(lr), np.asarray(col), np.asarray(val, dtype=float))
            self.r.append(first + lr.ravel())
            self.c.append(col.ravel())
            self.v.append(val.ravel())
        self.b.append(np.broadcast_to(np.asarray(b, dtype=float), (n_rows,)).ravel())
        self.n += n_rows
        return first


def assemble(parts: list[tuple[str, Rows]], n_var: int):
    """Stack the row families in cone order; returns (A csc, b, cones, dims)."""
    r, c, v, b, cones = [], [], [], [], []
    dims = {"zero": 0, "nonneg": 0, "soc": [], "exp": 0}
    base = 0
    for kind, rows in parts:
        if rows.n == 0:
            continue
        r += [x + base for x in rows.r]
        c += rows.c
        v += rows.v
        b += rows.b
        if kind == "zero":
            cones.append(clarabel.ZeroConeT(rows.n))
            dims["zero"] += rows.n
        elif kind == "nonneg":
            cones.append(clarabel.NonnegativeConeT(rows.n))
            dims["nonneg"] += rows.n
        elif kind.startswith("soc"):
            dim = int(kind[3:])
            cones += [clarabel.SecondOrderConeT(dim)] * (rows.n // dim)
            dims["soc"] += [dim] * (rows.n // dim)
        elif kind == "exp":
            cones += [clarabel.ExponentialConeT()] * (rows.n // 3)
            dims["exp"] += rows.n // 3
        base += rows.n
    A = sp.csc_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=(base, n_var))
    return A, np.concatenate(b), cones, dims


def linearise(rows: Rows, lin: np.ndarray, z: np.ndarray, out: Rows) -> Rows:
    """Replace the cones ``lin`` [n_cones] bool of a family of exponential cones by their
    supporting half-spaces at the slack s_bar = b - A z, a point on each cone's boundary:
    h . s >= 0 with h = -grad(y e^(x/y) - z) at s_bar. The half-space contains the cone and
    touches it at s_bar, so its row is the first-order expansion of the cone's constraint there
    (for a rate cone (t - ln u_bar, 1, u / u_bar) at the expansion point, t <= ln u_bar +
    u / u_bar - 1: the tangent of ln). The half-space rows are appended to ``out`` (nonnegative);
    the remaining cones are returned as a new family, in their order."""
    dim = 3
    r, c, v = np.concatenate(rows.r), np.concatenate(rows.c), np.concatenate(rows.v)
    b = np.concatenate(rows.b)
    n_cones = rows.n // dim
    S = (b - np.bincount(r, weights=v * z[c], minlength=b.size)).reshape(n_cones, dim)[lin]
    ratio = S[:, 0] / S[:, 1]
    e = np.exp(ratio)
    h = -np.stack([e, e * (1.0 - ratio), -np.ones(len(S))], axis=1)
    h = h / np.abs(h).max(axis=1, keepdims=True)  # rows of order one (|h_2| = 1 before scaling)
    cone = r // dim
    sel = lin[cone]
    rank = np.cumsum(lin) - 1
    B = b.reshape(n_cones, dim)
    if lin.any():
        out.add(int(lin.sum()), (h * B[lin]).sum(axis=1),
                [(rank[cone[sel]], c[sel], h[rank[cone[sel]], r[sel] % dim] * v[sel])])
    kept = Rows()
    n_kept = int((~lin).sum())
    if n_kept:
        keep_rank = np.cumsum(~lin) - 1
        ks = ~sel
        kept.add(dim * n_kept, B[~lin].ravel(), [(dim * keep_rank[cone[ks]] + r[ks] % dim, c[ks], v[ks])])
    return kept


def _cones(dims: dict) -> list:
    """Clarabel's cone list for ``dims`` (zero | nonnegative | second-order cones | exponential)."""
    cones = ([clarabel.ZeroConeT(dims["zero"])] if dims["zero"] else []) + (
        [clarabel.NonnegativeConeT(dims["nonneg"])] if dims["nonneg"] else [])
    return cones + [clarabel.SecondOrderConeT(int(d)) for d in dims["soc"]] + [clarabel.ExponentialConeT()] * dims["exp"]


def restrict(prog: ConeProgram, held: np.ndarray, values: np.ndarray) -> ConeProgram:
    """``prog`` with the columns ``held`` [n] bool fixed at ``values`` [n]: their terms move into b,
    and every constraint row (nonnegative, zero) or whole cone (SOC, exponential) left without a
    variable is dropped (the held values satisfy it: they are a feasible point's). The result's
    optimal value plus ``offset`` is ``prog``'s over the same point; :meth:`ConeProgram.full_x`
    maps its solution back to ``prog``'s columns. Cone order as :func:`assemble` writes it."""
    A = prog.A.tocsc()
    keep_cols = np.flatnonzero(~held)
    A_free = A[:, keep_cols]
    A_free.eliminate_zeros()  # a row whose only entries are exact zeros is constant: dropped below
    b = prog.b - A[:, held] @ values[held]
    live = np.diff(A_free.tocsr().indptr) > 0  # [rows] a row with a variable left
    dims = prog.dims
    z, nn = dims["zero"], dims["nonneg"]
    sizes = np.array(list(dims["soc"]) + [3] * dims["exp"], dtype=np.intp)
    starts = z + nn + np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)
    cone_live = np.add.reduceat(live.astype(np.intp), starts) > 0 if sizes.size else np.zeros(0, bool)
    keep_rows = live.copy()
    keep_rows[z + nn:] = np.repeat(cone_live, sizes)
    new_dims = {"zero": int(keep_rows[:z].sum()), "nonneg": int(keep_rows[z:z + nn].sum()),
                "soc": [int(s) for s in np.array(dims["soc"], dtype=np.intp)[cone_live[:len(dims["soc"])]]],
                "exp": int(cone_live[len(dims["soc"]):].sum())}
    n = keep_cols.size
    return ConeProgram(sp.csc_matrix((n, n)), prog.c[keep_cols], sp.csc_matrix(A_free[keep_rows]), b[keep_rows],
                       _cones(new_dims), new_dims, prog.build_time_s, columns=keep_cols, held=np.where(held, values, 0.0),
                       offset=float(prog.c[held] @ values[held]))


def eliminate(prog: ConeProgram, cols: np.ndarray) -> ConeProgram:
    """``prog`` (restricted) without the layout columns ``cols``, each of which has one entry, in a
    nonnegative row: the row reads alpha u <= b_r - a_r . x and the cost c_u u pushes u to that
    bound (c_u / alpha <= 0; else the program would be unbounded and this raises), so u is
    replaced by its bound in the cost (c -= (c_u / alpha) a_r, offset += (c_u / alpha) b_r) and
    the row and column go. The optimal value and the other columns' optimum are unchanged;
    :meth:`ConeProgram.full_x` recovers u."""
    pos = np.searchsorted(prog.columns, cols)
    if not np.array_equal(prog.columns[np.minimum(pos, prog.columns.size - 1)], cols):
        raise ValueError("eliminate: a column to eliminate is not a column of the program")
    A = prog.A.tocsc()
    sub = A[:, pos]
    if not np.all(np.diff(sub.indptr) == 1):
        raise ValueError("eliminate: a column to eliminate has more than one entry")
    rows, alpha = sub.indices, sub.data
    z, nn = prog.dims["zero"], prog.dims["nonneg"]
    if rows.min(initial=z) < z or rows.max(initial=z) >= z + nn or np.unique(rows).size != rows.size:
        raise ValueError("eliminate: each column to eliminate needs a nonnegative row of its own")
    wgt = prog.c[pos] / alpha
    if np.any(wgt > 0.0):
        raise ValueError("eliminate: a column's cost pushes it away from its only bound (unbounded program)")
    Ar = A.tocsr()[rows]  # [u, n]
    c = prog.c - Ar.T @ wgt
    keep_cols = np.ones(A.shape[1], dtype=bool)
    keep_cols[pos] = False
    keep_rows = np.ones(A.shape[0], dtype=bool)
    keep_rows[rows] = False
    dims = dict(prog.dims, nonneg=nn - rows.size)
    return dataclasses.replace(
        prog, P=sp.csc_matrix((int(keep_cols.sum()),) * 2), c=c[keep_cols], A=sp.csc_matrix(A[keep_rows][:, keep_cols]),
        b=prog.b[keep_rows], cones=_cones(dims), dims=dims, columns=prog.columns[keep_cols],
        offset=prog.offset + float(wgt @ prog.b[rows]), eliminated=(cols, sp.csr_matrix(Ar[:, keep_cols]), prog.b[rows], alpha))
