"""ident: inertial parameter identification of fixed-base robots from the base reaction wrench.

The library is pure numerics and file formats; the HTTP service lives in the separate
``ident_service`` package (the repository's ``service/`` folder), which depends on this one and
never the other way round.
"""

from ident._version import __version__ as __version__
