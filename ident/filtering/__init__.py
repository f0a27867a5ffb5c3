"""Acceleration-free regressor equations by filtering (the paper's ref. [14]).

For any stable, strictly proper linear filter ``L`` applied to every signal, the base-wrench
model ``F = G pi - dH/dt pi`` becomes::

    L[F] = L[G] pi - (s L)[H] pi

which needs only ``q`` and ``dq``. Two filters are offered, both discretized by the bilinear
(Tustin) transform: the first-order ``L = lam / (s + lam)`` and a Butterworth low-pass of any
order.

Causal filtering carries its state explicitly (like :func:`scipy.signal.sosfilt`'s ``zi``):
processing a log in chunks gives exactly the one-shot result. The zero-phase form filters
forward with ``L`` (``s L`` for ``H``) and then backward with ``L`` on both sides, which
preserves the identity and has no phase lag; it is for offline use.

Two row forms, named by how they take the derivative of ``H``:

- :func:`bilinear_rows` (:mod:`ident.filtering.bilinear`): ``L[F] = L[G] pi - (sL)[H] pi``
  with ``L`` and ``s L`` from the same bilinear transform, O(dt²); first-order or Butterworth
  ``L``. :func:`bilinear_zero_phase_rows` is its forward-backward form.
- :func:`central_rows` (:mod:`ident.filtering.central`): ``L`` applied to ``F``, ``G`` and a
  five-point central derivative of ``H``, O(dt⁴), two samples late; what
  :mod:`ident.identification` uses. :func:`central_zero_phase_rows` is its forward-backward form.

:mod:`ident.filtering.design` holds the filter specifications, their discretization and
:func:`sosfilt_time_major` (scipy's ``sosfilt`` along axis 0 with a required state, compiled).

:mod:`ident.filtering.zpk` holds the design steps (Butterworth poles, bilinear transform,
second-order sections, steady states) in numpy, equal to scipy.signal's to the last bit.

:mod:`ident.filtering.derivative` holds a zero-phase derivative on true (irregular) stamps by
local polynomial fits (Savitzky-Golay without the uniform step), for predictions.
"""

from ident.filtering.bilinear import BilinearState, bilinear_rows, bilinear_zero_phase_rows
from ident.filtering.central import (
    DELAY,
    CentralState,
    JointColumns,
    central_rows,
    central_torque_rows,
    central_torque_zero_phase_rows,
    central_zero_phase_rows,
)
from ident.filtering.derivative import local_polynomial_derivative, window_samples
from ident.filtering.design import (
    Butterworth,
    FilterPair,
    FilterSpec,
    FirstOrder,
    backward,
    design,
    impulse_response,
    parse_filter,
    sosfilt_time_major,
    steady_zi,
    transient_samples,
)

__all__ = [
    "DELAY",
    "BilinearState",
    "Butterworth",
    "CentralState",
    "FilterPair",
    "FilterSpec",
    "FirstOrder",
    "JointColumns",
    "backward",
    "bilinear_rows",
    "bilinear_zero_phase_rows",
    "central_rows",
    "central_torque_rows",
    "central_torque_zero_phase_rows",
    "central_zero_phase_rows",
    "design",
    "impulse_response",
    "local_polynomial_derivative",
    "parse_filter",
    "sosfilt_time_major",
    "steady_zi",
    "transient_samples",
    "window_samples",
]
