"""One log's contribution to a batch identification, and how contributions merge.

A batch method's estimator keeps only an accumulation of its rows (the R factor of
``[A | y]`` per row group, or the normal equations: ``g (p+1)^2`` numbers whatever the log's
length), and accumulations merge exactly (:meth:`~ident.estimation.accumulate.Accumulation.merge`).
So a batch identification is a map-reduce: :func:`summarize_log` maps a log to a
:class:`LogSummary`, :func:`merge_summaries` combines two, :func:`pairwise_tree` fixes the
order of the merges, and the solve reads the merged accumulation
(:func:`~ident.identification.batch.solve_summary`). :func:`~ident.identification.identify`
runs it in one process, :func:`~ident.identification.distributed.identify_on_cluster` on the
workers of a Dask cluster: the same functions in the same order, so the same estimate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, TypeVar

import numpy as np

from ident.errors import InputError
from ident.estimation.accumulate import Accumulation
from ident.identification.plan import Plan
from ident.identification.rows import check_log, iter_rows
from ident.identification.segments import SegmentCounts
from ident.robot import Robot

T = TypeVar("T")


class LogSummary(NamedTuple):
    """What one or more logs contribute to a batch fit: never the rows.

    Attributes
    ----------
    acc : Accumulation or None
        The estimator's :attr:`accumulation_` of the rows, blocks of shape
        ``(g, c + 1, c + 1)`` (None when no log gave a usable row).
    n_rows : int
        Rows accumulated (samples after the start-up trim).
    n_samples : int
        Samples of the logs.
    durations, dts : tuple of float
        Duration (s) and median sample spacing (s) of every log, in the logs' order.
    segments : SegmentCounts or None
        What became of the samples: segments, resampled, trimmed, too short
        (:class:`~ident.identification.segments.SegmentCounts`).
    """

    acc: Accumulation | None
    n_rows: int
    n_samples: int
    durations: tuple[float, ...]
    dts: tuple[float, ...]
    segments: SegmentCounts | None = None

    @property
    def n_logs(self) -> int:
        return len(self.dts)


def summarize_log(
    robot: Robot, plan: Plan, log: Any, progress: Callable[[int], None] | None = None
) -> LogSummary:
    """The rows of ``log`` accumulated by an estimator of ``plan``.

    Parameters
    ----------
    robot : Robot
    plan : Plan
        A batch method's plan.
    log : Log
    progress : callable, optional
        ``progress(samples_done)`` (of this log) after every chunk.
    """
    log = check_log(robot, log, plan.spec)
    dt = log.dt  # a median over the log: once
    estimator = plan.method.build(plan.problem, plan.options, dt)
    n_rows, counts = 0, SegmentCounts()
    for rows in iter_rows(robot, log, plan.spec, plan.problem.reduce, counts):
        estimator.partial_fit(np.ascontiguousarray(rows.a), rows.y)
        n_rows += rows.a.shape[0]
        if progress is not None:
            progress(min(round((rows.t[-1] - log.t[0]) / dt) + 1, log.n_samples))
    acc = estimator.accumulation_ if n_rows else None
    return LogSummary(acc, n_rows, log.n_samples, (float(log.duration),), (float(dt),), counts)


def merge_summaries(first: LogSummary, second: LogSummary) -> LogSummary:
    """The summary of both (``first``'s logs, then ``second``'s)."""
    if first.acc is None:
        acc = second.acc
    elif second.acc is None:
        acc = first.acc
    else:
        acc = first.acc.merge(second.acc)
    return LogSummary(
        acc,
        first.n_rows + second.n_rows,
        first.n_samples + second.n_samples,
        first.durations + second.durations,
        first.dts + second.dts,
        _merged_counts(first.segments, second.segments),
    )


def _merged_counts(first: SegmentCounts | None, second: SegmentCounts | None):
    if first is None or second is None:
        return first if second is None else second
    return first.merged(second)


def pairwise_tree(items: Sequence[T], merge: Callable[[T, T], T]) -> T:
    """Merge ``items`` as a balanced binary tree with a fixed pairing.

    Level by level, neighbours are merged in order (``0+1, 2+3, ...``; an odd last one moves
    up as it is), so the tree has ``ceil(log2(n))`` levels and ``n - 1`` merges, and the result
    depends on the items only, not on when they become available: a cluster's tree of merge
    tasks and one process's loop give the same bits.
    """
    level = list(items)
    if not level:
        raise InputError("nothing to merge")
    while len(level) > 1:
        merged = [merge(level[i], level[i + 1]) for i in range(0, len(level) - 1, 2)]
        if len(level) % 2:
            merged.append(level[-1])
        level = merged
    return level[0]
