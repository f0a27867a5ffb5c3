"""One BLAS thread for small dense algebra.

On a machine with few cores shared with other work, OpenBLAS's spinning threads make the
small factorizations of ident (SVDs and QRs of p x p factors, p ~ 50; the least squares of the
base parameters, ~2000 x 50) 100-400 times slower than one thread, with the same result to the
last bit. The large work of ident (regressor rows, accumulation) is in compiled kernels with
their own threads, so no BLAS call gains from more than one thread.
"""

from __future__ import annotations

import sys
from contextlib import AbstractContextManager

from threadpoolctl import ThreadpoolController

#: the controllers of the BLAS libraries loaded, by whether scipy.linalg (which brings its own
#: OpenBLAS) was imported when they were made
_CONTROLLER: dict[bool, ThreadpoolController] = {}


def one_blas_thread() -> AbstractContextManager:
    """A context in which BLAS (numpy's and scipy's) runs on one thread.

    The libraries are scanned at the first call (about 10 ms), and once more at the first call
    after scipy.linalg is imported; entering and leaving the context costs about 40 us.
    """
    with_scipy = "scipy.linalg" in sys.modules
    if with_scipy not in _CONTROLLER:
        _CONTROLLER[with_scipy] = ThreadpoolController()
    return _CONTROLLER[with_scipy].limit(limits=1, user_api="blas")
