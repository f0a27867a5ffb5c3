"""``ident robots`` and ``ident baseparams``."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table

from ident.cli.app import app
from ident.errors import InputError

if TYPE_CHECKING:
    from ident.robot import Robot

console = Console()


def parse_known(robot: Robot, items: list[str] | None) -> dict[str, float]:
    """Known standard parameters from ``NAME=VALUE`` items, on top of the robot's defaults.

    A name without a link number (``my=0``) applies to every link; ``none`` clears the
    robot's defaults.
    """
    from ident.params import LINK_PARAM_NAMES

    known = dict(robot.known)
    for item in items or []:
        if item.strip().lower() == "none":
            known = {}
            continue
        name, sep, value = item.partition("=")
        if not sep:
            raise InputError(f"--known takes NAME=VALUE (e.g. my=0 or Izz2=0.3), got {item!r}")
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"--known {item!r}: {value!r} is not a number") from None
        name = name.strip()
        if name in LINK_PARAM_NAMES:
            for link in range(1, robot.n_joints + 1):
                known[f"{name}{link}"] = number
        else:
            robot.param_index(name)  # raises ParameterError for unknown names
            known[name] = number
    return known


@app.command("robots")
def robots_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """List the built-in robots and the bundled URDFs."""
    from ident.robot import BUILTIN_ROBOTS, bundled_urdfs, load_robot

    entries = []
    for name in BUILTIN_ROBOTS:
        entries.append((name, "built-in", load_robot(name)))
    for name, path in bundled_urdfs().items():
        if name in BUILTIN_ROBOTS:  # the built-in of the same name is what --robot NAME loads
            continue
        entries.append((name, str(path), load_robot(path)))
    rows = [
        {
            "name": name,
            "source": source,
            "joints": robot.n_joints,
            "kinds": "".join("P" if j.kind == "prismatic" else "R" for j in robot.joints),
            "axes": ",".join(robot.sensor.axes),
            "nominal": robot.nominal is not None,
        }
        for name, source, robot in entries
    ]
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    table = Table(title="robots")
    for column in ("name", "joints", "kinds", "axes", "source"):
        table.add_column(column)
    for row in rows:
        table.add_row(row["name"], str(row["joints"]), row["kinds"], row["axes"], row["source"])
    console.print(table)


@app.command("baseparams")
def baseparams_command(
    robot: Annotated[str, typer.Option(help="Built-in name (planar3), bundled URDF or FILE.urdf.")],
    model: Annotated[
        str, typer.Option(help="wrench, torque, combined or gravity (static postures).")
    ] = "wrench",
    axes: Annotated[
        str | None,
        typer.Option(help="Measured wrench axes, e.g. fx,fy,tz (default: the sensor's)."),
    ] = None,
    known: Annotated[
        list[str] | None,
        typer.Option(
            help="Known standard parameters NAME=VALUE (my=0: every link); 'none' clears."
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Print the base parameters of a robot: name = expression, value where nominal is known."""
    from ident.baseparams import ALL_MODELS, base_parameters, deduce
    from ident.robot import load_robot

    if model not in ALL_MODELS:
        raise InputError(f"--model must be one of {', '.join(ALL_MODELS)}, got {model!r}")
    described = load_robot(robot)
    axis_list = None if axes is None else [a.strip().lower() for a in axes.split(",") if a.strip()]
    known_map = parse_known(described, known)
    bp = base_parameters(described, model, axes=axis_list, known=known_map)
    rows = bp.table(described.nominal)
    relation = None
    if model == "wrench":
        torque = base_parameters(described, "torque", known=known_map)
        t_matrix, residual = deduce(torque, bp)
        relation = {
            "torque_from_wrench": t_matrix.tolist(),
            "residual": residual,
            "deducible": residual < 1e-8,
        }
    if as_json:
        payload = {
            "robot": described.name,
            "model": model,
            "axes": list(bp.axes),
            "known": {described.param_names[c]: v for c, v in bp.known.items()},
            "n_base": bp.n_base,
            "parameters": rows,
            "unidentifiable": list(bp.unidentifiable),
        }
        if relation is not None:
            payload["relation"] = relation
        typer.echo(json.dumps(payload, indent=2))
        return
    axes_text = ",".join(bp.axes) if bp.axes else "joint torques"
    table = Table(
        title=f"{described.name}: {bp.n_base} base parameters ({model} model, {axes_text})"
    )
    table.add_column("#", justify="right")
    table.add_column("base parameter")
    table.add_column("value", justify="right")
    for row in rows:
        value = "" if row["value"] is None else f"{row['value']:.6g}"
        table.add_row(
            f"beta{row['index']}" if model != "torque" else f"alpha{row['index']}",
            row["name"],
            value,
        )
    console.print(table)
    if relation is not None:
        verdict = "yes" if relation["deducible"] else "no"
        console.print(
            f"torque-model parameters deducible from these: {verdict} "
            f"(alpha = T beta, relative residual {relation['residual']:.1e})"
        )
