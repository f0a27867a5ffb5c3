"""Honest uncertainty when the residuals are correlated in time: the block jackknife.

The textbook covariance of least squares, ``sigma^2 (A^T W A)^-1`` (with the row filter's
noise inflation), holds for residuals that are white after the filter. On real robots they are
not: unmodelled dynamics, the drives' own filtering and the friction's memory leave residuals
correlated over tenths of seconds, and the textbook std is then too small (by 1.3 to 1.9 times
on the real Panda log, docs/realdata.md). :func:`block_jackknife` refits with each of
:data:`BLOCKS` contiguous time blocks of every log left out (from the blocks' accumulations,
:mod:`~ident.identification.blocks`, one pass over the logs): the spread of those fits counts
the correlation inside a block. :func:`with_uncertainty` tests the data (the jackknife's
variances against the textbook ones) and reports the jackknife's when the residuals are
correlated, the textbook's otherwise, and says which in ``diagnostics["uncertainty"]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.identification.blocks import BlockRows, block_rows, fit_grams, subset_grams
from ident.identification.problem import Problem
from ident.identification.rowspec import RowSpec
from ident.identification.summary import pairwise_tree
from ident.robot import Robot

Array = NDArray[np.float64]

BLOCKS = 40
"""Contiguous time blocks of equal length per log that the jackknife leaves out one at a time
(measured on the real Panda log: 10 blocks overstate its std 1.5 to 2 times, 40 are within
0.95-1.3 of the spread over disjoint parts; and on simulated correlated noise, 0.95)."""
CORRELATED_RATIO = 1.3993
"""The residuals are taken as correlated when the jackknife's variances exceed the textbook
ones by more than this (median over the parameters): the 95 % quantile of
``chi2(BLOCKS - 1) / (BLOCKS - 1)``, the spread of that ratio for independent residuals."""


def applies(plan: Any) -> bool:
    """Whether the jackknife may stand for the uncertainty of ``plan``'s fit (a
    :class:`~ident.identification.plan.Plan`): an unconstrained batch least-squares fit
    (``ols``, ``wls``), what the block refits redo."""
    return plan.method.name in ("ols", "wls")


def jackknife_rows(robot: Robot, log: Any, problem: Problem, spec: RowSpec) -> BlockRows:
    """One log's rows of ``spec`` accumulated per :data:`BLOCKS` (``robot``: the log's)."""
    return block_rows(robot, log, problem, spec, BLOCKS)


def block_jackknife(
    logs: Sequence[Any], robots: Sequence[Robot], problem: Problem, spec: RowSpec, *,
    weighted: bool,
) -> Array | None:  # fmt: skip
    """The block-jackknife covariance of the fit of ``problem`` on ``logs`` (one pass).

    ``logs`` in the robot's order (:func:`~ident.identification.rows.check_log`), ``robots``
    the robot of each; ``weighted``: as ``wls`` fits. Shape (c, c) in the estimate's columns
    (known base parameters: zero rows and columns); None with fewer than two blocks of rows.
    """
    parts = [jackknife_rows(r, log, problem, spec) for log, r in zip(logs, robots, strict=True)]
    return covariance(pairwise_tree(parts, BlockRows.merged), problem, weighted=weighted)


def covariance(rows: BlockRows, problem: Problem, *, weighted: bool) -> Array | None:
    """The block-jackknife covariance from the blocks' accumulations ``rows``.

    The fit is repeated with each block left out; ``(B - 1) / B`` times the sum of the
    squared deviations of those fits from their mean estimates the covariance of the fit of
    all blocks (Efron and Stein; a block long against the residuals' correlation time keeps
    that correlation inside it).
    """
    used = [k for k in range(rows.n_blocks) if rows.n[k].any()]
    if len(used) < 2:
        return None
    columns = np.arange(problem.n_columns)
    _, train = subset_grams(rows.grams(), columns, problem.known_base)
    total, n = train.sum(axis=0), rows.n.sum(axis=0)
    fits = fit_grams(total[None] - train[used], n[None] - rows.n[used], weighted)  # (B, s)
    deviation = fits - fits.mean(axis=0)
    free = [c for c in columns if c not in problem.known_base]
    out = np.zeros((problem.n_columns, problem.n_columns))
    out[np.ix_(free, free)] = (len(used) - 1) / len(used) * deviation.T @ deviation
    return out


def with_uncertainty(estimate: Any, jackknife: Array | None) -> Any:
    """The :class:`~ident.estimation.estimate.Estimate` with the std the data support.

    When the jackknife's variances exceed the textbook ones by more than
    :data:`CORRELATED_RATIO` (median over the parameters) the residuals are correlated in
    time, and the estimate's covariance and std become the jackknife's; otherwise they stay.
    ``diagnostics["uncertainty"]`` records which, the ratio and the threshold. Unchanged
    without a jackknife.
    """
    textbook = estimate.covariance
    if jackknife is None or textbook is None or np.shape(textbook) != jackknife.shape:
        return estimate
    book, block = np.diag(textbook), np.diag(jackknife)
    usable = book > 0
    ratio = float(np.median(block[usable] / book[usable])) if usable.any() else float("nan")
    correlated = bool(ratio > CORRELATED_RATIO)
    record = {
        "method": "block jackknife" if correlated else "textbook",
        "blocks": BLOCKS,
        "variance_ratio_median": ratio,
        "threshold": CORRELATED_RATIO,
        "residuals_correlated": correlated,
    }
    diagnostics = {**estimate.diagnostics, "uncertainty": record}
    if not correlated:
        return replace(estimate, diagnostics=diagnostics)
    std = np.sqrt(np.maximum(block, 0.0))
    return replace(estimate, covariance=jackknife, std=std, diagnostics=diagnostics)
