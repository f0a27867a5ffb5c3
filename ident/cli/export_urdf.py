"""``ident export-urdf``: a physically consistent estimate written into a copy of the URDF."""

from __future__ import annotations

from pathlib import Path

import typer

from ident.cli.app import app, read_text_file
from ident.errors import InputError, RobotError


def urdf_path(spec: str) -> Path:
    """The URDF file of a robot spec: a ``.urdf`` path or a bundled URDF's name."""
    from ident.robot import bundled_urdfs

    path = Path(spec)
    if path.suffix.lower() == ".urdf":
        if not path.is_file():
            raise RobotError(f"URDF file {spec!r} does not exist")
        return path
    bundled = bundled_urdfs()
    if spec in bundled:
        return bundled[spec]
    raise RobotError(
        f"export-urdf needs a URDF: {spec!r} is neither a .urdf path nor a bundled URDF "
        f"({', '.join(bundled) or 'none'})"
    )


@app.command("export-urdf")
def export_urdf_command(
    estimate: Path = typer.Argument(
        ..., readable=False, help="Estimate JSON made with --physical."
    ),
    robot: str | None = typer.Option(
        None,
        help="The robot's URDF: a bundled name or a .urdf path (default: the estimate's; another "
        "one must have the same kinematics).",
    ),
    out: Path = typer.Option(
        ..., readable=False, help="The URDF to write (a copy with identified inertials)."
    ),
    payload: bool = typer.Option(
        None,
        "--payload/--no-payload",
        help="Write the last link's identified difference as a payload link "
        "(default: when links 1..n-1 are all known).",
    ),
    payload_link: str = typer.Option("payload", help="Name of the payload link."),
    payload_parent: str = typer.Option(
        None, help="Link the payload is fixed to (default: the last joint's link)."
    ),
    prior: str = typer.Option(
        "urdf",
        help="urdf: the directions the data leave free (the null space of the base parameters) "
        "take the URDF's values; none: the solver's.",
    ),
    quiet: bool = typer.Option(False, help="Print only the output path."),
) -> None:
    """Write the identified standard parameters into the <inertial>s of a copy of the URDF.

    The directions of the standard parameters the data do not determine are filled from the
    URDF (--prior urdf, the default: the base parameters stay those identified); the summary
    says how many, and each link's exported mass next to the URDF's.
    """
    from ident.estimation.estimate import Estimate
    from ident.identification.provenance import check_robot, recorded_spec
    from ident.report.urdf import PRIORS, PayloadOptions, export_urdf
    from ident.robot import load_robot

    if prior not in PRIORS:
        raise InputError(f"--prior must be one of {', '.join(PRIORS)}, got {prior!r}")
    est = Estimate.from_json(read_text_file(estimate, "estimate file"))
    spec = robot if robot is not None else recorded_spec(est)
    if spec is None:
        raise InputError("the estimate does not record its robot: give its URDF with --robot")
    source = urdf_path(spec)
    if out.resolve() == source.resolve():
        raise InputError(f"--out {out} is the robot's own URDF; write a copy elsewhere")
    if est.provenance:
        check_robot(est, load_robot(source), given=spec)
    result = export_urdf(
        est,
        source,
        payload=PayloadOptions(enabled=payload, link=payload_link, parent=payload_parent),
        prior=prior,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(result.text)
    if not quiet:
        for line in result.summary_lines():
            typer.echo(line)
    typer.echo(f"URDF written to {out}")
