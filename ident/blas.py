"""One BLAS thread for small dense algebra.

On a machine with few cores shared with other work, OpenBLAS's spinning threads make the
small factorizations of ident (SVDs and QRs of p x p factors, p ~ 50; the least squares of the
base parameters, ~2000 x 50) 100-400 times slower than one thread, with the same result to the
last bit. The large work of ident (regressor rows, accumulation) is in compiled kernels with
their own threads, so no BLAS call gains from more than one thread.
"""

from __future__ import annotations

from contextlib import AbstractContextManager

import scipy.linalg  # noqa: F401  (its OpenBLAS must be loaded when the libraries are scanned)
from threadpoolctl import ThreadpoolController

_CONTROLLER: list[ThreadpoolController] = []


def one_blas_thread() -> AbstractContextManager:
    """A context in which BLAS (numpy's and scipy's) runs on one thread.

    The libraries are scanned once per process (about 10 ms), at the first call; entering and
    leaving the context costs about 40 us.
    """
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")
