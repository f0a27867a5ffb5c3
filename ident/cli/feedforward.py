"""``ident feedforward``: the PD+ feedforward table of an estimate along a trajectory."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ident.cli import mapping as opts
from ident.cli.app import app, read_text_file
from ident.errors import InputError

TRAJECTORY_HELP = (
    "paper[:REPEATS], quintic:Q0:Q1:DURATION (Q: one value or n comma-separated), a trajectory "
    "file of ident excite (traj.csv with q_, dq_, ddq_ per joint, or traj.yaml: used as "
    "written), or a CSV of t and the joint positions (differentiated by a quintic spline)."
)


@app.command()
def feedforward(
    estimate: Path = typer.Argument(
        ..., readable=False, help="Estimate JSON (ident identify --out)."
    ),
    robot: str | None = typer.Option(
        None,
        "--robot",
        help="planar3, a bundled URDF name, or a .urdf path (default: the estimate's; another "
        "one must have the same kinematics).",
    ),
    trajectory: str = typer.Option("paper", help=TRAJECTORY_HELP),
    rate: float | None = typer.Option(
        None, min=0.001, help="Sample rate, Hz (default 1000; a file keeps its times)."
    ),
    out: Path = typer.Option(..., "--out", readable=False, help="table.csv or table.json."),
    sensor: opts.SensorFile = None,
    sensor_frame: opts.SensorFrame = None,
    gravity: opts.Gravity = None,
) -> None:
    """Write the table t, q_d, dq_d, ddq_d, tau_ff (= M^ ddq_d + C^ dq_d + G^) per joint.

    The robot, its sensor and gravity are the estimate's (as recorded by identify); --robot,
    --sensor, --sensor-frame and --gravity override them, and each override is printed.
    """
    from ident import feedforward as ff
    from ident.cli.predict import used_robot
    from ident.estimation import Estimate

    suffix = out.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise InputError(f"--out must end in .csv or .json, got {out.name!r}")
    text = read_text_file(estimate, "estimate file")
    if not text.strip():
        raise InputError(f"estimate file {estimate}: empty; expected the JSON of ident identify")
    est = Estimate.from_json(text)
    bot, overrides = used_robot(est, robot, sensor, sensor_frame, gravity)
    for line in overrides:
        typer.echo(f"override: {line}")
    desired = _desired(trajectory, bot, rate)
    table = ff.feedforward_table(bot, ff.torque_model_from_estimate(est, bot), desired)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(table.to_csv() if suffix == ".csv" else json.dumps(table.to_dict()))
    typer.echo(
        f"{out}: {table.t.size} samples, {bot.n_joints} joints, {table.parameters['source']}"
    )


def _desired(trajectory: str, robot, rate: float | None):
    """The desired motion of --trajectory: a spec, a trajectory file, or a positions table."""
    from ident import feedforward as ff
    from ident.ingest.trajectory_files import YAML_SUFFIXES

    if Path(trajectory).suffix.lower() not in (".csv", *YAML_SUFFIXES):
        return ff.parse_trajectory_spec(trajectory, robot.n_joints, rate=rate or 1000.0)
    read_text_file(Path(trajectory), "trajectory file")  # a clear message for a bad path
    return ff.trajectory_from_file(trajectory, robot, rate=rate)  # excite's files as written
