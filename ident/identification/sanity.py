"""Sanity checks that catch wrong units and bad logs before their numbers are trusted.

A log in degrees identifies without an error: its rows are as well formed as those of a log in
radians, only wrong, and the fit says so only by its spread (the bundled CSV in degrees gives a
relative std of 887 %) or its residuals. These pure functions look at a :class:`~ident.ingest.Log`
and its :class:`~ident.robot.Robot` (and at an :class:`~ident.estimation.Estimate`) and return
:class:`SanityWarning` records, one line each:

- :func:`check_velocities` -- ``dq`` against d/dt ``q`` (and ``ddq`` against d/dt ``dq`` when
  the log has accelerations): the least-squares ratio of the integral of the derivative over
  windows of :data:`WINDOW_S` to the change of the quantity, over the joints that move. The
  integral averages noise out and a filtered velocity's lag of a few milliseconds barely moves
  it, so the ratio is 1 on a consistent log; a ratio near 57.3 or 1/57.3 names degrees, another
  ratio far from 1 a unit or scale mismatch (or a sign);
- :func:`check_limits` -- positions outside the URDF's limits by more than a margin
  (:data:`LIMIT_FRACTION` of the range, at least :data:`LIMIT_MARGIN`); joints without finite
  limits (continuous joints, the built-in ``planar3``) are skipped;
- :func:`check_speeds` -- velocities above the URDF's velocity limits by more than
  :data:`LIMIT_FRACTION`, or, for a joint without a velocity limit, above a speed no arm joint
  reaches (:data:`MAX_SPEED`);
- :func:`check_estimate` -- a parameter whose standard deviation is more than
  :data:`MAX_RELATIVE_STD` % of its value.

:func:`check_log_units` runs the log checks; :func:`emit` issues the records as
:class:`~ident.errors.DataWarning` (one ``warning: ...`` line each on the command line). The
use case (:func:`~ident.identification.batch.identify`) keeps them in ``estimate.warnings``.

Examples
--------
>>> from ident.identification.sanity import check_log_units        # doctest: +SKIP
>>> check_log_units(log_in_degrees, robot)[0].code                  # doctest: +SKIP
'degrees'
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import DataWarning

Array = NDArray[np.float64]

DEGREES = 180.0 / math.pi
"""57.2958: what a quantity in degrees is, divided by the same in radians."""
WINDOW_S = 0.05
"""Window over which a derivative is integrated and compared with the change, s."""
RATIO_OK = (0.8, 1.25)
"""Ratios of a derivative to the change of its quantity taken as consistent."""
DEGREES_TOLERANCE = 0.15
"""A ratio within this fraction of 57.3 (or 1/57.3) names degrees."""
MOVING_FLOOR = 1e-4
"""A joint moves when its change over a window has an RMS above this (rad or m) and above ten
times its noise."""
LIMIT_FRACTION = 0.1
"""Margin beyond a limit, as a fraction of the joint's range (or of its velocity limit)."""
LIMIT_MARGIN = {"revolute": 0.2, "prismatic": 0.02}
"""The smallest margin beyond a position limit, rad or m."""
MAX_SPEED = {"revolute": 20.0, "prismatic": 5.0}
"""A speed no arm joint reaches (rad/s, m/s), checked where the robot gives no velocity limit."""
SPEED_FACTOR = 5.0
"""Speeds named degrees must exceed their bound this many times (and fit it in radians)."""
MAX_RELATIVE_STD = 100.0
"""A relative standard deviation above this (%) makes a parameter poorly determined."""
SHOWN = 4
"""Joints or parameters named in one warning line (the rest counted)."""

CODES = (
    "degrees",
    "velocity_scale",
    "acceleration_scale",
    "position_limits",
    "velocity_limits",
    "relative_std",
)
"""The codes of :class:`SanityWarning`."""


class SanityWarning(NamedTuple):
    """One finding of a sanity check: a code of :data:`CODES` and a one-line message."""

    code: str
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"code": self.code, "message": self.message}

    def __str__(self) -> str:
        return self.message


# -- derivatives ---------------------------------------------------------------------------------
def derivative_ratios(t: Array, x: Array, dx: Array, segments: Sequence[tuple[int, int]]) -> Array:
    """Per column, how many times ``dx`` is the time derivative of ``x`` (NaN: not moving).

    The least-squares ratio of ``integral(dx)`` to ``x(end) - x(start)`` over consecutive
    windows of :data:`WINDOW_S` inside every segment (trapezoids on the stamps ``t``), over
    the windows of the columns that move.

    Parameters
    ----------
    t : ndarray, shape (N,)
    x, dx : ndarray, shape (N, n)
    segments : sequence of (int, int)
        Half-open index ranges; no window crosses a boundary.
    """
    n = x.shape[1]
    num, den, noise, count = np.zeros(n), np.zeros(n), [], 0
    for a, b in segments:
        if b - a < 3:
            continue
        ts, xs, ds = t[a:b], np.asarray(x[a:b]), np.asarray(dx[a:b])
        dt = float(np.median(np.diff(ts)))
        step = int(min(max(round(WINDOW_S / dt), 1), b - a - 1))
        area = np.concatenate(
            [np.zeros((1, n)), np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(ts)[:, None], axis=0)]
        )
        idx = np.arange(0, b - a, step)
        change, integral = np.diff(xs[idx], axis=0), np.diff(area[idx], axis=0)
        num += np.einsum("ij,ij->j", integral, change)
        den += np.einsum("ij,ij->j", change, change)
        count += change.shape[0]
        second = xs[2:] - 2 * xs[1:-1] + xs[:-2]
        noise.append(np.median(np.abs(second), axis=0) * 1.4826 / math.sqrt(6.0))
    out = np.full(n, np.nan)
    if count == 0:
        return out
    rms = np.sqrt(den / count)
    sigma = np.max(noise, axis=0)
    moving = (rms > MOVING_FLOOR) & (rms > 10.0 * sigma)
    out[moving] = num[moving] / den[moving]
    return out


def _ratio_text(ratio: float) -> str:
    if abs(ratio) >= 1:
        return f"{ratio:.3g} times"
    return f"1/{1 / ratio:.3g} of"


def _is_degrees(ratio: float) -> bool:
    return any(abs(ratio / factor - 1) < DEGREES_TOLERANCE for factor in (DEGREES, 1 / DEGREES))


def _listed(items: Sequence[str]) -> str:
    more = len(items) - SHOWN
    return ", ".join(items[:SHOWN]) + (f" and {more} more" if more > 0 else "")


def _prefix(name: str | None) -> str:
    return f"{name}: " if name else ""


def _ratio_warnings(
    ratios: Array, joints: Sequence[str], what: str, of: str, code: str, name: str | None
) -> tuple[SanityWarning, ...]:
    """The degrees and the scale findings of per-joint ratios of ``what`` to d/dt ``of``."""
    degrees, scaled = [], []
    for joint, ratio in zip(joints, ratios, strict=True):
        if not np.isfinite(ratio) or RATIO_OK[0] <= ratio <= RATIO_OK[1]:
            continue
        (degrees if _is_degrees(ratio) else scaled).append((joint, float(ratio)))
    out = []
    if degrees:
        ratio = degrees[0][1]
        guess = (
            f"{what} in degrees and {of} in radians?"
            if ratio > 1
            else f"{of} in degrees and {what} in radians?"
        )
        out.append(
            SanityWarning(
                "degrees",
                f"{_prefix(name)}{what} is {_ratio_text(ratio)} d/dt {of} on joints "
                f"{_listed([j for j, _ in degrees])}: {guess} (a factor of {DEGREES:.1f} is "
                "degrees; give the log in radians)",
            )
        )
    if scaled:
        shown = [f"{j} ({r:.3g})" for j, r in scaled]
        sign = " (negative: a sign mismatch)" if any(r < 0 for _, r in scaled) else ""
        out.append(
            SanityWarning(
                code,
                f"{_prefix(name)}{what} disagrees with d/dt {of}: their ratio is far from 1 on "
                f"joints {_listed(shown)}{sign}; a unit or scale mismatch between the columns?",
            )
        )
    return tuple(out)


def check_velocities(log: Any, robot: Any = None, *, name: str | None = None):
    """``dq`` against d/dt ``q``, and ``ddq`` against d/dt ``dq`` when the log has them.

    Parameters
    ----------
    log : Log
    robot : Robot, optional
        Unused (the signature of every log check).
    name : str, optional
        The log's name, at the start of every message.

    Returns
    -------
    tuple of SanityWarning
        Code ``degrees`` for a ratio near 57.3 or 1/57.3, ``velocity_scale`` or
        ``acceleration_scale`` for another ratio outside :data:`RATIO_OK`.
    """
    joints = tuple(log.joint_names)
    ratios = derivative_ratios(log.t, log.q, log.dq, log.segments)
    out = _ratio_warnings(ratios, joints, "dq", "q", "velocity_scale", name)
    if log.ddq is not None:
        ratios = derivative_ratios(log.t, log.dq, log.ddq, log.segments)
        out += _ratio_warnings(ratios, joints, "ddq", "dq", "acceleration_scale", name)
    return out


# -- limits --------------------------------------------------------------------------------------
def _beyond(
    values: Array, lower: Array, upper: Array, margin: Array
) -> tuple[NDArray[np.bool_], Array]:
    """Which columns leave ``[lower - margin, upper + margin]`` and their farthest value."""
    low, high = values.min(axis=0), values.max(axis=0)
    out = (low < lower - margin) | (high > upper + margin)
    far = np.where(high - upper >= lower - low, high, low)
    return out, far


def _inside(values: Array, lower: Array, upper: Array, margin: Array) -> bool:
    return bool(np.all(values >= lower - margin) and np.all(values <= upper + margin))


def _joints(robot: Any, log: Any) -> tuple[NDArray[np.intp], list[Any]]:
    """The log's columns of the robot's joints (all of them, matched by name)."""
    names = list(log.joint_names)
    index = [names.index(j.name) for j in robot.joints if j.name in names]
    return np.array(index, dtype=np.intp), [j for j in robot.joints if j.name in names]


def check_limits(log: Any, robot: Any, *, name: str | None = None) -> tuple[SanityWarning, ...]:
    """Positions outside the robot's limits by more than the margin (one line, or none).

    The margin of a joint is :data:`LIMIT_FRACTION` of its range, at least
    :data:`LIMIT_MARGIN` (rad or m); joints without finite limits are skipped. The line names
    degrees (code ``degrees``) when a revolute joint is more than a turn (2 pi) away from zero
    and the positions divided by 57.3 keep within the limits, ``position_limits`` otherwise.
    """
    columns, joints = _joints(robot, log)
    finite = [i for i, j in enumerate(joints) if np.isfinite(j.lower) and np.isfinite(j.upper)]
    if not finite:
        return ()
    q = np.asarray(log.q)[:, columns[finite]]
    lower = np.array([joints[i].lower for i in finite])
    upper = np.array([joints[i].upper for i in finite])
    minimum = np.array([LIMIT_MARGIN.get(joints[i].kind, 0.0) for i in finite])
    margin = np.maximum(LIMIT_FRACTION * (upper - lower), minimum)
    out, far = _beyond(q, lower, upper, margin)
    if not out.any():
        return ()
    shown = [
        f"{joints[finite[k]].name} reaches {far[k]:.4g} (limits [{lower[k]:.4g}, {upper[k]:.4g}])"
        for k in np.flatnonzero(out)
    ]
    text = (
        f"{_prefix(name)}positions outside the joint limits of {robot.name!r} by more than the "
        f"margin (10 % of the range, at least {LIMIT_MARGIN['revolute']:g} rad): {_listed(shown)}"
    )
    revolute = np.array([joints[i].kind == "revolute" for i in finite])
    hit = out & revolute
    turned = bool(np.any(np.abs(far[hit]) > 2 * math.pi))  # no radians of a limited joint
    if turned and _inside(q[:, hit] / DEGREES, lower[hit], upper[hit], margin[hit]):
        return (SanityWarning("degrees", text + "; in radians they are inside: q in degrees?"),)
    return (SanityWarning("position_limits", text + "; wrong robot, joint order or units?"),)


def check_speeds(log: Any, robot: Any, *, name: str | None = None) -> tuple[SanityWarning, ...]:
    """Velocities above the robot's velocity limits (or :data:`MAX_SPEED`) by more than 10 %.

    Code ``degrees`` when a revolute joint is more than :data:`SPEED_FACTOR` times over its
    limit (or at all over :data:`MAX_SPEED`, without a limit) and the velocities divided by
    57.3 keep within the bounds, ``velocity_limits`` otherwise.
    """
    columns, joints = _joints(robot, log)
    if not joints:
        return ()
    speed = np.abs(np.asarray(log.dq)[:, columns])
    given = np.array([j.velocity for j in joints], dtype=float)
    default = np.array([MAX_SPEED.get(j.kind, np.inf) for j in joints])
    has_limit = np.isfinite(given) & (given > 0)
    bound = np.where(has_limit, given, default) * (1.0 + LIMIT_FRACTION)
    top = speed.max(axis=0)
    out = top > bound
    if not out.any():
        return ()
    shown = [
        f"{joints[k].name} at {top[k]:.4g} ("
        + (f"limit {given[k]:.4g}" if has_limit[k] else f"no limit given, {default[k]:g} assumed")
        + ")"
        for k in np.flatnonzero(out)
    ]
    text = f"{_prefix(name)}joint speeds beyond the velocity limits of {robot.name!r}: " + (
        _listed(shown)
    )
    revolute = np.array([j.kind == "revolute" for j in joints])
    hit = out & revolute
    # far beyond a limit given (not a limit merely exceeded), or beyond what no arm reaches
    far = bool(np.any(top[hit] > np.where(has_limit, SPEED_FACTOR, 1.0)[hit] * bound[hit]))
    if far and np.all(top[hit] / DEGREES <= bound[hit]):
        return (SanityWarning("degrees", text + "; in radians they are inside: dq in degrees?"),)
    return (SanityWarning("velocity_limits", text + "; wrong robot, joint order or units?"),)


def check_log_units(log: Any, robot: Any, *, name: str | None = None) -> tuple[SanityWarning, ...]:
    """Every log check (:func:`check_velocities`, :func:`check_limits`, :func:`check_speeds`).

    Parameters
    ----------
    log : Log
        With the robot's joints (by name; other joints are not checked for limits).
    robot : Robot
    name : str, optional
        The log's name, at the start of every message.
    """
    return (
        check_velocities(log, robot, name=name)
        + check_limits(log, robot, name=name)
        + check_speeds(log, robot, name=name)
    )


def check_logs(
    logs: Sequence[Any], robot: Any, names: Sequence[str] | None = None
) -> tuple[SanityWarning, ...]:
    """:func:`check_log_units` of every log, named by ``names`` (default ``log1``, ... when
    there are several logs, no name for one)."""
    if names is None or len(names) != len(logs):
        names = [f"log{i + 1}" for i in range(len(logs))] if len(logs) > 1 else [None]
    out: tuple[SanityWarning, ...] = ()
    for log, name in zip(logs, names, strict=True):
        out += check_log_units(log, robot, name=name)
    return out


# -- the estimate --------------------------------------------------------------------------------
def check_estimate(
    estimate: Any, *, threshold: float = MAX_RELATIVE_STD
) -> tuple[SanityWarning, ...]:
    """Parameters with a relative standard deviation above ``threshold`` % (one line, or none).

    Known parameters (std 0) and missing standard deviations (NaN: the gradient law) are not
    judged.
    """
    std = np.asarray(estimate.std, dtype=float)
    values = np.asarray(estimate.values, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(std > 0, 100.0 * std / np.abs(values), 0.0)
    bad = np.flatnonzero(np.isfinite(std) & (rel > threshold))
    if bad.size == 0:
        return ()
    bad = bad[np.argsort(-rel[bad], kind="stable")]
    shown = [f"{estimate.names[i]} = {estimate.expressions[i]} ({rel[i]:.3g} %)" for i in bad]
    return (
        SanityWarning(
            "relative_std",
            f"{bad.size} of {values.size} parameters have a relative std above {threshold:g} %: "
            f"{_listed(shown)}; poorly determined, or near zero (units of the log? degrees? "
            "too little excitation?)",
        ),
    )


def emit(found: Iterable[SanityWarning], stacklevel: int = 3) -> None:
    """Issue every record as a :class:`~ident.errors.DataWarning` (``warning: ...`` in the CLI)."""
    for w in found:
        warnings.warn(w.message, DataWarning, stacklevel=stacklevel)


def as_records(items: Iterable[Any]) -> tuple[SanityWarning, ...]:
    """Records from :class:`SanityWarning` s, ``{"code", "message"}`` dicts or pairs."""
    out = []
    for item in items:
        if isinstance(item, dict):
            out.append(SanityWarning(str(item["code"]), str(item["message"])))
        else:
            code, message = item
            out.append(SanityWarning(str(code), str(message)))
    return tuple(out)
