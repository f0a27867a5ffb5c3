"""ident: inertial parameter identification of fixed-base robots from the base reaction wrench.

The library is pure numerics and file formats; the HTTP service lives in the separate
``service`` package, which depends on this one and never the other way round.
"""

__version__ = "0.1.0"
