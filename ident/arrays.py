"""Argument checks the numerics share: one value per entry from a scalar or a sequence."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError


def per_entry(value: ArrayLike | float, size: int, what: str) -> NDArray[np.float64]:
    """``value`` as ``size`` floats: a scalar repeated, or a sequence of exactly ``size``.

    Parameters
    ----------
    value : float or array_like, shape (size,)
    size : int
    what : str
        The argument's name for the error message.

    Returns
    -------
    ndarray, shape (size,)
        A new array (never a view of ``value``).

    Raises
    ------
    InputError
        On another shape or a non-finite entry.

    Examples
    --------
    >>> per_entry(0.5, 3, "masses")
    array([0.5, 0.5, 0.5])
    """
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        got = arr.shape[0] if arr.ndim == 1 else arr.shape
        raise InputError(f"{what} must be a scalar or have {size} entries, got {got}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} must be finite, got {value!r}")
    return arr
