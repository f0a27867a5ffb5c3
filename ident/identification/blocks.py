"""Rows accumulated per contiguous time block, and least-squares fits on subsets of them.

What the cross-validation (:mod:`~ident.identification.selection`) and the block jackknife
(:mod:`~ident.identification.uncertainty`) share: a log's rows cut into blocks of equal time
(:func:`block_rows`, :class:`BlockRows`, a Gram accumulation per block), and fits of any subset
of the accumulated columns, with any blocks left out, from their Gram matrices without a
further pass over the data (:func:`subset_grams`, :func:`fit_grams`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.estimation.accumulate import Accumulation, accumulate, empty
from ident.identification.jointside import JointSide, ManySides
from ident.identification.problem import Problem
from ident.identification.rows import iter_rows
from ident.identification.rowspec import RowSpec
from ident.robot import Robot

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BlockRows:
    """Rows accumulated per time block.

    Attributes
    ----------
    acc : tuple of Accumulation
        One per block, the Gram accumulation (``kind="normal"``) of its rows per group: the
        fits here solve column-scaled Gram systems anyway, and a Gram update is a BLAS
        ``syrk``, several times cheaper than a QR update.
    n, total, squares : ndarray, shape (B, g)
        Rows, sum and sum of squares of the target, per block and group.
    """

    acc: tuple[Accumulation, ...]
    n: Array
    total: Array
    squares: Array

    @property
    def n_blocks(self) -> int:
        return len(self.acc)

    def merged(self, other: BlockRows) -> BlockRows:
        """The blocks of both (block ``b`` of one log with block ``b`` of the other)."""
        acc = tuple(a.merge(b) for a, b in zip(self.acc, other.acc, strict=True))
        return BlockRows(acc, self.n + other.n, self.total + other.total,
                         self.squares + other.squares)  # fmt: skip

    def grams(self) -> Array:
        """Each block's Gram matrix of ``[A | y]`` per group, shape (B, g, p+1, p+1)."""
        return np.stack([a.blocks for a in self.acc])


def block_rows(
    robot: Robot,
    log: Any,
    problem: Problem,
    spec: RowSpec,
    n_blocks: int,
    side: JointSide | ManySides | None = None,
) -> BlockRows:
    """The rows of ``spec`` (joint side ``side``, default the spec's) accumulated per block.

    The log is cut into ``n_blocks`` blocks of equal time; a row belongs to the block of its
    time stamp. ``robot`` is the log's (its gravity).
    """
    side = spec.joint_side if side is None else side
    n_groups = len(spec.group_names(problem.robot))
    n_side = 0 if side.empty else len(side.layout(problem.robot))
    width = problem.base.n_base + problem.n_bias + n_side
    acc = [empty(width, n_groups, kind="normal") for _ in range(n_blocks)]
    n, total, squares = (np.zeros((n_blocks, n_groups)) for _ in range(3))
    t0, span = float(log.t[0]), float(log.t[-1] - log.t[0])
    for rows in iter_rows(robot, log, spec, problem.reduce, side=side):
        at = (n_blocks * (rows.t - t0) / max(span, 1e-300)).astype(np.intp)
        block = np.clip(at, 0, n_blocks - 1)
        for b in np.unique(block):
            mask = block == b
            a, y = rows.a[mask], rows.y[mask]
            acc[b] = accumulate(acc[b], a, y)
            n[b] += a.shape[0]
            total[b] += y.sum(axis=0)
            squares[b] += (y**2).sum(axis=0)
    return BlockRows(tuple(acc), n, total, squares)


def subset_grams(grams: Array, columns: Array, known_base: dict[int, float]) -> tuple[Array, Array]:
    """The blocks' Gram matrices of ``[A_free | y - A_known v]`` for ``columns``.

    ``grams`` (B, g, p+1, p+1) of :meth:`BlockRows.grams`; ``columns`` the indices kept, of
    which those in ``known_base`` (value ``v``) move to the target. Returns the map
    ``T`` (p+1, s+1) with ``[A | y] T = [A_free | y - A_known v]`` and the Gram matrices
    (B, g, s+1, s+1).
    """
    free = np.array([c for c in columns if c not in known_base], dtype=np.intp)
    p = grams.shape[-1] - 1
    transform = np.zeros((p + 1, free.size + 1))
    transform[free, np.arange(free.size)] = 1.0
    transform[p, -1] = 1.0
    for c in columns:
        if c in known_base:
            transform[c, -1] = -known_base[c]
    if len(free) == len(columns):  # a selection of columns: a slice of the Gram matrices
        keep = np.append(free, p)
        return transform, grams[:, :, keep[:, None], keep[None, :]]
    return transform, np.einsum("ia,kgij,jb->kgab", transform, grams, transform)


def fit_grams(gram: Array, rows: Array, weighted: bool) -> Array:
    """The fits of per-group Gram matrices ``gram`` (..., g, s+1, s+1) of ``rows`` (..., g)
    rows, shape (..., s): ordinary least squares, or the two-step weighted one (each group by
    its residual variance at the first step), as ``ols`` and ``wls`` fit. Leading axes are a
    batch of independent fits (the folds, the jackknife's blocks)."""
    x = solve_gram(gram.sum(axis=-3))
    if not weighted:
        return x
    v = np.concatenate([x, -np.ones((*x.shape[:-1], 1))], axis=-1)
    rss = np.maximum(np.einsum("...i,...gij,...j->...g", v, gram, v), 0.0)
    variance = rss / np.maximum(rows, 1.0)
    floor = variance.max(axis=-1, keepdims=True) * 1e-12 + 1e-300
    weights = 1.0 / np.maximum(variance, floor)
    return solve_gram(np.einsum("...g,...gij->...ij", weights, gram))


def solve_gram(gram: Array) -> Array:
    """The least-squares solutions from augmented Gram matrices ``[A | y]^T [A | y]``
    (..., s+1, s+1), shape (..., s): columns scaled to unit norm, then Cholesky (a least-norm
    solve where that fails)."""
    a, b = gram[..., :-1, :-1], gram[..., :-1, -1]
    scale = np.sqrt(np.maximum(np.diagonal(a, axis1=-2, axis2=-1), 1e-300))
    scaled = a / (scale[..., :, None] * scale[..., None, :])
    rhs = (b / scale)[..., None]
    try:
        lower = np.linalg.cholesky(scaled)
        x = np.linalg.solve(np.swapaxes(lower, -1, -2), np.linalg.solve(lower, rhs))[..., 0]
    except np.linalg.LinAlgError:  # one singular fit of the batch: each on its own
        flat_a, flat_b = scaled.reshape(-1, *scaled.shape[-2:]), rhs.reshape(-1, rhs.shape[-2])
        x = np.stack([_one(m, r) for m, r in zip(flat_a, flat_b, strict=True)])
        x = x.reshape(rhs.shape[:-1])
    return x / scale


def _one(scaled: Array, rhs: Array) -> Array:
    try:
        lower = np.linalg.cholesky(scaled)
        return np.linalg.solve(lower.T, np.linalg.solve(lower, rhs))
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(scaled, rhs, rcond=1e-12)[0]
