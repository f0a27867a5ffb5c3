"""Acceleration-free regressor equations by filtering (the paper's ref. [14]).

For any stable, strictly proper linear filter ``L`` applied to every signal, the base-wrench
model ``F = G pi - dH/dt pi`` becomes::

    L[F] = L[G] pi - (s L)[H] pi

which needs only ``q`` and ``dq``. ``L`` and ``s L`` are discretized by the same bilinear
(Tustin) transform, so the discrete identity holds to O(dt²). Two filters are offered: the
first-order ``L = lam / (s + lam)`` and a Butterworth low-pass of any order.

Causal filtering carries its state explicitly (like :func:`scipy.signal.sosfilt`'s ``zi``):
processing a log in chunks gives exactly the one-shot result. The zero-phase form filters
forward with ``L`` (``s L`` for ``H``) and then backward with ``L`` on both sides, which
preserves the identity and has no phase lag; it is for offline use.

Modules
-------
- :mod:`ident.filtering.design`: filter specifications, their bilinear discretization.
- :mod:`ident.filtering.bilinear`: ``L[F] = L[G] pi - (sL)[H] pi`` with ``L`` and ``s L``
  from the same bilinear transform (O(dt²)).
- :mod:`ident.filtering.central`: ``L`` applied to ``F``, ``G`` and a five-point central
  derivative of ``H`` (O(dt⁴), two samples late); what :mod:`ident.identification` uses.
- :mod:`ident.filtering.derivative`: a zero-phase derivative on true (irregular) stamps by
  local polynomial fits (Savitzky-Golay without the uniform step), for predictions.
"""

from ident.filtering.bilinear import FilterState, filtered_regressor, zero_phase_regressor
from ident.filtering.central import DELAY, RowFilterState, filtered_rows, zero_phase_rows
from ident.filtering.derivative import local_polynomial_derivative, window_samples
from ident.filtering.design import (
    Butterworth,
    FilterPair,
    FilterSpec,
    FirstOrder,
    backward,
    design,
    parse_filter,
    sosfilt,
    steady_zi,
    transient_samples,
)

__all__ = [
    "DELAY",
    "Butterworth",
    "FilterPair",
    "FilterSpec",
    "FilterState",
    "FirstOrder",
    "RowFilterState",
    "backward",
    "design",
    "filtered_regressor",
    "filtered_rows",
    "local_polynomial_derivative",
    "parse_filter",
    "sosfilt",
    "steady_zi",
    "transient_samples",
    "window_samples",
    "zero_phase_regressor",
    "zero_phase_rows",
]
