"""Command-line interface: ``ident <command>``. Thin: parse, call the library, print."""

from __future__ import annotations

from ident.cli import (  # noqa: F401  (each module registers its commands on `app`)
    excite,
    export_urdf,
    feedforward,
    identify,
    inspect,
    predict,
    robots,
    serve,
    simulate,
)
from ident.cli.app import app


def main() -> None:
    """Entry point of the ``ident`` console script."""
    app()
