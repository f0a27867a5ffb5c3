"""One contract test over every estimator (scikit-learn's, without scikit-learn)."""

from __future__ import annotations

import inspect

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

ESTIMATORS = [
    lambda: LeastSquares(),
    lambda: LeastSquares(weighting="wls"),
    lambda: LeastSquares(accumulation="normal"),
    lambda: ConstrainedLeastSquares(lower={0: -10.0}),
    lambda: GradientLaw(gain=0.5, dt=1e-2),
    lambda: RecursiveLeastSquares(forgetting=0.999, max_trace=1e4),
    lambda: KalmanFilter(process_noise=1e-8, noise_var=[1.0, 2.0]),
]
IDS = ["ols", "wls", "ols-normal", "constrained", "gradient", "rls", "kalman"]


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(1500, 2, 4))
    x = np.array([1.0, -0.5, 2.0, 0.25])
    return a, a @ x + 0.01 * rng.normal(size=(1500, 2)), x


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
def test_init_stores_keyword_only_hyperparameters(make):
    est = make()
    sig = inspect.signature(type(est).__init__)
    params = [p for name, p in sig.parameters.items() if name != "self"]
    assert params and all(p.kind is p.KEYWORD_ONLY for p in params)
    # __init__ does no logic: every hyperparameter is stored as given, nothing else is set
    assert set(est.get_params()) == {p.name for p in params}
    assert not [k for k in vars(est) if k.endswith("_") and not k.startswith("_")]


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
def test_not_fitted_before_fit(make):
    est = make()
    for attr in est.learned_attributes:
        assert attr.endswith("_")
        with pytest.raises(NotFittedError):
            getattr(est, attr)
    with pytest.raises(NotFittedError):
        est.predict(np.zeros((3, 2, 4)))


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
def test_fit_returns_self_and_chunked_partial_fit_equals_fit(make, data):
    a, y, _ = data
    one = make()
    assert one.fit(a, y, chunk_size=a.shape[0]) is one
    chunked = make()
    for start in range(0, a.shape[0], 317):
        assert chunked.partial_fit(a[start : start + 317], y[start : start + 317]) is chunked
    np.testing.assert_allclose(chunked.coef_, one.coef_, rtol=1e-11, atol=1e-12)
    assert chunked.n_samples_seen_ == one.n_samples_seen_ == a.shape[0]
    # fit resets: fitting again on other data forgets the first
    again = make().fit(a[:700], y[:700]).fit(a, y)
    np.testing.assert_allclose(again.coef_, one.coef_, rtol=1e-11, atol=1e-12)
    assert one.predict(a[:5]).shape == (5, 2)


@pytest.mark.parametrize("make", ESTIMATORS[:4] + ESTIMATORS[5:], ids=IDS[:4] + IDS[5:])
def test_estimators_agree_with_the_truth_on_the_same_data(make, data):
    a, y, x = data
    est = make().fit(a, y)
    np.testing.assert_allclose(est.coef_, x, atol=2e-3)


@pytest.mark.parametrize("make", ESTIMATORS, ids=IDS)
def test_known_columns_are_untouched(make, data):
    a, y, _ = data
    est = make().set_params(known={2: 2.0})
    est.fit(a, y)
    assert est.coef_[2] == 2.0
