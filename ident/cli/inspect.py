"""``ident inspect FILE``: what a log file holds (topics or columns, types, counts, rates, gaps)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from ident.cli import mapping as opts
from ident.cli.app import app

console = Console()


def _num(value: Any, fmt: str = ".4g") -> str:
    if value is None:
        return "-"
    return format(value, fmt) if isinstance(value, float) else str(value)


def _gaps(info: dict[str, Any]) -> str:
    gaps = info.get("gaps")
    if not gaps or not gaps["count"]:
        return "0"
    return f"{gaps['count']} (longest {gaps['longest_s']:.3g} s)"


def _print_mcap(summary: dict[str, Any]) -> None:
    kind = "MCAP"
    if summary["format"] == "rosbag2":
        n = len(summary["files"])
        kind = f"rosbag2 ({summary['storage']} storage, {n} file{'s' if n != 1 else ''})"
    console.print(
        f"[bold]{summary['path']}[/]: {kind}, profile {summary['profile'] or '-'!r}, written by "
        f"{summary['library'] or '-'}, {summary['messages']} messages over "
        f"{summary['duration_s']:.3f} s" + ("" if summary["complete"] else " [red](no footer)[/]"),
        highlight=False,
    )
    table = Table()
    for column in (
        "topic",
        "type",
        "encoding",
        "messages",
        "rate Hz",
        "duration s",
        "gaps",
        "role",
    ):
        table.add_column(column, overflow="fold")
    for t in summary["topics"]:
        table.add_row(
            t["topic"],
            t["type"] or "-",
            f"{t['message_encoding']} / {t['schema_encoding'] or '-'}",
            str(t["count"]),
            _num(t.get("rate_hz")),
            _num(t.get("duration_s"), ".3f"),
            _gaps(t),
            t["role"] or "-",
        )
    console.print(table)
    roles = summary["roles"]
    if roles["joint_topic"] is None:
        console.print(
            f"[yellow]not readable as a log:[/] {roles['problem']} (a log needs a "
            "sensor_msgs/msg/JointState topic, and a geometry_msgs/msg/WrenchStamped topic for "
            "the wrench)",
            highlight=False,
        )
        return
    wrench = roles["wrench_topic"] or roles["note"] or "-"
    frame = f" (frame_id {roles['wrench_frame_id']!r})" if roles.get("wrench_frame_id") else ""
    console.print(
        f"roles: joints {roles['joint_topic']}, wrench {wrench}{frame}, stamps from "
        f"{roles['time_source']}" + (f"\n[yellow]problem:[/] {roles['problem']}"
                                      if roles["problem"] else ""),
        highlight=False,
    )  # fmt: skip


def _print_csv(summary: dict[str, Any]) -> None:
    console.print(
        f"[bold]{summary['path']}[/]: CSV, {summary['rows']} rows, layout {summary['layout']}",
        highlight=False,
    )
    table = Table(show_header=False)
    table.add_column("field")
    table.add_column("value", overflow="fold")
    table.add_row("columns", ", ".join(summary["columns"]))
    table.add_row("time column", summary["time_column"] or "-")
    table.add_row("joints", ", ".join(summary["joint_names"]) or "-")
    table.add_row(
        "joint columns", ", ".join(f"{k}: {v}" for k, v in summary["joint_columns"].items()) or "-"
    )
    table.add_row("axes", ", ".join(summary["axes"]) or "-")
    table.add_row("rate Hz", _num(summary.get("rate_hz")))
    table.add_row("duration s", _num(summary.get("duration_s"), ".3f"))
    table.add_row("gaps", _gaps(summary))
    console.print(table)
    roles = Table(title="roles", show_header=True)
    roles.add_column("role")
    roles.add_column("columns", overflow="fold")
    for role, columns in summary["roles"].items():
        shown = ", ".join(columns) if isinstance(columns, list) else columns or "-"
        roles.add_row(role, shown)
    console.print(roles)


@app.command()
def inspect(
    file: Annotated[
        Path,
        typer.Argument(
            readable=False, help="A .mcap bag, a rosbag2 folder (or its .zip) or a .csv log."
        ),
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    robot: Annotated[
        str | None,
        typer.Option(
            "--robot",
            help="Take only this robot's joints (a CSV's named columns), and check the log "
            "against it: units (degrees), joint limits, dq against d/dt q.",
        ),
    ] = None,
    columns: opts.Columns = None,
    joint_topic: opts.JointTopic = None,
    wrench_topic: opts.WrenchTopic = None,
    time_source: opts.TimeSource = "header",
) -> None:
    """Summarize a log file: topics or columns, message types, counts, rates, duration, gaps,
    and which columns or topics hold which role under the mapping options.

    ROS 2 bags are read as ROS 2 writes them: an .mcap or .db3 file, or a rosbag2 folder
    through its metadata.yaml (MCAP or sqlite3 storage, split into several files or not), or
    a .zip of such a folder.
    """
    from ident.ingest import inspect_file  # numpy, numba: not for --help
    from ident.robot import load_robot

    mapping = opts.log_mapping(columns, joint_topic, wrench_topic, time_source)
    rob = None if robot is None else load_robot(robot)
    summary = inspect_file(file, mapping, robot=rob)
    found = None if rob is None else _log_checks(file, mapping, rob)
    if found is not None:
        summary["warnings"] = [w.to_dict() for w in found]
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    elif summary["format"] != "csv":
        _print_mcap(summary)
    else:
        _print_csv(summary)
    for w in found or ():
        typer.echo(f"warning: {w.message}", err=True)


def _log_checks(file: Path, mapping, robot) -> tuple | None:
    """The sanity checks of the log as ``identify --robot`` reads it (None: it does not read;
    the summary says why)."""
    import warnings

    from ident.errors import IdentError
    from ident.identification.sanity import check_log_units

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # what reading repairs is not what is checked here
            log = mapping.read(file, robot=robot)
    except (IdentError, OSError):
        return None
    return check_log_units(log, robot, name=str(file))
