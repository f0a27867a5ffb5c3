"""What every estimator shares: scikit-learn's contract, without scikit-learn.

- ``__init__`` stores keyword-only hyperparameters and does nothing else;
- :meth:`Estimator.fit` resets, then feeds the rows chunk by chunk through
  :meth:`Estimator.partial_fit`; both return ``self``;
- learned attributes end in ``_`` (``coef_``, ``covariance_``, ``n_samples_seen_``) and exist
  only after fitting; reading one earlier raises :class:`~ident.errors.NotFittedError`;
- the known/unknown partition (the paper's Eqs. 7-10) is the ``known`` hyperparameter,
  ``{column: value}``: known columns move to the right-hand side and their values are returned
  untouched in ``coef_``.

Rows are time-major: ``A`` has shape ``(N, g, p)`` (sample, row group such as a measured axis,
column) and ``y`` shape ``(N, g)``; 2-D input ``(N, p)``, ``(N,)`` is one group.
"""

from __future__ import annotations

import inspect
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError, NotFittedError
from ident.estimation.accumulate import Accumulation, check_rows

DEFAULT_CHUNK = 4096


class Estimator:
    """Base class: the fit/partial_fit contract and the known/unknown partition.

    Subclasses implement ``_reset()``, ``_partial_fit(A_unknown, y_adjusted)`` on the unknown
    columns with the known contribution already removed from ``y``, and ``_learned()``
    returning the dictionary of learned attributes.
    """

    #: names of the learned attributes (documented per subclass)
    learned_attributes: tuple[str, ...] = ("coef_", "n_samples_seen_")
    #: whether partial_fit moves the known columns to the right-hand side (constrained
    #: estimators keep every column and impose the known values as equality constraints)
    _partitions_rows: bool = True

    # -- scikit-learn style parameter access ---------------------------------------------------
    @classmethod
    def param_names(cls) -> list[str]:
        """Names of the keyword-only hyperparameters of ``__init__``."""
        sig = inspect.signature(cls.__init__)
        return [n for n, p in sig.parameters.items() if p.kind is p.KEYWORD_ONLY]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The hyperparameters, as passed to ``__init__``.

        ``deep`` is scikit-learn's: the nested estimators' parameters too (``name__param``);
        hyperparameters here are plain values, so it changes nothing.
        """
        out = {name: getattr(self, name) for name in self.param_names()}
        if deep:
            for name, value in list(out.items()):
                if hasattr(value, "get_params") and not isinstance(value, type):
                    out.update({f"{name}__{k}": v for k, v in value.get_params().items()})
        return out

    def set_params(self, **params: Any) -> Estimator:
        """Change hyperparameters; call :meth:`fit` again afterwards."""
        valid = self.param_names()
        for name, value in params.items():
            if name not in valid:
                raise InputError(f"{type(self).__name__} has no parameter {name!r}; valid: {valid}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items())
        return f"{type(self).__name__}({args})"

    # -- scikit-learn's protocol (sklearn itself imported only when it asks) ----------------
    def __sklearn_tags__(self) -> Any:
        """A regressor of 2-D ``A`` (one row group) or 3-D ``A`` (several), finite input."""
        from sklearn.utils import InputTags, RegressorTags, Tags, TargetTags

        return Tags(
            estimator_type="regressor",
            target_tags=TargetTags(required=True, two_d_labels=True, multi_output=False),
            regressor_tags=RegressorTags(),
            input_tags=InputTags(two_d_array=True, three_d_array=True),
        )

    def __sklearn_is_fitted__(self) -> bool:
        return bool(getattr(self, "_fitted", False))

    def score(self, A: ArrayLike, y: ArrayLike) -> float:
        """The coefficient of determination R² of :meth:`predict` on ``(A, y)``."""
        y = np.asarray(y, dtype=float)
        resid = y - self.predict(A)
        total = np.sum((y - y.mean(axis=0)) ** 2)
        if total == 0:
            return 1.0 if not np.any(resid) else 0.0
        return float(1.0 - np.sum(resid**2) / total)

    # -- fitting ---------------------------------------------------------------------------------
    def fit(self, A: ArrayLike, y: ArrayLike, *, chunk_size: int = DEFAULT_CHUNK) -> Estimator:
        """Reset, then feed the rows through :meth:`partial_fit` in chunks of ``chunk_size``.

        Parameters
        ----------
        A : array_like, shape (N, g, p)
            Regressor rows.
        y : array_like, shape (N, g)
            Measurements.
        chunk_size : int
            Samples per chunk (the result does not depend on it).
        """
        A, y = _dense(A, "A"), self._target(y)
        if A.ndim >= 2 and A.shape[0] == 0:
            raise InputError(
                f"Found array with 0 sample(s) (shape={A.shape}) while a minimum of 1 is required."
            )
        A, y = check_rows(A, y)
        self.reset()
        for a_chunk, y_chunk in iter_chunks(A, y, chunk_size):
            self.partial_fit(a_chunk, y_chunk)
        self._finish()
        return self

    def partial_fit(self, A: ArrayLike, y: ArrayLike) -> Estimator:
        """Update the estimate with a chunk of rows (see :meth:`fit` for shapes)."""
        A, y = check_rows(_dense(A, "A"), self._target(y))
        if getattr(self, "_started", False):
            self._check_features(A.shape[2])
        else:
            self._start(A.shape[1], A.shape[2])
        state = self._state
        A, y = check_rows(A, y, state["n_groups"], state["n_params"])
        known_idx, known_val, unknown_idx = state["known"]
        if known_idx.size and self._partitions_rows:
            y = y - A[:, :, known_idx] @ known_val
            A = A[:, :, unknown_idx]
        self._partial_fit(A, y)
        state["n_samples"] += A.shape[0]
        self._fitted = True
        return self

    def reset(self) -> Estimator:
        """Forget the data; the next :meth:`partial_fit` starts afresh."""
        self._started = False
        self._fitted = False
        self._state = None
        self._cache = None
        return self

    def _start(self, n_groups: int, n_params: int) -> None:
        known = partition(self.known, n_params)
        self._state = {
            "n_groups": n_groups,
            "n_params": n_params,
            "known": known,
            "n_samples": 0,
        }
        self._started = True
        self._init_state(n_groups, n_params, known[2].size if self._partitions_rows else n_params)

    def _finish(self) -> None:
        """Hook run at the end of :meth:`fit` (batch estimators solve eagerly here)."""

    # -- learned attributes ----------------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not getattr(self, "_fitted", False):
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted yet: call fit or partial_fit first"
            )

    @property
    def n_samples_seen_(self) -> int:
        """Number of samples (time steps) fed so far."""
        self._check_fitted()
        return int(self._state["n_samples"])

    @property
    def n_features_in_(self) -> int:
        """Number of regressor columns p (known ones included)."""
        self._check_fitted()
        return int(self._state["n_params"])

    def predict(self, A: ArrayLike) -> NDArray[np.float64]:
        """Predicted measurements ``A @ coef_``, shape (N, g) (or (N,) for 2-D ``A``)."""
        coef = self.coef_
        A = np.asarray(_dense(A, "A"), dtype=float)
        if A.ndim < 2:
            raise InputError(
                f"A must be rows of shape (N, p) or (N, g, p), got shape {A.shape!r}: Reshape "
                "your data with A.reshape(1, -1) for a single sample"
            )
        self._check_features(A.shape[-1])
        if not np.all(np.isfinite(A)):
            raise InputError("A must be finite: it contains NaN or inf")
        return A @ coef

    # -- input checks (scikit-learn's messages, which its checks match) --------------------
    def _target(self, y: ArrayLike | None) -> NDArray[Any]:
        if y is None:
            raise InputError(
                f"{type(self).__name__} requires y to be passed, but the target y is None"
            )
        return _dense(y, "y")

    def _check_features(self, p: int) -> None:
        expected = int(self._state["n_params"])
        if p != expected:
            raise InputError(
                f"X has {p} features, but {type(self).__name__} is expecting {expected} features "
                f"as input (the regressor rows A must have {expected} columns)"
            )

    def _full_coef(self, coef_unknown: NDArray[np.float64]) -> NDArray[np.float64]:
        known_idx, known_val, unknown_idx = self._state["known"]
        full = np.empty(self._state["n_params"])
        full[known_idx] = known_val
        full[unknown_idx] = coef_unknown
        return full

    def _full_cov(self, cov_unknown: NDArray[np.float64]) -> NDArray[np.float64]:
        """Covariance over all columns; known columns have zero variance."""
        _, _, unknown_idx = self._state["known"]
        p = self._state["n_params"]
        full = np.zeros((p, p))
        full[np.ix_(unknown_idx, unknown_idx)] = cov_unknown
        return full

    def __getattr__(self, name: str):
        # Only reached when normal lookup fails: a learned attribute read before fitting.
        if name.endswith("_") and not name.startswith("_") and name in self.learned_attributes:
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted yet: {name} exists after fit"
            )
        raise AttributeError(name)


class BatchEstimator(Estimator):
    """An estimator whose whole data state is an :class:`Accumulation` (``accumulation_``).

    Such states merge: the ``accumulation_`` of estimators with the same hyperparameters fed
    different rows (two logs, two workers of a cluster), combined with
    :meth:`Accumulation.merge`, is the state of one estimator fed all the rows (to round-off),
    and :meth:`from_accumulation` fits from it. Subclasses keep the state in ``_acc``, on the
    unknown columns with the known contribution removed when they partition the rows
    (``_partitions_rows``), on every column otherwise.
    """

    _acc: Accumulation

    def from_accumulation(self, acc: Accumulation, n_samples: int) -> BatchEstimator:
        """Fit from ``acc``, the (merged) :attr:`accumulation_` of estimators like this one.

        Parameters
        ----------
        acc : Accumulation
            In this estimator's own form (see the class docstring), e.g. the
            ``accumulation_`` of several estimators with these hyperparameters, merged.
        n_samples : int
            Samples (time steps) behind ``acc``.

        Raises
        ------
        InputError
            When ``acc`` does not have this estimator's columns.
        """
        n_known = len(self.known or {}) if self._partitions_rows else 0
        self.reset()
        self._start(acc.n_groups, acc.n_params + n_known)
        if self._acc.kind != acc.kind:
            raise InputError(
                f"the accumulation is of kind {acc.kind!r}, this estimator accumulates "
                f"{self._acc.kind!r}"
            )
        self._acc = acc
        self._state["n_samples"] = int(n_samples)
        self._fitted = True
        self._finish()
        return self


def _dense(value: ArrayLike, what: str) -> NDArray[Any]:
    """``value`` as a dense real array, or an :class:`InputError` (sparse, complex)."""
    if hasattr(value, "toarray") and hasattr(value, "nnz"):
        raise InputError(
            f"{what} is a sparse matrix: sparse input is not supported, pass a dense array "
            f"({what}.toarray())"
        )
    array = np.asarray(value)
    if np.iscomplexobj(array):
        raise InputError(f"{what} has complex values: Complex data not supported")
    if what == "A" and array.ndim >= 2 and array.shape[-1] == 0:
        raise InputError(
            f"0 feature(s) (shape={array.shape}) while a minimum of 1 is required (A has no "
            "regressor columns)"
        )
    return array


def partition(
    known: Mapping[int, float] | None, n_params: int
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.intp]]:
    """Split columns into known and unknown: ``(known_idx, known_values, unknown_idx)``."""
    known = dict(known or {})
    idx = []
    for key in known:
        if isinstance(key, bool) or not isinstance(key, int | np.integer):
            raise InputError(f"known columns must be integer indices, got {key!r}")
        if not 0 <= int(key) < n_params:
            raise InputError(f"known column {key} is out of range for {n_params} columns")
        idx.append(int(key))
    known_idx = np.array(sorted(idx), dtype=np.intp)
    values = np.array([float(known[k]) for k in sorted(known, key=int)])
    if not np.all(np.isfinite(values)):
        raise InputError(f"known values must be finite, got {values!r}")
    unknown_idx = np.setdiff1d(np.arange(n_params), known_idx).astype(np.intp)
    if unknown_idx.size == 0:
        raise InputError("every column is known: nothing to estimate")
    return known_idx, values, unknown_idx


def iter_chunks(
    A: NDArray[np.float64], y: NDArray[np.float64], chunk_size: int
) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Consecutive chunks of ``chunk_size`` samples."""
    if chunk_size < 1:
        raise InputError(f"chunk_size must be >= 1, got {chunk_size}")
    for start in range(0, A.shape[0], chunk_size):
        yield A[start : start + chunk_size], y[start : start + chunk_size]
