"""``python -m ident``: the ``ident`` command line."""

from ident.cli import main

main()
