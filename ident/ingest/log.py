"""The :class:`Log`: time-aligned joint and base-wrench samples, validated on construction.

A log is what every reader returns and what the regressors consume: one time base ``t``, the
joint positions and velocities (optionally accelerations and torques) on it, and the base
wrench on the sensor's measured axes, in the sensor frame. A log may hold joint data only (no
wrench: ``axes == ()``, ``wrench`` of shape ``(N, 0)``), which is what robots with joint
torque sensors log; such a log serves the joint-torque model. Gaps in the recording split the
samples into *segments* (half-open index ranges); filters and differentiators must not run
across a segment boundary, which :meth:`Log.segment_logs` makes easy.

Examples
--------
>>> import numpy as np
>>> from ident.ingest import Log
>>> t = np.arange(5) * 0.001
>>> log = Log(t=t, q=np.zeros((5, 2)), dq=np.zeros((5, 2)), wrench=np.zeros((5, 3)),
...           joint_names=("a", "b"), axes=("fx", "fy", "tz"))
>>> log.n_samples, log.n_joints, round(log.dt, 6)
(5, 2, 0.001)
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import LogError, UnknownJointError

WRENCH_AXES: tuple[str, ...] = ("fx", "fy", "fz", "tx", "ty", "tz")
"""Names of the six wrench axes, in the order ``[Fx, Fy, Fz, Tx, Ty, Tz]``."""
_FRAME_KINDS = ("q", "dq", "ddq", "tau")


class LogWarning(UserWarning):
    """Something in a log was repaired or dropped (the details are in the log's metadata)."""


def _array(value: ArrayLike | None, what: str, ndim: int) -> NDArray[np.float64] | None:
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=np.float64)
        if array.flags.writeable:
            # Someone may still write to it: keep a private copy. Read-only float64 arrays
            # (what the readers hand over, in any memory order) are taken as they are, saving
            # a copy of big logs.
            array = np.array(array, dtype=np.float64, order="C")
    except (TypeError, ValueError) as exc:
        raise LogError(f"log {what} must be numeric, got {type(value).__name__}: {exc}") from None
    if array.ndim != ndim:
        raise LogError(f"log {what} must be {ndim}-D, got shape {array.shape}")
    array = array.view()
    array.setflags(write=False)
    return array


def _first_bad(array: NDArray[np.float64]) -> tuple[int, ...]:
    bad = np.argwhere(~np.isfinite(array))
    return tuple(int(i) for i in bad[0])


def _freeze_metadata(value: Any) -> Any:
    if isinstance(value, Mapping):
        return MappingProxyType({str(k): _freeze_metadata(v) for k, v in value.items()})
    if isinstance(value, list | tuple):
        return tuple(_freeze_metadata(v) for v in value)
    return value


def thaw_metadata(value: Any) -> Any:
    """A plain, JSON-friendly copy of (frozen) metadata: dicts and lists."""
    if isinstance(value, Mapping):
        return {k: thaw_metadata(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [thaw_metadata(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def segments_from_breaks(
    n: int, breaks: NDArray[np.bool_] | Sequence[bool]
) -> tuple[tuple[int, int], ...]:
    """Half-open segments of ``range(n)`` split before every sample ``i`` with ``breaks[i-1]``.

    Parameters
    ----------
    n : int
        Number of samples.
    breaks : array of bool, shape (n - 1,)
        ``breaks[i]`` is True when samples ``i`` and ``i + 1`` are separated by a gap.
    """
    if n == 0:
        return ()
    cut = np.flatnonzero(np.asarray(breaks, dtype=bool)) + 1
    edges = np.concatenate([[0], cut, [n]])
    return tuple((int(a), int(b)) for a, b in itertools.pairwise(edges))


@dataclass(frozen=True, eq=False)
class Log:
    """Time-aligned samples of joint motion and the base wrench.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s, strictly increasing (usually relative to ``metadata["time_origin_ns"]``).
    q : array_like, shape (N, n)
        Joint positions, rad or m, columns in the order of ``joint_names``.
    dq : array_like, shape (N, n)
        Joint velocities, rad/s or m/s.
    wrench : array_like, shape (N, k), or None
        Base wrench on the measured ``axes``, in the sensor frame, N and N·m. None (or
        ``k = 0``) for a log of joint data only.
    joint_names : sequence of str, length n
        Joint names (default ``joint1 .. joint<n>``).
    axes : sequence of str, length k
        Measured axes, a subset of ``("fx", "fy", "fz", "tx", "ty", "tz")`` in that order
        (default: all six, which needs ``k = 6``; none when there is no wrench).
    ddq : array_like, shape (N, n), optional
        Joint accelerations, rad/s² or m/s².
    tau : array_like, shape (N, n), optional
        Joint torques or forces, N·m or N.
    metadata : mapping, optional
        Where the data came from and what was done to it (source file, topics, alignment,
        clock offset, rates, dropped samples); frozen on construction.
    segments : sequence of (int, int), optional
        Half-open index ranges ``[start, stop)`` that partition ``range(N)`` in order; a new
        segment starts after a gap. Default: one segment.

    Raises
    ------
    LogError
        On wrong shapes, non-finite values, non-increasing times, unknown or unordered axes,
        duplicate joint names or segments that do not partition the samples.

    Notes
    -----
    The arrays of a log are read-only. Writable inputs are copied (into row-major arrays);
    read-only float64 arrays (what the readers produce) are taken as they are, which saves a
    copy of a large log: a CSV log's channels are columns of the parsed table (each column
    contiguous), an MCAP log's are row-major. The numerical code takes either.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    wrench: NDArray[np.float64] | None = None
    joint_names: tuple[str, ...] = ()
    axes: tuple[str, ...] = ()
    ddq: NDArray[np.float64] | None = None
    tau: NDArray[np.float64] | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    segments: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        t = _array(self.t, "t", 1)
        n_samples = t.shape[0]
        if n_samples == 0:
            raise LogError("a log needs at least one sample, got 0")
        arrays = {"q": _array(self.q, "q", 2), "dq": _array(self.dq, "dq", 2)}
        n = arrays["q"].shape[1]
        if n == 0:
            raise LogError("a log needs at least one joint, got q of shape (N, 0)")
        for name in ("ddq", "tau"):
            arrays[name] = _array(getattr(self, name), name, 2)
        wrench = _array(
            np.zeros((n_samples, 0)) if self.wrench is None else self.wrench, "wrench", 2
        )
        for name, array in arrays.items():
            if array is not None and array.shape != (n_samples, n):
                raise LogError(
                    f"log {name} must have shape (N, n) = {(n_samples, n)} like t and q, "
                    f"got {array.shape}"
                )
        if wrench.shape[0] != n_samples or not 0 <= wrench.shape[1] <= 6:
            raise LogError(
                f"log wrench must have shape (N, k) = ({n_samples}, 0..6), got {wrench.shape}"
            )
        for name, array in [("t", t), *arrays.items(), ("wrench", wrench)]:
            if array is not None and not np.all(np.isfinite(array)):
                raise LogError(
                    f"log {name} must be finite, got {array[_first_bad(array)]} "
                    f"at index {_first_bad(array)}"
                )
        if n_samples > 1:
            steps = np.diff(t)
            if not np.all(steps > 0):
                i = int(np.flatnonzero(steps <= 0)[0])
                raise LogError(
                    f"log times must be strictly increasing, got t[{i}] = {float(t[i])!r} then "
                    f"t[{i + 1}] = {float(t[i + 1])!r}"
                )
        joint_names = tuple(str(j) for j in self.joint_names) or tuple(
            f"joint{i + 1}" for i in range(n)
        )
        if len(joint_names) != n or len(set(joint_names)) != n:
            raise LogError(
                f"log joint_names must be {n} distinct names (one per column of q), got "
                f"{list(joint_names)}"
            )
        k = wrench.shape[1]
        axes = tuple(str(a).lower() for a in self.axes)
        if not axes and k:
            if k != 6:
                raise LogError(f"log axes must be given for a wrench with {k} columns (not 6)")
            axes = WRENCH_AXES
        ordered = tuple(a for a in WRENCH_AXES if a in axes)
        if len(axes) != k or ordered != axes:
            raise LogError(
                f"log axes must be {k} distinct names from {WRENCH_AXES} in that order (one per "
                f"wrench column), got {list(self.axes)}"
            )
        segments = tuple((int(a), int(b)) for a, b in self.segments) or ((0, n_samples),)
        position = 0
        for start, stop in segments:
            if start != position or stop <= start:
                raise LogError(
                    f"log segments must be non-empty half-open ranges that partition "
                    f"range({n_samples}) in order, got {list(segments)}"
                )
            position = stop
        if position != n_samples:
            raise LogError(
                f"log segments must cover range({n_samples}), they end at {position}: "
                f"{list(segments)}"
            )
        object.__setattr__(self, "t", t)
        for name, array in arrays.items():
            object.__setattr__(self, name, array)
        object.__setattr__(self, "wrench", wrench)
        object.__setattr__(self, "joint_names", joint_names)
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "metadata", _freeze_metadata(dict(self.metadata)))

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.q.shape[1])

    @property
    def n_axes(self) -> int:
        """Number of measured wrench axes k."""
        return int(self.wrench.shape[1])

    @property
    def has_wrench(self) -> bool:
        """Whether the log holds a base wrench (False for joint data only)."""
        return bool(self.axes)

    @property
    def dt(self) -> float:
        """Median sample spacing inside the segments, s (NaN with fewer than two samples)."""
        steps = [np.diff(self.t[a:b]) for a, b in self.segments if b - a > 1]
        return float(np.median(np.concatenate(steps))) if steps else float("nan")

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]``, s."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return self.n_samples

    def __repr__(self) -> str:
        rate = 1.0 / self.dt if np.isfinite(self.dt) and self.dt > 0 else float("nan")
        return (
            f"Log({self.n_samples} samples, {self.n_joints} joints, "
            f"axes={','.join(self.axes) or 'none'}, "
            f"{self.duration:.3f} s at {rate:.4g} Hz, {len(self.segments)} segment(s))"
        )

    # -- derived logs ----------------------------------------------------------------------------
    def replace(self, **changes: Any) -> Log:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def slice(self, start: int, stop: int) -> Log:
        """Samples ``start:stop`` (Python slice semantics, step 1), segments clipped to them."""
        start, stop, _ = slice(start, stop).indices(self.n_samples)
        if stop <= start:
            raise LogError(f"log slice [{start}:{stop}] of {self.n_samples} samples is empty")
        segments = tuple(
            (max(a, start) - start, min(b, stop) - start)
            for a, b in self.segments
            if min(b, stop) > max(a, start)
        )
        return self.replace(
            t=self.t[start:stop],
            q=self.q[start:stop],
            dq=self.dq[start:stop],
            ddq=None if self.ddq is None else self.ddq[start:stop],
            tau=None if self.tau is None else self.tau[start:stop],
            wrench=self.wrench[start:stop],
            segments=segments,
        )

    def segment_logs(self) -> tuple[Log, ...]:
        """One log per segment (each a single segment), in order."""
        return tuple(self.slice(a, b) for a, b in self.segments)

    def select_axes(self, axes: Sequence[str]) -> Log:
        """The log restricted to the wrench ``axes`` (a subset of :attr:`axes`)."""
        wanted = tuple(a for a in WRENCH_AXES if a in {str(x).lower() for x in axes})
        missing = [a for a in wanted if a not in self.axes]
        if missing or len(wanted) != len(set(axes)):
            raise LogError(f"cannot select axes {list(axes)}: the log measures {list(self.axes)}")
        columns = [self.axes.index(a) for a in wanted]
        return self.replace(wrench=self.wrench[:, columns], axes=wanted)

    def joints_only(self) -> Log:
        """The log without its wrench (joint data only)."""
        return self.replace(wrench=None, axes=())

    def for_robot(self, robot: Any) -> Log:
        """The log with joints in ``robot``'s order and wrench on ``robot.sensor.axes``.

        Joints of the log that the robot does not have (e.g. gripper fingers in
        ``/joint_states``) are dropped and listed in ``metadata["dropped_joints"]`` with a
        :class:`LogWarning`. A log of joint data only stays without a wrench.

        Raises
        ------
        UnknownJointError
            If a joint of the robot is missing from the log.
        LogError
            If the log lacks an axis the robot's sensor measures.
        """
        where = f"{self.metadata['source']}: " if self.metadata.get("source") else ""
        robot_names = tuple(robot.joint_names)
        extra = [name for name in self.joint_names if name not in robot_names]
        kept = [name for name in self.joint_names if name in robot_names]
        missing = [name for name in robot_names if name not in kept]
        if missing:
            raise UnknownJointError(
                f"{where}log joints {list(self.joint_names)} do not match robot "
                f"{robot.name!r}: its joints {missing} are missing (the robot's joints are "
                f"{list(robot_names)})"
            )
        columns = np.array([self.joint_names.index(name) for name in robot_names], dtype=np.intp)
        sensor_axes = tuple(robot.sensor.axes)
        absent = [a for a in sensor_axes if a not in self.axes]
        if absent and self.has_wrench:
            raise LogError(
                f"{where}robot {robot.name!r} measures axes {list(sensor_axes)} but the log has "
                f"only {list(self.axes)} (missing {absent})"
            )
        metadata = dict(self.metadata)
        if extra:
            warnings.warn(
                f"dropping log joints {extra} that robot {robot.name!r} does not have",
                LogWarning,
                stacklevel=2,
            )
            metadata["dropped_joints"] = [*metadata.get("dropped_joints", ()), *extra]
        metadata["robot"] = robot.name
        out = self.replace(
            q=self.q[:, columns],
            dq=self.dq[:, columns],
            ddq=None if self.ddq is None else self.ddq[:, columns],
            tau=None if self.tau is None else self.tau[:, columns],
            joint_names=robot_names,
            metadata=metadata,
        )
        if not self.has_wrench or sensor_axes == self.axes:
            return out
        return out.select_axes(sensor_axes)

    def equals(self, other: Log, *, atol_t: float = 0.0) -> bool:
        """True when both logs hold the same arrays, names, axes and segments.

        ``atol_t`` tolerates a difference in the time stamps (e.g. 1e-9 s after a trip through
        a format that stores integer nanoseconds).
        """
        if not isinstance(other, Log) or self.n_samples != other.n_samples:
            return False
        same = (
            self.joint_names == other.joint_names
            and self.axes == other.axes
            and self.segments == other.segments
            and np.allclose(self.t, other.t, rtol=0.0, atol=atol_t)
        )
        for name in ("q", "dq", "ddq", "tau", "wrench"):
            a, b = getattr(self, name), getattr(other, name)
            if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
                return False
        return bool(same)

    # -- pandas ----------------------------------------------------------------------------------
    def to_frame(self) -> Any:
        """The log as a :class:`pandas.DataFrame` in the wide CSV layout.

        Columns ``t``, ``q_<joint>``, ``dq_<joint>`` (then ``ddq_<joint>``, ``tau_<joint>``
        when the log has them) and the wrench axes (``fx`` ... ``tz``), one row per sample;
        the segments and the metadata are in ``frame.attrs`` (``"segments"``,
        ``"metadata"``), where :meth:`from_frame` finds them.
        """
        import pandas as pd  # only for this view: pandas is slow to import

        data: dict[str, Any] = {"t": self.t}
        for kind in _FRAME_KINDS:
            values = getattr(self, kind)
            if values is not None:
                data.update({f"{kind}_{j}": values[:, i] for i, j in enumerate(self.joint_names)})
        data.update({axis: self.wrench[:, i] for i, axis in enumerate(self.axes)})
        frame = pd.DataFrame(data)
        frame.attrs["segments"] = [list(s) for s in self.segments]
        frame.attrs["metadata"] = thaw_metadata(self.metadata)
        return frame

    @classmethod
    def from_frame(
        cls,
        frame: Any,
        *,
        joint_names: Sequence[str] | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> Log:
        """A log from a :class:`pandas.DataFrame` in the layout of :meth:`to_frame`.

        Parameters
        ----------
        frame : DataFrame
            Columns ``t`` (or a time index named ``t``), ``q_<joint>`` and ``dq_<joint>`` for
            every joint, optionally ``ddq_<joint>`` and ``tau_<joint>`` (all joints or none),
            and the measured wrench axes among ``fx fy fz tx ty tz``. Other columns are
            ignored.
        joint_names : sequence of str, optional
            The joints, in order (default: the ``q_`` columns in theirs).
        metadata : mapping, optional
            Default: ``frame.attrs["metadata"]``; the segments come from
            ``frame.attrs["segments"]`` (one segment without it).

        Raises
        ------
        LogError
            If a column the log needs is missing, or the values do not make a log.
        """
        columns = [str(c) for c in frame.columns]
        if "t" in columns:
            t = frame["t"].to_numpy(dtype=float)
        elif getattr(frame.index, "name", None) == "t":
            t = frame.index.to_numpy(dtype=float)
        else:
            raise LogError(f"the frame has no time column 't' (columns {columns[:8]})")
        names = list(joint_names or [c[2:] for c in columns if c.startswith("q_")])
        if not names:
            raise LogError(f"the frame has no joint position columns q_<joint> ({columns[:8]})")
        arrays: dict[str, Any] = {}
        for kind in _FRAME_KINDS:
            wanted = [f"{kind}_{j}" for j in names]
            present = [c for c in wanted if c in columns]
            if kind in ("q", "dq") or present:
                missing = [c for c in wanted if c not in columns]
                if missing:
                    raise LogError(f"the frame lacks the columns {missing}")
                arrays[kind] = frame[wanted].to_numpy(dtype=float)
        axes = tuple(a for a in WRENCH_AXES if a in columns)
        attrs = getattr(frame, "attrs", {}) or {}
        return cls(
            t=t,
            wrench=frame[list(axes)].to_numpy(dtype=float) if axes else None,
            joint_names=tuple(names),
            axes=axes,
            metadata=dict(attrs.get("metadata", {}) if metadata is None else metadata),
            segments=tuple(tuple(s) for s in attrs.get("segments", ())),
            **arrays,
        )
