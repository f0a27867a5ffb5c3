"""Multi-rate alignment: joint and wrench streams onto one time base, gaps into segments.

The readers produce two raw streams with their own time stamps; :func:`align` puts them on
one time base and returns a :class:`~ident.ingest.log.Log`:

* ``"wrench_to_joints"`` (default): the wrench is interpolated linearly onto the joint stamps;
  joint samples outside the wrench's time span, or inside a wrench gap, are dropped.
* ``"uniform"``: both streams are interpolated linearly onto a uniform grid at ``rate`` Hz
  (default: the joint rate) over the time span they share.

Without a wrench stream (a log of joint data only) the joint samples are kept as they are, or
interpolated onto the uniform grid.

A gap is a step longer than ``max_gap_periods`` times the stream's median period; the log is
split into segments there. A constant ``clock_offset`` (s) is added to the wrench stamps to
bring them onto the joint clock. Everything done is recorded in ``metadata["alignment"]``.

Stamps must be strictly increasing in each stream: a duplicate or decreasing stamp is a
:class:`~ident.errors.LogError` naming the stream and the sample (never silently sorted or
dropped). Interpolation onto the joint stamps is sampling, not filtering: a wrench recorded
much faster than the joints is not anti-aliased here.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.ingest.log import Log, LogWarning, segments_from_breaks

ALIGN_MODES: tuple[str, ...] = ("wrench_to_joints", "uniform")
DEFAULT_MAX_GAP_PERIODS = 5.0
_MAX_REPORTED_GAPS = 20
_STAMP_TOLERANCE = 1e-9  # s: stamps are integer nanoseconds; rounding an offset must not drop ends


@dataclass(frozen=True, eq=False)
class JointStream:
    """Raw joint samples with their own stamps.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Stamps, s.
    q : ndarray, shape (M, n)
    dq, ddq, tau : ndarray, shape (M, n), or None
    names : tuple of str, length n
    source : str
        Where the stream came from (``"file.mcap:/joint_states"``), for messages.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64] | None
    ddq: NDArray[np.float64] | None
    tau: NDArray[np.float64] | None
    names: tuple[str, ...]
    source: str


@dataclass(frozen=True, eq=False)
class WrenchStream:
    """Raw wrench samples with their own stamps.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Stamps, s.
    values : ndarray, shape (M, k)
        Wrench on ``axes``, N and N·m.
    axes : tuple of str, length k
    source : str
    """

    t: NDArray[np.float64]
    values: NDArray[np.float64]
    axes: tuple[str, ...]
    source: str


def check_stamps(t: NDArray[np.float64], source: str, hint: str = "") -> None:
    """Raise :class:`LogError` unless ``t`` is finite and strictly increasing.

    Parameters
    ----------
    t : ndarray, shape (M,)
        Stamps, s.
    source : str
        Named in the message.
    hint : str
        Appended to the message (e.g. "try time_source='log'").
    """
    if t.size == 0:
        raise LogError(f"{source}: no samples")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise LogError(f"{source}: time stamp {i} is {float(t[i])!r}, expected a finite number")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0])
        kind = "duplicate" if steps[i] == 0 else "decreasing"
        raise LogError(
            f"{source}: {kind} time stamps: sample {i + 1} has t = {float(t[i + 1])!r} s after "
            f"t = {float(t[i])!r} s ({bad.size} non-increasing step(s) in all); expected strictly "
            f"increasing stamps{hint}"
        )


def median_period(t: NDArray[np.float64]) -> float:
    """Median step of ``t``, s (NaN for fewer than two samples)."""
    return float(np.median(np.diff(t))) if t.size > 1 else float("nan")


def _gap_list(t: NDArray[np.float64], breaks: NDArray[np.bool_]) -> list[list[float]]:
    idx = np.flatnonzero(breaks)[:_MAX_REPORTED_GAPS]
    return [[float(t[i]), float(t[i + 1])] for i in idx]


def _bracket_ok(
    t_src: NDArray[np.float64], t_new: NDArray[np.float64], limit: float
) -> NDArray[np.bool_]:
    """True where ``t_new`` lies in ``[t_src[0], t_src[-1]]`` (to 1 ns) between samples at most
    ``limit`` apart (``np.interp`` clamps at the ends, so a 1 ns overshoot takes the end value)."""
    tol = _STAMP_TOLERANCE
    if t_src.size == 1:
        return np.abs(t_new - t_src[0]) <= tol
    inside = (t_new >= t_src[0] - tol) & (t_new <= t_src[-1] + tol)
    right = np.clip(np.searchsorted(t_src, t_new, side="left"), 1, t_src.size - 1)
    exact = t_src[right] == t_new
    step = t_src[right] - t_src[right - 1]
    return inside & (exact | (step <= limit))


def _interp(t_src: NDArray[np.float64], values: NDArray[np.float64], t_new) -> NDArray[np.float64]:
    out = np.empty((t_new.size, values.shape[1]))
    for j in range(values.shape[1]):
        out[:, j] = np.interp(t_new, t_src, values[:, j])
    return out


def _differentiate(joints: JointStream, breaks: NDArray[np.bool_]) -> NDArray[np.float64]:
    dq = np.zeros_like(joints.q)
    for a, b in segments_from_breaks(joints.t.size, breaks):
        if b - a > 1:
            dq[a:b] = np.gradient(joints.q[a:b], joints.t[a:b], axis=0)
    return dq


class _Grid(NamedTuple):
    """The candidate samples of an alignment, before the uncovered ones are dropped."""

    t: NDArray[np.float64]  # (M,) sample times, s
    keep: NDArray[np.bool_]  # (M,) whether both streams cover the sample
    channels: dict[str, NDArray[np.float64] | None]  # joint channels at t, (M, n) each
    wrench: NDArray[np.float64] | None  # (M, k) wrench at t when the stamps are shared
    gap_after: NDArray[np.bool_]  # (M,) a joint gap follows the sample


def _check_options(
    mode: str, rate: float | None, clock_offset: float, max_gap_periods: float
) -> None:
    if mode not in ALIGN_MODES:
        raise LogError(f"align must be one of {ALIGN_MODES}, got {mode!r}")
    if not np.isfinite(clock_offset):
        raise LogError(f"clock_offset must be finite, got {clock_offset!r}")
    if not (np.isfinite(max_gap_periods) and max_gap_periods >= 1.0):
        raise LogError(f"max_gap_periods must be a number >= 1, got {max_gap_periods!r}")
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise LogError(f"rate must be a positive number of Hz, got {rate!r}")


def _breaks(t: NDArray[np.float64], limit: float) -> NDArray[np.bool_]:
    """``(N - 1,)``: the steps of ``t`` longer than ``limit`` (s)."""
    return np.diff(t) > limit if t.size > 1 else np.zeros(0, bool)


def _joint_stamps_grid(
    joints: JointStream,
    wrench: WrenchStream,
    tw: NDArray[np.float64],
    channels: dict[str, NDArray[np.float64] | None],
    breaks_j: NDArray[np.bool_],
    bracket_w: float,
    same_stamps: bool,
) -> _Grid:
    """The joint stamps, kept where the wrench brackets them (all of them if shared).

    ``tw`` are the wrench stamps on the joint clock (s); ``bracket_w`` the longest wrench step
    (s) an interpolation may span.
    """
    t = joints.t
    if same_stamps:
        keep, values = np.ones(t.size, dtype=bool), wrench.values
    else:
        keep, values = _bracket_ok(tw, t, bracket_w), None
    gap_after = np.zeros(t.size, dtype=bool)
    gap_after[:-1] = breaks_j
    return _Grid(t, keep, dict(channels), values, gap_after)


def _uniform_grid(
    joints: JointStream,
    wrench: WrenchStream,
    tw: NDArray[np.float64],
    channels: dict[str, NDArray[np.float64] | None],
    rate: float,
    clock_offset: float,
    bracket_j: float,
    bracket_w: float,
) -> _Grid:
    """A grid at ``rate`` Hz over the span both streams share, the joints interpolated onto it.

    ``bracket_j``, ``bracket_w``: the longest joint and wrench steps (s) an interpolation may
    span.
    """
    start, stop = max(joints.t[0], tw[0]), min(joints.t[-1], tw[-1])
    if stop < start:
        raise _no_overlap(joints, wrench, tw, clock_offset)
    count = int(np.floor((stop - start) * rate + 1e-9)) + 1
    t = start + np.arange(count) / rate
    keep = _bracket_ok(joints.t, t, bracket_j) & _bracket_ok(tw, t, bracket_w)
    out = {k: None if v is None else _interp(joints.t, v, t) for k, v in channels.items()}
    return _Grid(t, keep, out, None, np.zeros(t.size, dtype=bool))


def align(
    joints: JointStream,
    wrench: WrenchStream | None,
    *,
    mode: str = "wrench_to_joints",
    rate: float | None = None,
    clock_offset: float = 0.0,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
    metadata: Mapping[str, Any] | None = None,
    same_stamps: bool = False,
) -> Log:
    """Put a joint stream and a wrench stream on one time base.

    Parameters
    ----------
    joints : JointStream
    wrench : WrenchStream or None
        None for a log of joint data only.
    mode : {"wrench_to_joints", "uniform"}
        Interpolate the wrench onto the joint stamps, or both onto a uniform grid.
    rate : float, optional
        Grid rate of ``"uniform"``, Hz (default: the joint rate). Not used otherwise.
    clock_offset : float
        Added to the wrench stamps to put them on the joint clock, s.
    max_gap_periods : float
        A step longer than this many median periods of a stream is a gap.
    metadata : mapping, optional
        Source metadata to record in the log (``"alignment"`` is added).
    same_stamps : bool
        The streams share their stamps (a wide CSV); only gaps are looked for.

    Returns
    -------
    Log

    Raises
    ------
    LogError
        On an unknown mode, invalid stamps, or when the streams do not overlap in time.
    """
    _check_options(mode, rate, clock_offset, max_gap_periods)
    check_stamps(joints.t, joints.source)
    joint_only = wrench is None
    if joint_only:  # joint data only: the joint stamps are the log's, or the grid's
        same_stamps = same_stamps or mode == "wrench_to_joints"
        wrench = WrenchStream(joints.t, np.zeros((joints.t.size, 0)), (), joints.source)
        clock_offset = 0.0  # no second clock
    period_j = median_period(joints.t)
    breaks_j = _breaks(joints.t, max_gap_periods * period_j)
    if wrench.t is joints.t and clock_offset == 0.0:  # one clock (a wide CSV): checked above
        tw, period_w, breaks_w = joints.t, period_j, breaks_j
    else:
        tw = wrench.t + clock_offset
        check_stamps(tw, wrench.source)
        period_w = median_period(tw)
        breaks_w = _breaks(tw, max_gap_periods * period_w)
    meta = dict(metadata or {})
    notes: dict[str, Any] = {
        "mode": "none (shared stamps)" if same_stamps else mode,
        "clock_offset": float(clock_offset),
        "max_gap_periods": float(max_gap_periods),
        "joint_rate": 1.0 / period_j if period_j > 0 else None,
        "wrench_rate": 1.0 / period_w if period_w > 0 else None,
        "joint_samples": int(joints.t.size),
        "wrench_samples": int(tw.size),
        "joint_gaps": _gap_list(joints.t, breaks_j),
        "wrench_gaps": _gap_list(tw, breaks_w),
    }
    if joint_only:
        notes.update(wrench_rate=None, wrench_samples=0, wrench_gaps=[], wrench="none")
    dq = joints.dq
    if dq is None:
        dq = _differentiate(joints, breaks_j)
        meta["dq_source"] = "differentiated from q (numpy.gradient per segment)"
        warnings.warn(
            f"{joints.source}: no joint velocities, differentiating positions",
            LogWarning,
            stacklevel=3,
        )
    channels = {"q": joints.q, "dq": dq, "ddq": joints.ddq, "tau": joints.tau}
    bracket_j, bracket_w = max_gap_periods * period_j, max_gap_periods * period_w
    if same_stamps or mode == "wrench_to_joints":
        grid = _joint_stamps_grid(joints, wrench, tw, channels, breaks_j, bracket_w, same_stamps)
    else:
        rate = rate or (1.0 / period_j if period_j > 0 else None)
        if rate is None:
            raise LogError(f"{joints.source}: a uniform grid needs a rate (one joint sample only)")
        grid = _uniform_grid(joints, wrench, tw, channels, rate, clock_offset, bracket_j, bracket_w)
        notes["rate"] = float(rate)
    if not np.any(grid.keep):
        raise _no_overlap(joints, wrench, tw, clock_offset)
    return _kept_log(grid, joints, wrench, tw, meta, notes)


def _kept_log(
    grid: _Grid,
    joints: JointStream,
    wrench: WrenchStream,
    tw: NDArray[np.float64],
    meta: dict[str, Any],
    notes: dict[str, Any],
) -> Log:
    """The :class:`Log` of the kept samples of ``grid``, split into segments at gaps and drops."""
    keep = grid.keep
    # A dropped sample (outside the wrench or in a gap) ends a segment like a joint gap does.
    kept = np.flatnonzero(keep)
    breaks = grid.gap_after[kept[:-1]] | (np.diff(kept) > 1)
    notes["dropped_samples"] = int(keep.size - np.count_nonzero(keep))
    segments = segments_from_breaks(kept.size, breaks)
    notes["segments"] = len(segments)
    meta["alignment"] = notes
    every = bool(keep.all())
    # Usually only the ends are dropped: then a slice (a view) keeps the rows without a copy.
    span = slice(int(kept[0]), int(kept[-1]) + 1) if kept[-1] - kept[0] + 1 == kept.size else None

    def kept_rows(values):
        # Fresh arrays are made read-only so that the Log takes them without a copy; the
        # caller's arrays are passed on untouched (the Log copies them if they are writable).
        if values is None or every:
            return values
        if span is not None:
            return values[span]
        values = values[keep]
        values.setflags(write=False)
        return values

    t_kept = kept_rows(grid.t)
    if grid.wrench is None:
        wrench_new = _interp(tw, wrench.values, t_kept)
        wrench_new.setflags(write=False)  # fresh: the Log takes it without a copy
    else:
        wrench_new = kept_rows(grid.wrench)
    out = grid.channels
    return Log(
        t=t_kept,
        q=kept_rows(out["q"]),
        dq=kept_rows(out["dq"]),
        ddq=kept_rows(out["ddq"]),
        tau=kept_rows(out["tau"]),
        wrench=wrench_new,
        joint_names=joints.names,
        axes=wrench.axes,
        metadata=meta,
        segments=segments,
    )


def _no_overlap(
    joints: JointStream, wrench: WrenchStream, tw: NDArray[np.float64], clock_offset: float
) -> LogError:
    return LogError(
        f"the joint stamps ({joints.source}: {joints.t[0]:.6f} .. {joints.t[-1]:.6f} s) and the "
        f"wrench stamps ({wrench.source}: {tw[0]:.6f} .. {tw[-1]:.6f} s with clock_offset "
        f"{clock_offset} s) do not overlap: no sample can be aligned"
    )


def select_joints(
    names: Sequence[str], wanted: Sequence[str] | None, source: str
) -> NDArray[np.intp]:
    """Columns of ``names`` that hold ``wanted`` (default: all), for error-checked selection."""
    if wanted is None:
        return np.arange(len(names), dtype=np.intp)
    missing = [w for w in wanted if w not in names]
    if missing:
        raise LogError(f"{source}: joints {missing} are missing; the data have {list(names)}")
    return np.array([list(names).index(w) for w in wanted], dtype=np.intp)
