"""Desired trajectories for feedforward tables: the paper's maneuver, quintics, tables.

Positions, velocities and accelerations are sampled at a rate; tables of desired positions are
differentiated by a quintic interpolating spline; the trajectory files ``ident excite`` writes
(q, dq, ddq per joint) are taken as they are (:func:`sampled_trajectory`).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import TrajectoryError
from ident.robot import Robot

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class DesiredTrajectory:
    """Desired motion sampled in time.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s, strictly increasing.
    q, dq, ddq : ndarray, shape (N, n)
        Desired position (rad or m), velocity (/s) and acceleration (/s²).
    """

    t: Array
    q: Array
    dq: Array
    ddq: Array

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise TrajectoryError(f"t must have shape (N,) with N >= 1, got {t.shape!r}")
        arrays = {}
        for name in ("q", "dq", "ddq"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[0] != t.size:
                raise TrajectoryError(f"{name} must have shape ({t.size}, n), got {a.shape!r}")
            arrays[name] = a
        if len({a.shape for a in arrays.values()}) != 1:
            raise TrajectoryError("q, dq and ddq must have the same shape")
        for name, a in [("t", t), *arrays.items()]:
            if not np.all(np.isfinite(a)):
                raise TrajectoryError(f"desired {name} has NaN or infinite values")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise TrajectoryError("t must be strictly increasing")
        for name, a in [("t", t), *arrays.items()]:
            a = np.array(a)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]


def _times(duration: float, rate: float) -> Array:
    if not np.isfinite(rate) or rate <= 0:
        raise TrajectoryError(f"rate must be a positive number of Hz, got {rate!r}")
    if not np.isfinite(duration) or duration <= 0:
        raise TrajectoryError(f"duration must be positive, got {duration!r}")
    n = int(np.floor(duration * rate + 1e-9)) + 1
    if n > 10_000_000:
        raise TrajectoryError(
            f"{n} samples ({duration} s at {rate} Hz) is too many; lower the rate"
        )
    return np.arange(n) / rate


def quintic_trajectory(
    q0: ArrayLike, q1: ArrayLike, duration: float, *, rate: float = 1000.0
) -> DesiredTrajectory:
    """The quintic of Eq. 22 from ``q0`` to ``q1`` in ``duration`` s, at rest at both ends.

    Parameters
    ----------
    q0, q1 : array_like, shape (n,)
        Start and end positions, rad or m.
    duration : float
        s.
    rate : float
        Sample rate, Hz.
    """
    from ident.trajectory import quintic

    q0 = np.atleast_1d(np.asarray(q0, dtype=float))
    q1 = np.atleast_1d(np.asarray(q1, dtype=float))
    if q0.shape != q1.shape or q0.ndim != 1:
        raise TrajectoryError(
            f"q0 and q1 must have the same shape (n,), got {q0.shape} and {q1.shape}"
        )
    t = _times(duration, rate)
    q, dq, ddq = quintic(t, duration, q0, q1)
    return DesiredTrajectory(t=t, q=q, dq=dq, ddq=ddq)


def paper_trajectory(
    n_joints: int = 3, *, rate: float = 1000.0, repeats: int = 2
) -> DesiredTrajectory:
    """The paper's maneuver: every joint 0 -> pi/2 in 3 s, back in 3 s, ``repeats`` times."""
    from ident.trajectory import paper_maneuver

    if repeats < 1:
        raise TrajectoryError(f"repeats must be >= 1, got {repeats}")
    maneuver = paper_maneuver(n_joints, repeats=repeats)
    t = maneuver.start + _times(maneuver.duration, rate)
    q, dq, ddq = maneuver.evaluate(t)
    return DesiredTrajectory(t=t, q=q, dq=dq, ddq=ddq)


def table_trajectory(t: ArrayLike, q: ArrayLike, *, rate: float | None = None) -> DesiredTrajectory:
    """Desired positions from a table, differentiated smoothly.

    A quintic interpolating spline (``scipy.interpolate.make_interp_spline``, k = 5) passes
    through every sample and has continuous acceleration; it reproduces polynomials up to
    degree 5 exactly, so a sampled quintic gives back its analytic velocity and acceleration.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times, s, strictly increasing, N >= 6.
    q : array_like, shape (N, n)
        Desired positions.
    rate : float, optional
        Resample at this rate, Hz (default: keep the table's times).
    """
    from scipy.interpolate import make_interp_spline

    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.size:
        raise TrajectoryError(f"a table needs t (N,) and q (N, n), got {t.shape} and {q.shape}")
    if t.size < 6:
        raise TrajectoryError(f"a table needs at least 6 samples to differentiate, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise TrajectoryError("the table has NaN or infinite values")
    if np.any(np.diff(t) <= 0):
        raise TrajectoryError("the table's times must be strictly increasing")
    spline = make_interp_spline(t, q, k=5)
    times = t if rate is None else t[0] + _times(t[-1] - t[0], rate)
    return DesiredTrajectory(t=times, q=spline(times), dq=spline(times, 1), ddq=spline(times, 2))


def sampled_trajectory(
    samples: Any, robot: Robot, *, rate: float | None = None
) -> DesiredTrajectory:
    """The desired motion of a trajectory file (``ident excite``'s CSV or YAML, read by
    :func:`ident.ingest.trajectory_files.read_trajectory`): its q, dq and ddq as written, not
    differentiated again, in the robot's joint order.

    Parameters
    ----------
    samples : TrajectorySamples
        ``t``, ``q``, ``dq``, ``ddq`` and ``joint_names``.
    robot : Robot
        Whose joints the file names (in any order).
    rate : float, optional
        Resample at this rate, Hz: the quintic Hermite interpolant of each joint's (q, dq, ddq)
        (it passes through all three at every sample, exactly). Default: the file's samples as
        they are.

    Raises
    ------
    TrajectoryError
        When the file's joints are not the robot's.
    """
    names = list(samples.joint_names)
    if sorted(names) != sorted(robot.joint_names):
        raise TrajectoryError(
            f"the trajectory file has joints {names}, robot {robot.name!r} has "
            f"{list(robot.joint_names)}"
        )
    order = robot.joint_order(names)
    t = np.asarray(samples.t, dtype=float)
    q, dq, ddq = (
        np.asarray(a, dtype=float)[:, order] for a in (samples.q, samples.dq, samples.ddq)
    )
    if rate is None:
        return DesiredTrajectory(t=t, q=q, dq=dq, ddq=ddq)
    if t.size < 2:
        raise TrajectoryError("a trajectory file needs at least 2 samples to resample")
    times = t[0] + _times(t[-1] - t[0], rate)
    return DesiredTrajectory(times, *_quintic_hermite(t, q, dq, ddq, times))


def _quintic_hermite(t: Array, q: Array, dq: Array, ddq: Array, times: Array) -> list[Array]:
    """Position, velocity and acceleration at ``times`` of the quintic that matches (q, dq,
    ddq) at both ends of every step, written about the step's start (``s = time - t_i``), so
    that at a sample it gives the sample's values exactly."""
    i = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 2)
    h = (t[i + 1] - t[i])[:, None]
    s = (times - t[i])[:, None]
    q0, v0, a0 = q[i], dq[i], ddq[i]
    gap = q[i + 1] - q0 - v0 * h - a0 * h**2 / 2
    dv = dq[i + 1] - v0 - a0 * h
    da = ddq[i + 1] - a0
    c3 = 10 * gap / h**3 - 4 * dv / h**2 + da / (2 * h)
    c4 = -15 * gap / h**4 + 7 * dv / h**3 - da / h**2
    c5 = 6 * gap / h**5 - 3 * dv / h**4 + da / (2 * h**3)
    return [
        q0 + s * (v0 + s * (a0 / 2 + s * (c3 + s * (c4 + s * c5)))),
        v0 + s * (a0 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5))),
        a0 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5)),
    ]


def trajectory_from_file(
    path: Any, robot: Robot, *, rate: float | None = None
) -> DesiredTrajectory:
    """The desired motion of a file: a trajectory file of ``ident excite`` (the CSV with
    ``q_``, ``dq_``, ``ddq_`` per joint, or the ``JointTrajectory`` YAML), taken as written
    (:func:`sampled_trajectory`); or a CSV of ``t`` and the joint positions, differentiated
    (:func:`read_table_csv`, :func:`table_trajectory`).

    Raises
    ------
    TrajectoryError, LogError
        On a file that is neither, or joints that are not the robot's.
    """
    from pathlib import Path

    from ident.ingest.trajectory_files import YAML_SUFFIXES, is_trajectory_csv, read_trajectory

    path = Path(path)
    if path.suffix.lower() in YAML_SUFFIXES:
        return sampled_trajectory(read_trajectory(path), robot, rate=rate)
    text = path.read_text(encoding="utf-8")
    header = [c.strip() for c in (text.splitlines() or [""])[0].split(",")]
    if is_trajectory_csv(header):
        return sampled_trajectory(read_trajectory(path), robot, rate=rate)
    t, q, names = read_table_csv(text)
    return table_trajectory(t, order_table_columns(names, robot, q), rate=rate)


def read_table_csv(text: str) -> tuple[Array, Array, list[str]]:
    """Parse a CSV of desired positions: a ``t`` column then one column per joint.

    Returns ``t (N,)``, ``q (N, n)`` and the joint column names.
    """
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise TrajectoryError("the trajectory table needs a header line and at least one row")
    header = [h.strip() for h in rows[0]]
    if not header or header[0].lower() not in ("t", "time", "time_s"):
        raise TrajectoryError(
            f"the first column of the trajectory table must be 't', got {header[:1]}"
        )
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:]])
    except ValueError as exc:
        raise TrajectoryError(f"the trajectory table has a non-numeric cell: {exc}") from None
    if data.ndim != 2 or data.shape[1] != len(header) or len(header) < 2:
        raise TrajectoryError(f"every row must have {len(header)} columns like the header")
    return data[:, 0], data[:, 1:], header[1:]


TRAJECTORY_KINDS: tuple[str, ...] = ("paper", "quintic", "table")
"""The kinds of a desired trajectory's words (:func:`desired_from_words`)."""


def trajectory_words(spec: str) -> dict[str, Any]:
    """The words of a trajectory's text form, the one grammar of ``ident feedforward
    --trajectory`` and ``POST /estimates/{id}/feedforward`` (``"trajectory": "quintic:0:1:2"``).

    ``paper`` or ``paper:REPEATS`` -> ``{"kind": "paper", "repeats": 2}``;
    ``quintic:Q0:Q1:DURATION`` with ``Q0``/``Q1`` one number (all joints) or comma-separated
    numbers, one per joint -> ``{"kind": "quintic", "q0": [...], "q1": [...], "duration": 3.0}``.
    The same objects are the JSON form of the HTTP API (:func:`desired_from_words` reads both).
    Files are read by the caller (:func:`read_table_csv`).

    >>> trajectory_words("quintic:0:1.5708:3")
    {'kind': 'quintic', 'q0': [0.0], 'q1': [1.5708], 'duration': 3.0}
    >>> trajectory_words("paper")
    {'kind': 'paper', 'repeats': 2}

    Raises
    ------
    TrajectoryError
        On text that is none of these.
    """
    text = str(spec).strip()
    head, _, rest = text.partition(":")
    if head == "paper":
        repeats = 2
        if rest:
            try:
                repeats = int(rest)
            except ValueError:
                raise TrajectoryError(f"paper:REPEATS needs an integer, got {rest!r}") from None
        return {"kind": "paper", "repeats": repeats}
    if head == "quintic":
        parts = rest.split(":")
        if len(parts) != 3:
            raise TrajectoryError(f"expected quintic:Q0:Q1:DURATION, got {spec!r}")

        def numbers(value: str) -> list[float]:
            try:
                return [float(v) for v in value.split(",")]
            except ValueError:
                raise TrajectoryError(f"not numbers: {value!r} in {spec!r}") from None

        try:
            duration = float(parts[2])
        except ValueError:
            raise TrajectoryError(
                f"DURATION must be a number of seconds, got {parts[2]!r}"
            ) from None
        return {"kind": "quintic", "q0": numbers(parts[0]), "q1": numbers(parts[1]),
                "duration": duration}  # fmt: skip
    raise TrajectoryError(
        f"unknown trajectory {spec!r}: expected paper[:REPEATS], quintic:Q0:Q1:DURATION or a file"
    )


def desired_from_words(
    words: str | Any, n_joints: int, *, rate: float | None = None
) -> DesiredTrajectory:
    """The desired motion of a trajectory's words: the text form (:func:`trajectory_words`) or
    its object, ``{"kind": "paper", "repeats"}``, ``{"kind": "quintic", "q0", "q1",
    "duration"}`` (``q0``/``q1``: one value for all joints or one per joint) or
    ``{"kind": "table", "t", "q"}``; ``rate`` Hz (default 1000; a table keeps its times).

    Raises
    ------
    TrajectoryError
        On unknown words, or positions that are not one per joint.
    """
    if isinstance(words, str):
        words = trajectory_words(words)
    words = dict(words)
    kind = words.get("kind")
    if kind == "paper":
        return paper_trajectory(n_joints, rate=rate or 1000.0, repeats=int(words.get("repeats", 2)))
    if kind == "quintic":

        def joints(name: str) -> Array:
            values = np.atleast_1d(np.asarray(words[name], dtype=float))
            if values.size == 1:
                values = np.full(n_joints, float(values[0]))
            if values.shape != (n_joints,):
                raise TrajectoryError(
                    f"{name} has {values.size} values, the robot has {n_joints} joints"
                )
            return values

        return quintic_trajectory(joints("q0"), joints("q1"), float(words["duration"]),
                                  rate=rate or 1000.0)  # fmt: skip
    if kind == "table":
        return table_trajectory(words["t"], words["q"], rate=rate)
    raise TrajectoryError(f"unknown trajectory kind {kind!r}: expected one of {TRAJECTORY_KINDS}")


def parse_trajectory_spec(spec: str, n_joints: int, *, rate: float = 1000.0) -> DesiredTrajectory:
    """A trajectory from the text form (:func:`trajectory_words`), sampled at ``rate`` Hz.

    ``paper`` or ``paper:REPEATS``; ``quintic:Q0:Q1:DURATION`` with ``Q0``/``Q1`` one number
    (all joints) or ``n`` comma-separated numbers, e.g. ``quintic:0:1.5708:3`` or
    ``quintic:0,0,0:1,0.5,-1:2``. Files are read by the caller (:func:`read_table_csv`).
    """
    return desired_from_words(trajectory_words(spec), n_joints, rate=rate)


def order_table_columns(names: Sequence[str], robot: Robot, q: Array) -> Array:
    """Columns of a table's joints in the robot's order (tables may name joints or use q1..qn)."""
    names = list(names)
    if set(names) == set(robot.joint_names):
        return q[:, robot.joint_order(names)]
    if len(names) != robot.n_joints:
        raise TrajectoryError(
            f"the table has {len(names)} joint columns {names}, robot {robot.name!r} has "
            f"{robot.n_joints} joints {list(robot.joint_names)}"
        )
    return q
