"""``ident predict``: what an estimate predicts a log measured, at the log's stamps, as CSV."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ident.cli import mapping as opts
from ident.cli.app import app, read_text_file
from ident.identification.words import DEFAULT_DERIVATIVE_WINDOW

DERIVATIVE_HELP = (
    "Logs without accelerations: seconds spanned by the local quadratic fits that differentiate "
    "dq on the log's true stamps (zero phase; gain 0.707 at about 0.58/window Hz)."
)

FILTER_HELP = (
    "A filter (butter:ORDER:HZ): predict the model's torques/wrench low-passed by it forward and "
    "backward (no accelerations needed; compare with the measurement low-passed alike)."
)


@app.command()
def predict(
    estimate: Annotated[
        Path, typer.Argument(readable=False, help="Estimate JSON (ident identify).")
    ],
    log: Annotated[
        Path,
        typer.Argument(readable=False, help="Log (.mcap, .csv, rosbag2 folder or its .zip)."),
    ],
    robot: Annotated[
        str | None,
        typer.Option(
            "--robot",
            help="planar3, a bundled URDF or a .urdf (default: the estimate's; another one must "
            "have the same kinematics).",
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", readable=False, help="Where to write the prediction (CSV).")
    ] = ...,
    derivative_window: Annotated[
        float, typer.Option("--derivative-window", min=1e-6, help=DERIVATIVE_HELP)
    ] = DEFAULT_DERIVATIVE_WINDOW,
    filter: Annotated[str | None, typer.Option("--filter", help=FILTER_HELP)] = None,
    columns: opts.Columns = None,
    joint_topic: opts.JointTopic = None,
    wrench_topic: opts.WrenchTopic = None,
    time_source: Annotated[
        str | None,
        typer.Option("--time-source", help="MCAP stamps: header (header.stamp) or log (log time)."),
    ] = None,
    sensor: opts.SensorFile = None,
    sensor_frame: opts.SensorFrame = None,
    gravity: opts.Gravity = None,
) -> None:
    """Write the model's prediction of what LOG measured: CSV with t and the measured names
    (fx..tz on the sensor's measured axes, tau_<joint>), one row per stamp of the log.

    The accelerations are the log's; a log without them has dq differentiated by local
    quadratic least-squares fits on its true stamps (a Savitzky-Golay derivative that takes
    irregular stamps as they are), zero phase so that the prediction is not late. With
    --filter, the prediction low-passed by that filter (zero phase) on the estimate's
    segments and grid (its --resample, --max-gap), interpolated at the stamps.

    The robot, its sensor and gravity, and the log mapping are the estimate's (as recorded by
    identify); --robot, --sensor, --sensor-frame, --gravity and the mapping options given
    override them, and each override is printed.
    """
    from ident.estimation import Estimate
    from ident.identification import predict_measurements
    from ident.identification.prediction import check_estimate
    from ident.ingest import write_table

    est = Estimate.from_json(read_text_file(estimate, "estimate file"))
    rob, overrides = used_robot(est, robot, sensor, sensor_frame, gravity)
    mapping, more = used_mapping(est, log, columns, joint_topic, wrench_topic, time_source)
    for line in overrides + more:
        typer.echo(f"override: {line}")
    check_estimate(est, rob)  # before reading the log
    prediction = predict_measurements(
        est, rob, mapping.read(log, robot=rob), derivative_window=derivative_window, filter=filter
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    write_table(out, *prediction.table())
    typer.echo(
        f"{len(prediction.t)} predicted samples of {', '.join(prediction.names)} written to "
        f"{out} (accelerations: {prediction.accelerations})"
    )


def used_robot(estimate, robot, sensor, sensor_frame, gravity):
    """The robot of an estimate (:func:`~ident.identification.provenance.robot_for_estimate`)
    with the command line's --robot, --sensor, --sensor-frame and --gravity on top."""
    from ident.identification.provenance import robot_for_estimate
    from ident.robot import RobotMount, read_sensor_file

    mount = RobotMount.parse(
        sensor=None if sensor is None else read_sensor_file(sensor),
        sensor_frame=sensor_frame,
        gravity=gravity,
    )
    return robot_for_estimate(estimate, robot, mount)


def used_mapping(estimate, log, columns, joint_topic, wrench_topic, time_source):
    """The log mapping: the estimate's recorded one (what applies to the log's kind) with the
    mapping options given on top; and the override lines."""
    from ident.identification.provenance import mapping_for_log
    from ident.ingest import LogMapping
    from ident.ingest.rosbag2.bag import is_bag

    given = {"columns": columns, "joint_topic": joint_topic, "wrench_topic": wrench_topic,
             "time_source": time_source}  # fmt: skip
    words, overrides = mapping_for_log(estimate, given, bag=is_bag(log))
    return LogMapping.from_words(words), overrides
