"""``python -m ident.cli``."""

from ident.cli import main

main()
