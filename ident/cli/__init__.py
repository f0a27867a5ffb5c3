"""Command-line interface: ``ident <command>``. Thin: parse, call the library, print."""

from __future__ import annotations

import sys
import warnings

from ident.cli import (  # noqa: F401  (each module registers its commands on `app`)
    compile,
    examples,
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


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one line each on stderr (``warning: ...``), without source lines."""
    print(f"warning: {message}", file=sys.stderr if file is None else file)


def main() -> None:
    """Entry point of the ``ident`` console script."""
    warnings.showwarning = _show_warning
    compile.first_compile_notice(sys.argv[1:])  # one line before numba compiles, if it must
    app()
