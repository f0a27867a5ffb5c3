"""The typer application that every command module registers on.

Errors of the :class:`~ident.errors.IdentError` family become a one-line message on stderr and
exit code 1, never a traceback; usage errors keep click's exit code 2.
"""

from __future__ import annotations

import click
import typer
from rich.console import Console
from typer.core import TyperGroup

from ident.errors import IdentError

err_console = Console(stderr=True)


class IdentError2Click(click.ClickException):
    """An :class:`IdentError` shown the way click shows its own errors."""

    exit_code = 1

    def show(self, file=None) -> None:
        err_console.print(f"[bold red]error:[/] {self.message}", highlight=False, markup=True)


class IdentGroup(TyperGroup):
    """Runs a command and turns an :class:`IdentError` into a clear message and exit 1."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except IdentError as exc:
            raise IdentError2Click(str(exc).replace("[", r"\[")) from None
        except FileNotFoundError as exc:
            raise IdentError2Click(f"file not found: {exc.filename}") from None


app = typer.Typer(
    cls=IdentGroup,
    name="ident",
    help="Identify robot inertial parameters from base force/torque sensor logs.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
