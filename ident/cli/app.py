"""The typer application that every command module registers on.

Errors of the :class:`~ident.errors.IdentError` family become a one-line message on stderr and
exit code 1, never a traceback; usage errors keep click's exit code 2.
"""

from __future__ import annotations

import typer
from rich.console import Console
from rich.text import Text
from typer.core import TyperGroup

from ident.errors import IdentError

err_console = Console(stderr=True)


def _fail(message: str) -> typer.Exit:
    # one physical line, however long (no wrapping at the terminal width), for scripts
    err_console.print(
        Text("error: ", style="bold red") + Text(message), highlight=False, soft_wrap=True
    )
    return typer.Exit(code=1)


class IdentGroup(TyperGroup):
    """Runs a command and turns an :class:`IdentError` into a clear message and exit 1."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except IdentError as exc:
            raise _fail(str(exc)) from None
        except FileNotFoundError as exc:
            raise _fail(f"file not found: {exc.filename}") from None


app = typer.Typer(
    cls=IdentGroup,
    name="ident",
    help="Identify robot inertial parameters from base force/torque sensor logs.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
