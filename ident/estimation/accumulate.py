"""Constant-memory accumulation of least-squares data over chunks.

A linear model ``y = A x + e`` over millions of rows never needs the rows at once: it is enough
to keep, for every row group (a measured wrench axis, a joint torque), the upper-triangular
factor ``R_g`` of the augmented block ``[A_g | y_g]`` (size ``(p+1, p+1)``). It is updated by a
QR factorization of ``[R_g; [A_chunk | y_chunk]]`` (LAPACK ``dgeqrf`` through
:func:`numpy.linalg.qr`), which is numerically as good as a QR of all rows at once. The fast
alternative keeps the Gram matrix ``[A_g | y_g]^T [A_g | y_g]`` (normal equations); it squares
the condition number, so use it only on well-conditioned problems.

From either summary one gets, for any per-group weights ``w_g``, a square factor with

    sum_g w_g ||A_g x - y_g||^2 = ||R x - z||^2 + rss

for every ``x`` (:meth:`Accumulation.factor`), and each group's residual sum of squares at any
``x`` (:meth:`Accumulation.group_rss`). Memory is ``g (p+1)^2`` floats whatever the number of
rows.

The state is a frozen value: :func:`accumulate` takes one and returns the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.blas import one_blas_thread
from ident.errors import InputError

KINDS: tuple[str, ...] = ("qr", "normal")


@dataclass(frozen=True, eq=False)
class Accumulation:
    """Summary of the rows seen so far, per row group.

    Attributes
    ----------
    kind : {"qr", "normal"}
        ``"qr"``: ``blocks[g]`` is the upper-triangular factor of ``[A_g | y_g]``;
        ``"normal"``: ``blocks[g]`` is the Gram matrix ``[A_g | y_g]^T [A_g | y_g]``.
    blocks : ndarray, shape (g, p + 1, p + 1)
    n_rows : ndarray of int, shape (g,)
        Rows accumulated in each group.
    """

    kind: str
    blocks: NDArray[np.float64]
    n_rows: NDArray[np.int64]

    @property
    def n_params(self) -> int:
        """Number of columns p of ``A``."""
        return self.blocks.shape[1] - 1

    def __sizeof__(self) -> int:
        # with the arrays (what a cluster's memory accounting, e.g. dask's sizeof, should see)
        return object.__sizeof__(self) + self.blocks.nbytes + self.n_rows.nbytes

    @property
    def n_groups(self) -> int:
        return self.blocks.shape[0]

    @property
    def n_total(self) -> int:
        """Total number of rows over all groups."""
        return int(self.n_rows.sum())

    def gram(self, weights: ArrayLike | None = None) -> NDArray[np.float64]:
        """The weighted Gram matrix of ``[A | y]``, shape (p + 1, p + 1)."""
        w = _weights(weights, self.n_groups)
        if self.kind == "normal":
            return np.einsum("g,gij->ij", w, self.blocks)
        return np.einsum("g,gki,gkj->ij", w, self.blocks, self.blocks)

    def factor(
        self, weights: ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """A square root of the weighted problem: ``(R, z, rss)``.

        ``sum_g w_g ||A_g x - y_g||^2 = ||R x - z||^2 + rss`` for every x.

        Parameters
        ----------
        weights : array_like, shape (g,), optional
            Non-negative weight of each group (default 1).

        Returns
        -------
        R : ndarray, shape (p, p)
            Upper triangular for ``kind="qr"``; for ``kind="normal"`` a square root of the Gram
            matrix from its eigendecomposition (not triangular, same ``R^T R``).
        z : ndarray, shape (p,)
        rss : float
            The residual sum of squares of the weighted least-squares solution.
        """
        w = _weights(weights, self.n_groups)
        p = self.n_params
        if self.kind == "qr":
            stacked = (np.sqrt(w)[:, None, None] * self.blocks).reshape(-1, p + 1)
            r_aug = _qr_r(stacked, p + 1)
            return r_aug[:p, :p].copy(), r_aug[:p, p].copy(), float(r_aug[p, p] ** 2)
        gram = self.gram(w)
        g_aa, g_ay, g_yy = gram[:p, :p], gram[:p, p], gram[p, p]
        evals, evecs = np.linalg.eigh(g_aa)
        evals = np.clip(evals, 0.0, None)
        sqrt_e = np.sqrt(evals)
        r = sqrt_e[:, None] * evecs.T
        proj = evecs.T @ g_ay
        keep = evals > evals.max(initial=0.0) * 1e-15 * p if evals.size else evals > 0
        z = np.zeros(p)
        z[keep] = proj[keep] / sqrt_e[keep]
        rss = float(max(g_yy - z @ z, 0.0))
        return r, z, rss

    def group_rss(self, x: ArrayLike) -> NDArray[np.float64]:
        """Residual sum of squares ``||A_g x - y_g||^2`` of every group, shape (g,)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_params,):
            raise InputError(f"x must have shape ({self.n_params},), got {x.shape!r}")
        v = np.append(x, -1.0)
        if self.kind == "qr":
            return np.sum(np.einsum("gij,j->gi", self.blocks, v) ** 2, axis=1)
        return np.clip(np.einsum("i,gij,j->g", v, self.blocks, v), 0.0, None)

    def transform(self, T: ArrayLike) -> Accumulation:
        """The accumulation of ``[A | y] @ T`` for a ``(p + 1, q + 1)`` matrix ``T``.

        Column selections and combinations without a pass over the data, e.g. moving known
        columns to the right-hand side: ``[A_u | y - A_k v]``.
        """
        T = np.asarray(T, dtype=float)
        if T.ndim != 2 or T.shape[0] != self.n_params + 1 or T.shape[1] < 2:
            raise InputError(f"T must have shape ({self.n_params + 1}, q + 1), got {T.shape!r}")
        if self.kind == "normal":
            blocks = np.einsum("ia,gij,jb->gab", T, self.blocks, T)
        else:
            blocks = np.stack([_qr_r(b @ T, T.shape[1]) for b in self.blocks])
        return _frozen(self.kind, blocks, self.n_rows)

    def merge(self, other: Accumulation) -> Accumulation:
        """The summary of both sets of rows (e.g. two logs, or two workers)."""
        if other.kind != self.kind or other.blocks.shape != self.blocks.shape:
            raise InputError(
                f"cannot merge a {other.kind} accumulation of shape {other.blocks.shape} into a "
                f"{self.kind} accumulation of shape {self.blocks.shape}"
            )
        if self.kind == "normal":
            blocks = self.blocks + other.blocks
        else:
            p1 = self.n_params + 1
            blocks = np.stack(
                [
                    _qr_r(np.vstack([a, b]), p1)
                    for a, b in zip(self.blocks, other.blocks, strict=True)
                ]
            )
        return _frozen(self.kind, blocks, self.n_rows + other.n_rows)


def empty(n_params: int, n_groups: int = 1, *, kind: str = "qr") -> Accumulation:
    """An accumulation with no rows yet.

    Parameters
    ----------
    n_params : int
        Number of columns p of the regressor.
    n_groups : int
        Number of row groups (e.g. the measured axes).
    kind : {"qr", "normal"}
    """
    if kind not in KINDS:
        raise InputError(f"accumulation kind must be one of {KINDS}, got {kind!r}")
    if n_params < 1 or n_groups < 1:
        raise InputError(f"need n_params >= 1 and n_groups >= 1, got {n_params}, {n_groups}")
    blocks = np.zeros((n_groups, n_params + 1, n_params + 1))
    return _frozen(kind, blocks, np.zeros(n_groups, dtype=np.int64))


def accumulate(state: Accumulation, A: ArrayLike, y: ArrayLike) -> Accumulation:
    """Add a chunk of rows to ``state``; returns the new state.

    Parameters
    ----------
    state : Accumulation
    A : array_like, shape (N, g, p)
        Regressor rows, time-major: ``A[t, g]`` is the row of group g at sample t.
    y : array_like, shape (N, g)
        Measurements.

    Raises
    ------
    InputError
        On wrong shapes or non-finite values.
    """
    A, y = check_rows(A, y, state.n_groups, state.n_params)
    if A.shape[0] == 0:
        return state
    aug = np.concatenate([A, y[:, :, None]], axis=2)  # (N, g, p+1)
    p1 = state.n_params + 1
    # Tall-skinny factorizations gain nothing from BLAS threads, and on a busy machine
    # oversubscribed threads make them ~30x slower: one thread each.
    with one_blas_thread():
        if state.kind == "normal":
            blocks = state.blocks + np.stack(
                [aug[:, g, :].T @ aug[:, g, :] for g in range(state.n_groups)]
            )
        else:
            blocks = np.empty_like(state.blocks)
            for g in range(state.n_groups):
                stacked = np.vstack([state.blocks[g], aug[:, g, :]])
                blocks[g] = _qr_r(stacked, p1)
    return _frozen(state.kind, blocks, state.n_rows + A.shape[0])


def check_rows(
    A: ArrayLike, y: ArrayLike, n_groups: int | None = None, n_params: int | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate a chunk of rows: shapes ``(N, g, p)`` and ``(N, g)``, finite values.

    Two-dimensional input ``A (N, p)``, ``y (N,)`` is read as one group.
    """
    A = np.asarray(A, dtype=float)
    y = np.asarray(y, dtype=float)
    if A.ndim == 2 and y.ndim == 1:
        A, y = A[:, None, :], y[:, None]
    if A.ndim != 3 or y.ndim != 2 or A.shape[:2] != y.shape:
        raise InputError(
            f"rows must be A of shape (N, g, p) and y of shape (N, g), got {A.shape!r} and "
            f"{y.shape!r}"
        )
    if n_groups is not None and A.shape[1] != n_groups:
        raise InputError(f"expected {n_groups} row groups (axes), got {A.shape[1]}")
    if n_params is not None and A.shape[2] != n_params:
        raise InputError(f"expected {n_params} regressor columns, got {A.shape[2]}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(y))):
        bad = np.flatnonzero(~(np.isfinite(A).all(axis=(1, 2)) & np.isfinite(y).all(axis=1)))
        raise InputError(
            f"rows must be finite; {bad.size} samples have NaN or inf (first at index {bad[0]})"
        )
    return A, y


def _weights(weights: ArrayLike | None, n_groups: int) -> NDArray[np.float64]:
    if weights is None:
        return np.ones(n_groups)
    w = np.asarray(weights, dtype=float)
    if w.shape != (n_groups,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError(
            f"weights must be {n_groups} finite non-negative numbers, got {np.asarray(weights)!r}"
        )
    return w


def _qr_r(stacked: NDArray[np.float64], p1: int) -> NDArray[np.float64]:
    """The (p1, p1) upper-triangular R of a QR of ``stacked`` (padded when it has fewer rows)."""
    with one_blas_thread():  # see accumulate(): no thread fights
        r = np.linalg.qr(stacked, mode="r")  # numpy's LAPACK: no scipy.linalg to import
    out = np.zeros((p1, p1))
    rows = min(r.shape[0], p1)
    out[:rows] = np.triu(r[:rows])
    return out


def _frozen(kind: str, blocks: NDArray[np.float64], n_rows: NDArray[np.int64]) -> Accumulation:
    blocks = np.ascontiguousarray(blocks)
    blocks.setflags(write=False)
    n_rows = np.asarray(n_rows, dtype=np.int64)
    n_rows.setflags(write=False)
    return Accumulation(kind=kind, blocks=blocks, n_rows=n_rows)
