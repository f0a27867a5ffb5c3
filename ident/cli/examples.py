"""``ident examples DIR``: the bundled sample logs and their README, written into a folder."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Annotated

import typer

from ident.cli.app import app
from ident.errors import InputError


@app.command("examples")
def examples_command(
    folder: Annotated[
        Path, typer.Argument(help="Folder to write the sample logs into (made if missing).")
    ],
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite files of the same names that differ.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="Print nothing.")] = False,
) -> None:
    """Write the bundled sample logs (ROS 2 bags and CSV files) and their README into FOLDER.

    The logs are the ones the README's commands use: after ``ident examples examples/``, run
    ``ident identify examples/planar3_excitation.mcap --robot planar3 --out estimate.json``.
    """
    from ident.robot import datasets_dir

    source = datasets_dir()
    files = sorted((source / "logs").glob("*.*"))  # the logs and their README.md
    if not files:
        raise InputError(f"no bundled sample logs found in {source / 'logs'}")
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder}: exists and is not a folder")
    targets = [(path, folder / path.name) for path in files]
    clashes = [
        str(target)
        for path, target in targets
        if target.exists() and target.read_bytes() != path.read_bytes()
    ]
    if clashes and not force:
        raise InputError(
            f"{', '.join(clashes[:3])}{' ...' if len(clashes) > 3 else ''}: exists with other "
            "content; use --force to overwrite"
        )
    folder.mkdir(parents=True, exist_ok=True)
    for path, target in targets:
        shutil.copyfile(path, target)
    if not quiet:
        for _, target in targets:
            typer.echo(f"wrote {target} ({target.stat().st_size / 1e3:,.0f} kB)")
