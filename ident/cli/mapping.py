"""The mapping options of the commands that read logs: columns, topics, time, sensor, gravity.

``ident identify``, ``ident inspect`` and ``ident predict`` take the same options with the
same meanings (the HTTP API and the websocket take them under the same names, with ``_`` for
``-``): the log mapping (:class:`~ident.ingest.mapping.LogMapping`) says where the roles are in
a file; the mount (:class:`~ident.robot.mount.RobotMount`) says how the robot stands on its
sensor.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from ident.ingest.mapping import LogMapping
    from ident.robot import Robot

COLUMNS_HELP = (
    "Which CSV column holds which role: 'q={joint}_pos,dq={joint}_vel,tau={joint}_effort' "
    "({joint}: the URDF joint name; {i}/{j}: its 0/1-based index), plain names for the time and "
    "wrench axes ('t=time,fx=force.x'), or a preset (ur_rtde, rostopic)."
)

Columns = Annotated[str | None, typer.Option("--columns", help=COLUMNS_HELP)]
JointTopic = Annotated[
    str | None,
    typer.Option(
        "--joint-topic",
        help="MCAP topic of the sensor_msgs/msg/JointState messages (default: the only one).",
    ),
]
WrenchTopic = Annotated[
    str | None,
    typer.Option(
        "--wrench-topic",
        help="MCAP topic of the geometry_msgs/msg/WrenchStamped messages (default: the only one; "
        "none: joint data only).",
    ),
]
TimeSource = Annotated[
    str,
    typer.Option("--time-source", help="MCAP stamps: header (header.stamp) or log (log time)."),
]
SensorFile = Annotated[
    Path | None,
    typer.Option(
        "--sensor",
        readable=False,
        help="Sensor description, YAML or JSON: xyz, rpy (pose in the root frame), frame, sign, "
        "axes.",
    ),
]
SensorFrame = Annotated[
    str | None,
    typer.Option(
        "--sensor-frame",
        help="URDF link whose frame is the sensor frame (as a WrenchStamped frame_id names it); "
        "it must be fixed to the robot's root.",
    ),
]
Gravity = Annotated[
    str | None,
    typer.Option("--gravity", help="Gravity in the root frame, 'gx,gy,gz' m/s² (tilted mounts)."),
]


def log_mapping(
    columns: str | None, joint_topic: str | None, wrench_topic: str | None, time_source: str
) -> LogMapping:
    """The :class:`~ident.ingest.mapping.LogMapping` of the command-line options."""
    from ident.ingest import LogMapping

    return LogMapping.parse(
        columns, joint_topic=joint_topic, wrench_topic=wrench_topic, time_source=time_source
    )


def mounted_robot(
    spec: str, sensor: Path | None, sensor_frame: str | None, gravity: str | None
) -> Robot:
    """The robot of ``--robot`` with the ``--sensor``, ``--sensor-frame`` and ``--gravity``."""
    from ident.robot import RobotMount, load_robot, read_sensor_file

    mount = RobotMount.parse(
        sensor=None if sensor is None else read_sensor_file(sensor),
        sensor_frame=sensor_frame,
        gravity=gravity,
    )
    return mount.apply(load_robot(spec))
