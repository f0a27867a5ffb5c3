"""An estimator being fed rows: what :func:`~ident.identification.identify` and the streaming
identifier share between the rows and the result."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ident.estimation.accumulate import accumulate, empty
from ident.identification.methods import Fit, Method
from ident.identification.problem import Problem
from ident.identification.rows import Rows


class Fitting:
    """The estimator of ``method`` for ``problem``, fed :class:`Rows` chunk by chunk.

    Beside the estimator: the method's first-rows step (the gradient law's default gain), the
    constant-memory QR accumulation of the rows for a recursive method (so its estimate gets
    the batch diagnostics: rank, condition number, residual RMS per group), and the times of
    the recorded path (``record_every``).

    Parameters
    ----------
    method : Method
    problem : Problem
    options : mapping
        The estimator's options (:meth:`Method.build` passes on those it takes).
    dt : float, optional
        Sample spacing, s (the gradient law's default ``dt``).
    n_groups : int
        Row groups (measured axes and/or joint torques).
    side : bool
        Accumulate the rows of a recursive method for the diagnostics (off for a stream that
        reports the estimator's own state only).
    """

    def __init__(
        self,
        method: Method,
        problem: Problem,
        options: Mapping[str, Any],
        dt: float | None,
        *,
        n_groups: int,
        side: bool = True,
    ) -> None:
        self.method = method
        self.problem = problem
        self.options = dict(options)
        self.estimator = method.build(problem, self.options, dt)
        self.acc = empty(problem.n_columns, n_groups, kind="qr")
        self.side = side and method.recursive
        self.every = int(self.options.get("record_every", 0)) if method.recursive else 0
        self.path_t: list[float] = []
        self.n_rows = 0

    def feed(self, rows: Rows) -> None:
        """Fit one chunk of rows (``a`` (m, g, c), ``y`` (m, g), ``t`` (m,) s)."""
        a = np.ascontiguousarray(rows.a)
        if self.n_rows == 0 and self.method.start is not None:
            self.method.start(self.estimator, a, self.options)
        if self.every:
            every = self.every
            first = (self.n_rows // every + 1) * every - self.n_rows - 1
            self.path_t.extend(rows.t[first::every].tolist())
        self.estimator.partial_fit(a, rows.y)
        if self.side:
            self.acc = accumulate(self.acc, a, rows.y)
        self.n_rows += a.shape[0]

    def result(self, noise_inflation: float) -> Fit:
        """The method's :class:`Fit` of the rows so far."""
        return self.method.collect(self.estimator, self.acc, self.problem, noise_inflation)

    @property
    def path(self) -> dict[str, list] | None:
        """Recorded estimates ``{"t": [...], "values": [[...], ...]}`` (recursive methods)."""
        if not self.method.recursive:
            return None
        values = self.estimator.path_
        return {"t": self.path_t[: values.shape[0]], "values": values.tolist()}
