"""The typer application that every command module registers on.

Errors of the :class:`~ident.errors.IdentError` family, and the operating system's errors on
files (unreadable, a directory where a file is expected, a full disk), become a one-line
message on stderr and exit code 1, never a traceback; usage errors (an unknown option, a
missing argument) keep click's exit code 2. File arguments are plain paths checked in the
commands (:func:`read_text_file`), not typer's ``exists=True`` checks, which end in a usage
box and exit 2.
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.text import Text
from typer.core import TyperGroup

from ident.errors import IdentError, InputError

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
        except OSError as exc:  # permissions, a directory for a file, a full disk, ...
            where = f"{exc.filename}: " if exc.filename else ""
            raise _fail(f"{where}{exc.strerror or exc}") from None
        except MemoryError:
            raise _fail("out of memory: the input is too large for this machine") from None


def read_text_file(path: Path, what: str) -> str:
    """The UTF-8 text of a file argument, or an :class:`InputError` saying why not."""
    if not path.exists():
        raise InputError(f"{what} {path}: no such file")
    if path.is_dir():
        raise InputError(f"{what} {path}: is a directory, expected a file")
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {path}: not UTF-8 text ({exc.reason})") from None


app = typer.Typer(
    cls=IdentGroup,
    name="ident",
    help="Identify robot inertial parameters from base force/torque sensor logs.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)


def _print_version(value: bool) -> None:
    if value:
        from ident import __version__

        typer.echo(f"ident {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    version: bool = typer.Option(
        False,
        "--version",
        help="Print the version and exit.",
        callback=_print_version,
        is_eager=True,
    ),
) -> None:
    """Identify robot inertial parameters from base force/torque sensor logs."""
