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

from ident.cli.options import choice_check
from ident.identification.options import OPTION

if TYPE_CHECKING:
    from ident.ingest.mapping import LogMapping
    from ident.robot import Robot

COLUMNS_HELP = OPTION["columns"].help

Columns = Annotated[str | None, typer.Option("--columns", help=COLUMNS_HELP)]
JointTopic = Annotated[
    str | None,
    typer.Option("--joint-topic", help=OPTION["joint_topic"].help),
]
WrenchTopic = Annotated[
    str | None,
    typer.Option("--wrench-topic", help=OPTION["wrench_topic"].help),
]
TimeSource = Annotated[
    str,
    typer.Option(
        "--time-source",
        help=OPTION["time_source"].help,
        callback=choice_check(OPTION["time_source"]),
    ),
]
SensorFile = Annotated[
    Path | None,
    typer.Option("--sensor", readable=False, help=OPTION["sensor"].help),
]
SensorFrame = Annotated[
    str | None,
    typer.Option("--sensor-frame", help=OPTION["sensor_frame"].help),
]
Gravity = Annotated[
    str | None,
    typer.Option("--gravity", help=OPTION["gravity"].help),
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
