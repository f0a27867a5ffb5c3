"""scikit-learn's estimator checks on ident's estimators (scikit-learn: a test dependency only).

The estimators follow scikit-learn's contract without importing it (ident.estimation.base):
keyword-only hyperparameters stored as given, ``get_params(deep=True)``, ``fit``/``partial_fit``
returning self, learned attributes ending in ``_`` that do not exist before fitting
(``hasattr(est, "coef_")`` is False), ``__sklearn_tags__`` (imported from scikit-learn only when
it asks) and scikit-learn's input errors (sparse, complex, NaN, empty, wrong feature count).

Every check runs; the few that do not apply are expected to fail, each for the reason below
(xfail, strict: a check that starts passing must be taken off the list). scikit-learn itself
skips ``check_array_api_input`` unless ``SCIPY_ARRAY_API=1`` (the estimators take NumPy
arrays only).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ident.errors import NotFittedError
from ident.estimation import (
    ConstrainedLeastSquares,
    GradientLaw,
    KalmanFilter,
    LeastSquares,
    RecursiveLeastSquares,
)

sklearn_checks = pytest.importorskip("sklearn.utils.estimator_checks")

ESTIMATORS = [
    LeastSquares(),
    LeastSquares(weighting="wls"),
    ConstrainedLeastSquares(),
    RecursiveLeastSquares(),
    KalmanFilter(),
    GradientLaw(),
]

#: the checks that do not apply to every estimator, and why
SKIPPED_ALL = {
    "check_estimators_unfitted": (
        "predict before fit raises ident.errors.NotFittedError (an IdentError, ValueError and "
        "AttributeError, as scikit-learn's is); the check wants the class "
        "sklearn.exceptions.NotFittedError itself, and ident does not import scikit-learn"
    ),
    "check_supervised_y_2d": (
        "a 2-D y means row groups in ident (y of shape (N, g) with A of shape (N, g, p): the "
        "measured axes sharing one parameter vector), so y of shape (N, 1) with 2-D A is "
        "refused rather than reshaped with a DataConversionWarning"
    ),
}
#: the batch estimators' own
SKIPPED_BATCH = {
    "check_fit2d_1sample": (
        "one sample leaves the parameters undetermined: the batch estimators raise "
        "NotExcitedError (an IdentError with the rank and the undetermined directions), which "
        "is not the ValueError the check wants"
    ),
}
#: the gradient law's own
SKIPPED_GRADIENT = {
    "check_regressors_train": (
        "the gradient law (the paper's Eq. 6) is an adaptive law that converges over a long "
        "excitation at a gain Gamma^-1 chosen for the data; with its default gain and dt it "
        "barely moves in the check's 200 samples, so the R^2 >= 0.5 the check asks is not reached"
    ),
}


def expected_failures(estimator) -> dict[str, str]:
    out = dict(SKIPPED_ALL)
    if isinstance(estimator, LeastSquares | ConstrainedLeastSquares):
        out.update(SKIPPED_BATCH)
    if isinstance(estimator, GradientLaw):
        out.update(SKIPPED_GRADIENT)
    return out


with warnings.catch_warnings():  # "does not inherit from BaseEstimator": by design
    warnings.simplefilter("ignore", UserWarning)
    EVERY_CHECK = sklearn_checks.parametrize_with_checks(
        ESTIMATORS, expected_failed_checks=expected_failures, xfail_strict=True
    )


@EVERY_CHECK
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_the_contract_without_sklearn_helpers(estimator):
    """What the issue found: get_params(deep=True), hasattr before fit, NotFittedError."""
    params = estimator.get_params(deep=True)
    assert params == estimator.get_params(deep=False)
    assert not hasattr(estimator, "coef_")
    assert not hasattr(estimator, "n_features_in_")
    with pytest.raises(NotFittedError):
        estimator.predict(np.ones((2, 3)))
    with pytest.raises(AttributeError):  # NotFittedError is one, as scikit-learn's
        _ = estimator.coef_
    rng = np.random.default_rng(0)
    A = rng.normal(size=(400, 3))
    fitted = estimator.fit(A, A @ np.array([1.0, -2.0, 0.5]))
    assert fitted is estimator
    assert hasattr(estimator, "coef_")
    assert estimator.n_features_in_ == 3
    with pytest.raises(ValueError, match=r"X has 2 features, but \w+ is expecting 3"):
        estimator.predict(A[:, :2])


def test_sklearn_tools_use_the_estimators():
    """clone, cross-validation and a pipeline take them as regressors."""
    from sklearn.base import clone, is_regressor
    from sklearn.model_selection import cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    rng = np.random.default_rng(1)
    A = rng.normal(size=(300, 4))
    y = A @ np.array([1.0, 2.0, -1.0, 0.5]) + 3.0 + rng.normal(0, 0.01, 300)
    est = LeastSquares(weighting="ols", rcond=1e-9)
    assert is_regressor(est)
    twin = clone(est)
    assert twin is not est and twin.get_params() == est.get_params()
    scores = cross_val_score(LeastSquares(), np.c_[A, np.ones(300)], y, cv=3)
    assert np.all(scores > 0.99)
    X = np.c_[A, np.ones(300)]
    pipe = make_pipeline(StandardScaler(with_mean=False), LeastSquares()).fit(X, y)
    assert pipe.score(X, y) > 0.99
