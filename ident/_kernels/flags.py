"""The numba options the compiled kernels of :mod:`ident` share, defined once."""

from __future__ import annotations

CHUNK = 512  # samples per parallel work item of the batched kernels

# FMA contraction, sign-of-zero and reciprocal freedom only: NaN and inf keep their meaning, so
# the simulator's divergence checks still see them.
FAST = {"contract", "nsz", "arcp"}

# Reassociation lets the recursive estimators' dot products vectorize; results stay
# deterministic for a given build, so chunked and one-pass runs still agree bit for bit.
FAST_REASSOC = {"reassoc", "contract"}
