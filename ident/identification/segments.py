"""The stretches of a log that the row filters run on: gaps split, stamps made uniform.

Filters and derivatives must not run across a gap, and the filtered forms take one step per
segment. :func:`log_segments` yields the segments of a log for a
:class:`~ident.identification.rowspec.RowSpec`:

- **Gaps.** By default the log's own segments (the readers split at steps longer than
  :data:`~ident.identification.words.DEFAULT_MAX_GAP_STEPS` median periods of a stream), each
  split again at the steps longer than that many median steps of the log (a log made in
  memory comes as one segment). With ``spec.max_gap`` given, the stamps alone decide: a
  segment is a longest run of steps of at most ``max_gap`` seconds, whatever the log's own
  segments (so a reader's split at a shorter step is joined again; the resampling then fills
  the step). Each segment is filtered on its own: the filter state starts afresh and the
  start-up transient is trimmed at its start, and the rows of all segments are stacked.
- **Resampling** (``spec.resample``). ``"none"``: the stamps as they are; the filtered forms
  then need them uniform inside a segment (:func:`segment_dt` says so otherwise).
  ``"median"``: a segment whose steps vary is put on a uniform grid at the log's median step,
  from its first stamp to its last, by linear interpolation of every channel, after dropping
  the *stale* rows (every channel equal to the previous row's: a logger that read the same
  sample twice, stamped late; the last row is kept). A segment already uniform to the filters'
  tolerance is kept as it is, so resampling a uniformly sampled log changes nothing.

Real loggers stamp samples when they read them: the Franka Panda log of Gaz et al. (2019) has
steps from 0.7 to 8.8 ms around a 1 kHz robot clock, and 6 % of its rows repeat the previous
one. Taking those stamps as true steps feeds their jitter into ``d/dt``; the median grid does
not (see ``docs/realdata.md``).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.identification.rowspec import RowSpec
from ident.identification.words import DEFAULT_MAX_GAP_STEPS, RESAMPLE_MEDIAN

Array = NDArray[np.float64]
UNIFORM_RTOL = 1e-3
"""Steps within this fraction of the median step (or 1 ns) count as uniform."""
_CHANNELS = ("q", "dq", "wrench", "ddq", "tau")


class Segment(NamedTuple):
    """The samples of one segment (views of the log's arrays unless resampled).

    Attributes
    ----------
    t : ndarray, shape (m,)
        Stamps, s.
    q, dq : ndarray, shape (m, n)
    wrench : ndarray, shape (m, k), or None
    ddq, tau : ndarray, shape (m, n), or None
    """

    t: Array
    q: Array
    dq: Array
    wrench: Array | None
    ddq: Array | None
    tau: Array | None

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])


def segment_bounds(log: Any, spec: RowSpec) -> list[tuple[int, int]]:
    """Half-open index ranges of the segments of ``log`` under ``spec.max_gap`` (see the module)."""
    if spec.max_gap is None:
        return split_at_gaps(log.t, log.segments, DEFAULT_MAX_GAP_STEPS * log.dt)
    return split_at_gaps(log.t, ((0, log.n_samples),), spec.max_gap)


def split_at_gaps(
    t: Array, segments: tuple[tuple[int, int], ...], limit: float
) -> list[tuple[int, int]]:
    """``segments`` (half-open index ranges of ``t``) split before every step over ``limit`` s."""
    out = []
    for a, b in segments:
        cuts = a + 1 + np.flatnonzero(np.diff(t[a:b]) > limit)
        edges = [a, *cuts.tolist(), b]
        out.extend(itertools.pairwise(edges))
    return out


def is_uniform(t: Array, dt: float) -> bool:
    """Whether the steps of ``t`` are all ``dt`` to :data:`UNIFORM_RTOL` (or 1 ns)."""
    return bool(np.allclose(np.diff(t), dt, rtol=UNIFORM_RTOL, atol=1e-9))


def segment_dt(seg: Segment, spec: RowSpec) -> float | None:
    """The step of a segment, s (its median step; None for one static sample).

    Raises
    ------
    LogError
        For the filtered forms, when the steps are not uniform (with the way out).
    """
    if seg.n_samples < 2:
        return None
    steps = np.diff(seg.t)
    dt = float(np.median(steps))
    if spec.filtered and not is_uniform(seg.t, dt):
        worst = float(np.max(np.abs(steps - dt)))
        raise LogError(
            f"filtering needs uniformly spaced samples: spacing {dt:.6g} s varies by up to "
            f"{worst:.3g} s inside a segment; use --resample {RESAMPLE_MEDIAN} (linear "
            "interpolation onto a uniform grid at the median step), or resample the log first"
        )
    return dt


def fresh_rows(seg: Segment) -> NDArray[np.bool_]:
    """True for the rows kept by the resampling: all but the stale ones (see the module)."""
    same = np.ones(seg.n_samples - 1, dtype=bool)
    for name in _CHANNELS:
        x = getattr(seg, name)
        if x is not None and x.shape[1]:
            same &= np.all(x[1:] == x[:-1], axis=1)
    keep = np.ones(seg.n_samples, dtype=bool)
    keep[1:] = ~same
    keep[-1] = True
    return keep


def resample_segment(seg: Segment, dt: float) -> Segment:
    """``seg`` on the grid ``t[0] + k dt`` up to its last stamp, stale rows dropped first."""
    keep = fresh_rows(seg)
    t = seg.t[keep]
    n = int(np.floor((seg.t[-1] - seg.t[0]) / dt * (1.0 + 1e-12))) + 1
    grid = seg.t[0] + dt * np.arange(n)

    def interp(x: Array | None) -> Array | None:
        if x is None:
            return None
        x = x[keep]
        out = np.empty((n, x.shape[1]))
        for j in range(x.shape[1]):
            out[:, j] = np.interp(grid, t, x[:, j])
        return out

    return Segment(grid, *(interp(getattr(seg, name)) for name in _CHANNELS))


def log_segments(log: Any, spec: RowSpec) -> Iterator[Segment]:
    """The segments of ``log`` that ``spec`` filters, each of at least two samples (for the
    gravity model's static rows, the log's own segments, of one sample or more).

    Parameters
    ----------
    log : Log
        In the robot's order (:func:`~ident.identification.rows.check_log`).
    spec : RowSpec
        Its ``max_gap`` splits and its ``resample`` makes the stamps uniform.
    """
    if spec.static:  # static rows stand alone: no filter to restart, nothing to resample
        for a, b in log.segments:
            if b > a:
                sl = slice(a, b)
                yield Segment(log.t[sl], *(_view(getattr(log, name), sl) for name in _CHANNELS))
        return
    dt = log.dt
    if not np.isfinite(dt):
        return
    for a, b in segment_bounds(log, spec):
        if b - a < 2:
            continue
        sl = slice(a, b)
        seg = Segment(log.t[sl], *(_view(getattr(log, name), sl) for name in _CHANNELS))
        if spec.resample == RESAMPLE_MEDIAN and not is_uniform(seg.t, dt):
            seg = resample_segment(seg, dt)
            if seg.n_samples < 2:
                continue
        yield seg


def _view(x: Array | None, sl: slice) -> Array | None:
    return None if x is None else x[sl]
