"""``ident feedforward``: the PD+ feedforward table of an estimate along a trajectory."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ident.cli.app import app, read_text_file
from ident.errors import InputError


@app.command()
def feedforward(
    estimate: Path = typer.Argument(
        ..., readable=False, help="Estimate JSON (ident identify --out)."
    ),
    robot: str = typer.Option(
        ..., "--robot", help="planar3, a bundled URDF name, or a .urdf path."
    ),
    trajectory: str = typer.Option(
        "paper",
        help="paper[:REPEATS], quintic:Q0:Q1:DURATION (Q: one value or n comma-separated), "
        "or FILE.csv.",
    ),
    rate: float | None = typer.Option(
        None, min=0.001, help="Sample rate, Hz (default 1000; a CSV keeps its times)."
    ),
    out: Path = typer.Option(..., "--out", readable=False, help="table.csv or table.json."),
) -> None:
    """Write the table t, q_d, dq_d, ddq_d, tau_ff (= M^ ddq_d + C^ dq_d + G^) per joint."""
    from ident import feedforward as ff
    from ident.estimation import Estimate
    from ident.robot import load_robot

    suffix = out.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise InputError(f"--out must end in .csv or .json, got {out.name!r}")
    bot = load_robot(robot)
    text = read_text_file(estimate, "estimate file")
    if not text.strip():
        raise InputError(f"estimate file {estimate}: empty; expected the JSON of ident identify")
    est = Estimate.from_json(text)
    if trajectory.lower().endswith(".csv"):
        t, q, names = ff.read_table_csv(read_text_file(Path(trajectory), "trajectory file"))
        desired = ff.table_trajectory(t, ff.order_table_columns(names, bot, q), rate=rate)
    else:
        desired = ff.parse_trajectory_spec(trajectory, bot.n_joints, rate=rate or 1000.0)
    table = ff.feedforward_table(bot, ff.torque_model_from_estimate(est, bot), desired)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(table.to_csv() if suffix == ".csv" else json.dumps(table.to_dict()))
    typer.echo(
        f"{out}: {table.t.size} samples, {bot.n_joints} joints, {table.parameters['source']}"
    )
