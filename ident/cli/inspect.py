"""CLI commands (to be filled in by its owner)."""

from ident.cli.app import app  # noqa: F401
