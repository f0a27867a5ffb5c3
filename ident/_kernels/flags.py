"""The numba options the compiled kernels of :mod:`ident` share, defined once.

Importing this module (every kernel module does, before its decorators run) also points numba's
on-disk cache at ident's cache folder and listens for its compilations
(:func:`ident._kernels.jit.configure`).
"""

from __future__ import annotations

CHUNK = 512  # samples per parallel work item of the batched kernels

# FMA contraction, sign-of-zero and reciprocal freedom only: NaN and inf keep their meaning, so
# the simulator's divergence checks still see them.
FAST = {"contract", "nsz", "arcp"}

# Reassociation lets the recursive estimators' dot products vectorize; results stay
# deterministic for a given build, so chunked and one-pass runs still agree bit for bit.
FAST_REASSOC = {"reassoc", "contract"}


def _configure_numba() -> None:
    # imported here: the sources of the ahead-of-time extension (build.sources, the modules
    # imported at the top of the kernel modules) stay the kernels and their constants
    from ident._kernels import jit

    jit.configure()


_configure_numba()
