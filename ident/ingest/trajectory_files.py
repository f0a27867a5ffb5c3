"""Trajectory files: the CSV that ``ident excite`` writes, and a ROS 2 ``JointTrajectory`` YAML.

CSV layout, one row per sample (the joint columns of the wide log layout of
:mod:`ident.ingest.csv_io`, without a wrench)::

    t, q_<joint>.., dq_<joint>.., ddq_<joint>..

in s, rad (m), rad/s (m/s), rad/s² (m/s²); numbers with 17 significant digits, so reading gives
back the same floats.

The YAML is a ``trajectory_msgs/msg/JointTrajectory`` message (``joint_names``; ``points``
with ``positions``, ``velocities``, ``accelerations`` and ``time_from_start {sec, nanosec}``),
the form ``ros2 topic pub`` takes and a ros2_control ``joint_trajectory_controller`` plays::

    ros2 topic pub --once /joint_trajectory_controller/joint_trajectory \\
        trajectory_msgs/msg/JointTrajectory "$(cat traj.yaml)"
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ident.errors import LogError
from ident.excitation.samples import TrajectorySamples
from ident.ingest.csv.table import CsvTable

KINDS: tuple[str, ...] = ("q", "dq", "ddq")
# libyaml's C emitter and parser when present (about 10x faster on long trajectories)
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def write_trajectory_csv(samples: TrajectorySamples, path: str | os.PathLike) -> None:
    """Write ``t, q_<joint>.., dq_<joint>.., ddq_<joint>..`` (17 significant digits)."""
    header = ["t"] + [f"{kind}_{name}" for kind in KINDS for name in samples.joint_names]
    data = np.column_stack([samples.t, samples.q, samples.dq, samples.ddq])
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")


def read_trajectory_csv(path: str | os.PathLike) -> TrajectorySamples:
    """Read a trajectory CSV (:func:`write_trajectory_csv`'s layout).

    The joints are those of the ``q_<joint>`` columns, in file order; every one needs its
    ``dq_`` and ``ddq_`` column. Other columns are ignored.

    Raises
    ------
    LogError
        On a missing time or joint column, a non-numeric or non-finite field, ragged lines, or
        times that do not increase; the message names the file (and the line).
    """
    table = CsvTable(path)
    t_col = table.find("t")
    names = [c[2:] for c in table.columns if c.startswith("q_") and len(c) > 2]
    if t_col is None or not names:
        raise LogError(
            f"{table.path}: expected columns t, q_<joint>.., dq_<joint>.., ddq_<joint>..; the "
            f"file has {table.columns}"
        )
    wanted = [t_col]
    for kind in KINDS:
        for name in names:
            col = table.find(f"{kind}_{name}")
            if col is None:
                raise LogError(f"{table.path}: joint {name!r} has no column {kind}_{name}")
            wanted.append(col)
    values = table.parse(wanted)
    if not np.all(np.isfinite(values)):
        row, k = np.argwhere(~np.isfinite(values))[0]
        raise LogError(
            f"{table.path}: line {table.line_of(int(row))}, column "
            f"{table.columns[wanted[k]]!r}: expected a finite number"
        )
    t = values[:, 0]
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise LogError(f"{table.path}: times must increase strictly over >= 2 rows")
    n = len(names)
    q, dq, ddq = (values[:, 1 + k * n : 1 + (k + 1) * n] for k in range(3))
    return TrajectorySamples(t, q, dq, ddq, tuple(names))


def _duration(seconds: float) -> dict[str, int]:
    total = round(seconds * 1e9)
    return {"sec": total // 1_000_000_000, "nanosec": total % 1_000_000_000}


def ros2_trajectory(samples: TrajectorySamples, *, lead_in: float = 0.0) -> dict[str, Any]:
    """The ``trajectory_msgs/msg/JointTrajectory`` message of ``samples`` as plain data.

    Parameters
    ----------
    samples : TrajectorySamples
    lead_in : float
        Seconds added to every ``time_from_start`` (>= 0): the time the controller has to
        bring the robot from where it is to the first point. With 0 the first point is at 0
        and the robot must already be at rest there.
    """
    if not lead_in >= 0:
        raise LogError(f"lead-in must be >= 0 s, got {lead_in!r}")
    t = samples.t - samples.t[0] + lead_in
    points = [
        {
            "positions": samples.q[k].tolist(),
            "velocities": samples.dq[k].tolist(),
            "accelerations": samples.ddq[k].tolist(),
            "effort": [],
            "time_from_start": _duration(float(t[k])),
        }
        for k in range(samples.n_samples)
    ]
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(samples.joint_names),
        "points": points,
    }


def write_ros2_trajectory(
    samples: TrajectorySamples, path: str | os.PathLike, *, lead_in: float = 0.0
) -> None:
    """Write :func:`ros2_trajectory` as YAML (one line per array)."""
    text = yaml.dump(
        ros2_trajectory(samples, lead_in=lead_in),
        Dumper=_DUMPER,
        default_flow_style=None,
        sort_keys=False,
    )
    Path(path).write_text(text)


def read_ros2_trajectory(path: str | os.PathLike) -> TrajectorySamples:
    """Read a ``JointTrajectory`` YAML with positions, velocities and accelerations.

    Raises
    ------
    LogError
        If the file is not such a message.
    """
    try:
        data = yaml.load(Path(path).read_text(), Loader=_LOADER)
        names = tuple(data["joint_names"])
        points = data["points"]
        t = [p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in points]
        arrays = [
            np.array([p[key] for p in points], dtype=float)
            for key in ("positions", "velocities", "accelerations")
        ]
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise LogError(
            f"{os.fspath(path)}: not a JointTrajectory YAML with positions, "
            f"velocities and accelerations ({exc})"
        ) from None
    return TrajectorySamples(np.array(t), *arrays, names)


YAML_SUFFIXES: tuple[str, ...] = (".yaml", ".yml")


def is_trajectory_csv(header: list[str]) -> bool:
    """Whether a CSV header is :func:`write_trajectory_csv`'s layout: ``t`` and, for every
    ``q_<joint>`` column, its ``dq_<joint>`` and ``ddq_<joint>``."""
    names = [c[2:] for c in header if c.startswith("q_") and len(c) > 2]
    have = set(header)
    complete = all(f"dq_{n}" in have and f"ddq_{n}" in have for n in names)
    return "t" in have and bool(names) and complete


def read_trajectory(path: str | os.PathLike) -> TrajectorySamples:
    """Any trajectory file ``ident excite`` writes: the CSV (:func:`read_trajectory_csv`) or
    the ``JointTrajectory`` YAML (``.yaml``/``.yml``, :func:`read_ros2_trajectory`), with its
    positions, velocities and accelerations as written."""
    if Path(path).suffix.lower() in YAML_SUFFIXES:
        return read_ros2_trajectory(path)
    return read_trajectory_csv(path)
