"""The stretches of a log that the row filters run on: gaps split, stamps made uniform.

Filters and derivatives must not run across a gap, and the filtered forms take one step per
segment. :func:`log_segments` yields the segments of a log for a
:class:`~ident.identification.rowspec.RowSpec`:

- **Gaps.** By default the log's own segments (the readers split at steps longer than
  :data:`~ident.identification.words.DEFAULT_MAX_GAP_STEPS` median periods of a stream), each
  split again at the steps longer than that many median steps of the log (a log made in
  memory comes as one segment). With ``spec.max_gap`` given, or when the segments are
  resampled (:attr:`~ident.identification.rowspec.RowSpec.resamples`), the stamps alone decide:
  a segment is a longest run of steps of at most
  :meth:`~ident.identification.rowspec.RowSpec.gap_limit` seconds (``max_gap``; when
  resampling without it, up to a tenth of the filter's corner period, 20 ms at 5 Hz), whatever
  the log's own segments (so a reader's split at a shorter step is joined again and the
  resampling fills the step). Each segment is filtered on its own: the filter state starts
  afresh and the start-up transient is trimmed at its start, and the rows of all segments are
  stacked.
- **Resampling** (``spec.resample``). ``"none"``: the stamps as they are; the filtered forms
  then need them uniform inside a segment (:func:`segment_dt` says so otherwise).
  ``"median"``: a segment whose steps vary is put on a uniform grid at the log's median step,
  from its first stamp to its last, by linear interpolation of every channel, after dropping
  the *stale* rows (every channel equal to the previous row's: a logger that read the same
  sample twice, stamped late; the last row is kept). ``"auto"`` (the front ends' default):
  the same when the rows are filtered, the stamps as they are for ``accel``. A segment already
  uniform to the filters' tolerance is kept as it is, so resampling a uniformly sampled log
  changes nothing.
- **Short segments.** A segment that cannot give one row after the trim (at most
  ``trim / dt`` samples) is dropped before any of its rows is computed: the bounds, the
  durations and the longest steps of all segments are found at once (numpy, linear in the
  log), so a ``max_gap`` that cuts a log into single samples costs one pass over the stamps.
  :class:`SegmentCounts` tells what happened to the samples (read, resampled, trimmed, in
  short segments), and :func:`nothing_usable` is the error, naming the option responsible,
  when no segment is left.

Real loggers stamp samples when they read them: the Franka Panda log of Gaz et al. (2019) has
steps from 0.7 to 8.8 ms around a 1 kHz robot clock, and 6 % of its rows repeat the previous
one. Taking those stamps as true steps feeds their jitter into ``d/dt``; the median grid does
not (see ``docs/realdata.md``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError, NotExcitedError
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


@dataclass
class SegmentCounts:
    """What became of the samples of one or more logs on their way to the rows.

    ``n_read = n_short_samples + n_kept_read`` and the kept segments hold
    ``n_kept_read - n_resampled_read + n_resampled`` samples, of which ``n_trimmed`` are
    dropped at their starts; the rest are the rows (the gravity model: its static samples
    among them).

    Attributes
    ----------
    n_read : int
        Samples of the logs.
    n_segments : int
        Segments after the gap split (:func:`segment_bounds`).
    n_short_segments, n_short_samples : int
        Segments dropped because they cannot give a row after the trim (or have fewer than
        two samples, or none left after dropping stale rows), and their samples as read.
    n_resampled_segments : int
        Segments with irregular stamps put on a uniform grid.
    n_resampled_read, n_stale, n_resampled : int
        Their samples as read, the stale rows dropped first, their samples on the grid.
    n_trimmed : int
        Samples dropped at the starts of the kept segments.
    trim_s : float
        The trim at a segment start, s (the longest, over the logs).
    longest_s : float
        Duration of the longest segment, s.
    longest_log_s : float
        Duration of the longest log, s.
    """

    n_read: int = 0
    n_segments: int = 0
    n_short_segments: int = 0
    n_short_samples: int = 0
    n_resampled_segments: int = 0
    n_resampled_read: int = 0
    n_stale: int = 0
    n_resampled: int = 0
    n_trimmed: int = 0
    trim_s: float = 0.0
    longest_s: float = 0.0
    longest_log_s: float = 0.0

    @property
    def n_kept_segments(self) -> int:
        return self.n_segments - self.n_short_segments

    @property
    def n_kept(self) -> int:
        """Samples of the kept segments, after resampling (trimmed ones included)."""
        return self.n_read - self.n_short_samples - self.n_resampled_read + self.n_resampled

    def merged(self, other: SegmentCounts) -> SegmentCounts:
        """The counts of both (sums; the longest trim and segment)."""
        out = {f.name: getattr(self, f.name) + getattr(other, f.name) for f in fields(self)}
        for name in ("trim_s", "longest_s", "longest_log_s"):
            out[name] = max(getattr(self, name), getattr(other, name))
        return SegmentCounts(**out)

    def as_dict(self) -> dict[str, Any]:
        return {k: (float(v) if isinstance(v, float) else int(v)) for k, v in asdict(self).items()}


def segment_bounds(log: Any, spec: RowSpec) -> list[tuple[int, int]]:
    """Half-open index ranges of the segments of ``log`` under ``spec`` (see the module)."""
    starts, stops = _bounds(log, spec, log.dt)
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def _bounds(log: Any, spec: RowSpec, dt: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Starts and stops of the segments (one pass over the stamps, no loop over segments)."""
    n = log.n_samples
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    steps = np.diff(log.t)
    if spec.max_gap is None and not spec.resamples:
        cut = steps > DEFAULT_MAX_GAP_STEPS * dt
        own = np.array([a for a, _ in log.segments[1:]], dtype=np.int64)
        cut[own - 1] = True  # the log's own segments stay apart
    else:
        cut = steps > spec.gap_limit(dt)
    starts = np.concatenate([[0], np.flatnonzero(cut) + 1]).astype(np.int64)
    stops = np.concatenate([starts[1:], [n]]).astype(np.int64)
    return starts, stops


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
            f"{worst:.3g} s inside a segment, and --resample (resample) is "
            f"{spec.resample!r}; leave --resample at its default (auto) or use --resample "
            f"{RESAMPLE_MEDIAN} (linear interpolation onto a uniform grid at the median step), "
            "or resample the log first"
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


def _grid_size(duration: Array | float, dt: float) -> Array:
    """Samples of the grid ``t0 + k dt`` up to ``t0 + duration``."""
    return np.floor(np.asarray(duration) / dt * (1.0 + 1e-12)).astype(np.int64) + 1


def resample_segment(seg: Segment, dt: float) -> Segment:
    """``seg`` on the grid ``t[0] + k dt`` up to its last stamp, stale rows dropped first."""
    keep = fresh_rows(seg)
    t = seg.t[keep]
    n = int(_grid_size(seg.t[-1] - seg.t[0], dt))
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


def _short(log: Any, spec: RowSpec, dt: float, starts: NDArray, stops: NDArray) -> NDArray:
    """True for the segments that cannot give a row after the trim, found without their rows.

    A segment gives rows when it has more than ``trim_samples(h)`` samples at its step ``h``,
    and ``trim_samples(h) >= trim_time / h - 0.5``. Its step is at most its longest inner step
    (or, resampled or uniform at the log's step, ``dt (1 + rtol)``), and it has at most its
    samples (or ``duration / (dt (1 - rtol)) + 1`` on the grid): with those bounds a segment is
    short for sure. Segments near the limit are left to the exact count (:func:`log_segments`).
    """
    length = stops - starts
    short = length < 2
    trim = spec.trim_time()
    if trim <= 0 or not np.any(~short):
        return short
    t = log.t
    duration = t[stops - 1] - t[starts]
    if spec.resamples:
        step = dt * (1.0 + UNIFORM_RTOL) + 1e-9
        count = np.maximum(length, duration / (dt * (1.0 - UNIFORM_RTOL)) + 1.0)
    else:
        inner = np.diff(t)
        inner[stops[:-1] - 1] = 0.0  # the steps between segments are not theirs
        long = ~short
        step = np.zeros(length.size)
        step[long] = np.maximum.reduceat(inner, starts[long]) if inner.size else 0.0
        count = length.astype(float)
    return short | ((count + 0.5) * step <= trim)


def log_segments(log: Any, spec: RowSpec, counts: SegmentCounts | None = None) -> Iterator[Segment]:
    """The segments of ``log`` that ``spec`` filters, each of at least two samples and long
    enough for a row after the trim (for the gravity model's static rows, the log's own
    segments, of one sample or more).

    Parameters
    ----------
    log : Log
        In the robot's order (:func:`~ident.identification.rows.check_log`).
    spec : RowSpec
        Its ``max_gap`` splits and its ``resample`` makes the stamps uniform.
    counts : SegmentCounts, optional
        Updated with what became of the log's samples (see :class:`SegmentCounts`).
    """
    counts = SegmentCounts() if counts is None else counts
    counts.n_read += log.n_samples
    if log.n_samples:
        counts.longest_log_s = max(counts.longest_log_s, float(log.t[-1] - log.t[0]))
    if spec.static:  # static rows stand alone: no filter to restart, nothing to resample
        for a, b in log.segments:
            counts.n_segments += 1
            counts.longest_s = max(counts.longest_s, float(log.t[b - 1] - log.t[a]))
            sl = slice(a, b)
            yield Segment(log.t[sl], *(_view(getattr(log, name), sl) for name in _CHANNELS))
        return
    dt = log.dt
    if not np.isfinite(dt):
        counts.n_segments += len(log.segments)
        counts.n_short_segments += len(log.segments)
        counts.n_short_samples += log.n_samples
        return
    starts, stops = _bounds(log, spec, dt)
    counts.n_segments += int(starts.size)
    if starts.size:
        counts.longest_s = max(counts.longest_s, float(np.max(log.t[stops - 1] - log.t[starts])))
    short = _short(log, spec, dt, starts, stops)
    counts.n_short_segments += int(np.count_nonzero(short))
    counts.n_short_samples += int(np.sum(stops[short] - starts[short]))
    for a, b in zip(starts[~short].tolist(), stops[~short].tolist(), strict=True):
        sl = slice(a, b)
        seg = Segment(log.t[sl], *(_view(getattr(log, name), sl) for name in _CHANNELS))
        read, stale = seg.n_samples, 0
        resampled = spec.resamples and not is_uniform(seg.t, dt)
        if resampled:
            stale = int(read - np.count_nonzero(fresh_rows(seg)))
            seg = resample_segment(seg, dt)
        step = segment_dt(seg, spec)  # raises on irregular stamps of filtered rows
        skip = spec.trim_samples(step) if step is not None else seg.n_samples
        if seg.n_samples <= skip:  # no row after the trim: dropped as short
            counts.n_short_segments += 1
            counts.n_short_samples += read
            continue
        if resampled:
            counts.n_resampled_segments += 1
            counts.n_resampled_read += read
            counts.n_stale += stale
            counts.n_resampled += seg.n_samples
        counts.n_trimmed += skip
        counts.trim_s = max(counts.trim_s, skip * float(step))
        yield seg


def nothing_usable(spec: RowSpec, counts: SegmentCounts, dt: float, n_params: int) -> Exception:
    """The error when no segment gave a row, naming the option responsible (CLI and API names).

    ``--max-gap (max_gap)`` when it cut logs longer than the trim into pieces shorter than
    it (or into single samples); ``--trim (trim)`` (or the default trim, the filter's
    start-up) when the segments are shorter than it; ``--static-threshold`` when the gravity
    model found no static sample. (Irregular stamps with ``--resample none`` are refused
    earlier, naming ``--resample``: :func:`segment_dt`.)
    """
    if spec.static:
        return NotExcitedError(
            "no usable samples: no sample is static (every |dq_j| below --static-threshold "
            f"(static_threshold) {spec.static_threshold:g} rad/s); record postures held still, "
            "or give a larger --static-threshold",
            rank=0,
            n_params=n_params,
        )
    trim = spec.trim_time()
    if spec.trim is not None:
        trim_text = f"--trim (trim) {spec.trim:g} s"
    elif spec.filtered:
        trim_text = (f"the default trim (--trim, trim: the start-up transient of the filter "
                     f"{spec.filter}, {trim:.3g} s)")  # fmt: skip
    else:
        trim_text = "the trim"
    longest = counts.longest_s
    if spec.max_gap is not None and (longest == 0.0 or counts.longest_log_s > trim):
        what = ("every step is longer, so every segment is a single sample" if longest == 0.0
                else f"it cuts the logs into {counts.n_segments} segments, the longest "
                     f"{longest:.3g} s, none long enough for a row after {trim_text}")  # fmt: skip
        return NotExcitedError(
            f"no usable samples: --max-gap (max_gap) {spec.max_gap:g} s is too short for "
            f"logs of median step {dt:.3g} s: {what}; give a --max-gap of several median steps "
            "(or leave it out: 5 median steps, more when resampling)",
            rank=0,
            n_params=n_params,
        )
    return NotExcitedError(
        f"no usable samples: {trim_text} is longer than every segment (the longest "
        f"{longest:.3g} s of {counts.n_segments}); use a shorter --trim (--trim 0 keeps the "
        "filter's start-up), longer logs, or a --max-gap that joins them",
        rank=0,
        n_params=n_params,
    )


def _view(x: Array | None, sl: slice) -> Array | None:
    return None if x is None else x[sl]
