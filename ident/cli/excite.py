"""``ident excite``: design an exciting trajectory inside the robot's limits and write it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from ident.cli.app import app
from ident.cli.simulate import _floats
from ident.errors import InputError

if TYPE_CHECKING:
    import numpy as np

FORMATS = ("csv", "ros2")
console = Console(stderr=True)


def _one_or_many(text: str | None, what: str) -> float | tuple[float, ...] | None:
    values = _floats(text, what)
    if not values:
        return None
    return values[0] if len(values) == 1 else tuple(values)


@app.command("excite")
def excite_command(
    robot: str = typer.Option(..., help="planar3, a bundled URDF name, or a .urdf path."),
    model: str = typer.Option("wrench", help="wrench | torque | combined."),
    duration: float = typer.Option(10.0, help="Length of the run, s (whole periods)."),
    period: float = typer.Option(None, help="Fundamental period, s (default: the duration)."),
    harmonics: int = typer.Option(5, help="Harmonics per joint (>= 2)."),
    limits_scale: float = typer.Option(0.9, help="Fraction of every limit to use, (0, 1]."),
    max_acc: str = typer.Option(
        None, help="Acceleration limit, rad/s²: one value or one per joint."
    ),
    start: str = typer.Option(
        None, help="Start/end posture, rad, one per joint (default: optimized)."
    ),
    seed: int = typer.Option(0, help="Seed of the random start."),
    iterations: int = typer.Option(100, help="Optimizer iterations at most."),
    evaluations: int = typer.Option(300, help="Criterion evaluations at most."),
    criterion_rate: float = typer.Option(100.0, help="Rate of the criterion's time grid, Hz."),
    rate: float = typer.Option(1000.0, help="Rate of the written trajectory, Hz."),
    format: str = typer.Option("csv", "--format", help="csv | ros2 (JointTrajectory YAML)."),
    lead_in: float = typer.Option(0.0, help="ros2: seconds before the first point."),
    out: Path = typer.Option(
        ..., readable=False, help="Trajectory file to write (traj.csv or traj.yaml)."
    ),
    quiet: bool = typer.Option(False, help="No progress bar or summary."),
) -> None:
    """Optimize a rest-to-rest Fourier trajectory for the identifiability of the base parameters.

    Writes the trajectory (t, q_, dq_, ddq_ per joint at --rate) and a JSON summary beside it
    (OUT with suffix .json): the criteria of the random start and of the result.
    """
    from ident.baseparams import MODELS
    from ident.excitation import DesignOptions, design_excitation, sample_trajectory
    from ident.ingest.trajectory_files import write_ros2_trajectory, write_trajectory_csv
    from ident.robot import load_robot

    if model not in MODELS:
        raise InputError(f"--model must be one of {', '.join(MODELS)}, got {model!r}")
    if format not in FORMATS:
        raise InputError(f"--format must be one of {', '.join(FORMATS)}, got {format!r}")
    summary_path = out.with_suffix(".json")
    if summary_path == out:
        raise InputError(f"--out {out} would be overwritten by the JSON summary; use .csv/.yaml")
    rob = load_robot(robot)
    start_posture = _floats(start, "--start") or None
    options = DesignOptions(
        duration=duration,
        period=period,
        harmonics=harmonics,
        limits_scale=limits_scale,
        max_acceleration=_one_or_many(max_acc, "--max-acc"),
        start=None if start_posture is None else tuple(start_posture),
        seed=seed,
        max_iterations=iterations,
        max_evaluations=evaluations,
        criterion_rate=criterion_rate,
        check_rate=rate,
    )
    with Progress(
        TextColumn("[bold]excite[/]"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} iterations, criterion {task.fields[f]}"),
        TimeElapsedColumn(),
        console=console,
        disable=quiet or not console.is_terminal,
        transient=True,
    ) as bar:
        task = bar.add_task("excite", total=iterations, f="-")
        design = design_excitation(
            rob,
            model,
            options,
            progress=lambda i, _n, f: bar.update(task, completed=i, f=f"{f:.4f}"),
        )
    samples = sample_trajectory(design.trajectory, rob.joint_names, rate=rate)
    out.parent.mkdir(parents=True, exist_ok=True)
    if format == "csv":
        write_trajectory_csv(samples, out)
    else:
        write_ros2_trajectory(samples, out, lead_in=lead_in)
    usage = design.limits.peak_ratios(samples.q, samples.dq, samples.ddq)
    summary = design.summary()
    summary["trajectory"] = {"path": str(out), "format": format, "rate": rate}
    summary["limit_usage"] = {k: v.tolist() for k, v in usage.items()}
    summary_path.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    if not quiet:
        _print_summary(design, usage)
    typer.echo(
        f"trajectory written to {out} ({samples.n_samples} samples), summary to {summary_path}"
    )


def _print_summary(design, usage: dict[str, np.ndarray]) -> None:
    import numpy as np

    table = Table(
        title=f"{design.robot_name}: {design.model} model, {design.n_base} base parameters, "
        f"{design.options.duration:g} s, {design.options.harmonics} harmonics"
    )
    for column in ("", "condition number", "-log det / b"):
        table.add_column(column, justify="right")
    table.add_row("random start", f"{design.before.condition:.4g}", f"{design.before.log_det:.4f}")
    table.add_row("optimized", f"{design.after.condition:.4g}", f"{design.after.log_det:.4f}")
    out = Console()
    out.print(table)
    out.print(
        f"condition number {design.improvement:.2f}x smaller ({design.iterations} iterations, "
        f"{design.evaluations} evaluations: {design.message})"
    )
    peaks = ", ".join(
        f"{kind} {100 * float(np.nanmax(np.where(np.isfinite(v), v, np.nan))):.0f} %"
        for kind, v in usage.items()
        if np.any(np.isfinite(v) & (v > 0))
    )
    out.print(f"largest use of the (scaled) limits: {peaks}")
