"""Typer options made from the one table of options (:mod:`ident.identification.options`).

``ident identify`` takes the flag, the default and the help of every option from
:data:`~ident.identification.options.OPTIONS`; an option with choices is checked by a callback,
so a word that is not one of them is a usage error (exit 2) that names the likely one:
``--method wlss`` -> ``Invalid value for '--method': ... did you mean 'wls'?``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import typer

from ident.identification.options import OPTION, Option
from ident.suggest import did_you_mean


def choice_check(option: Option, aliases: dict[str, str] | None = None) -> Callable[[Any], Any]:
    """A typer callback: the value when it is one of ``option.choices`` (or an alias, read as
    the word it stands for), else :class:`typer.BadParameter` with the likely word."""
    aliases = aliases or {}

    def check(value: Any) -> Any:
        if value is None or value in option.choices:
            return value
        if value in aliases:
            return aliases[value]
        hint = did_you_mean(value, [*option.choices, *aliases])
        message = f"{value!r} is not one of {', '.join(option.choices)}"
        raise typer.BadParameter(f"{message}; {hint}" if hint else message)

    return check


def table_option(name: str, *, aliases: dict[str, str] | None = None, **kw: Any) -> Any:
    """``typer.Option`` of the table's entry ``name``: its flag, default and help; a callback
    checks the choices (``aliases``: more words the CLI takes, e.g. an old one)."""
    option = OPTION[name]
    if option.cli is None or not option.cli.startswith("--"):
        raise ValueError(f"option {name!r} has no flag of ident identify")
    if option.choices and "callback" not in kw:
        kw["callback"] = choice_check(option, aliases)
    return typer.Option(option.cli_default(), option.cli, help=option.help, **kw)


def table_argument(name: str, **kw: Any) -> Any:
    """``typer.Argument`` of the table's entry ``name`` (the logs)."""
    option = OPTION[name]
    return typer.Argument(option.cli_default(), help=option.help, **kw)
