"""Batch least squares: accumulation, OLS/WLS, the known/unknown partition, diagnostics."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ident.errors import InputError, NotExcitedError, PoorExcitationWarning
from ident.estimation import LeastSquares, accumulate, empty


def _problem(seed=0, n=4000, g=3, p=6, noise=None):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, g, p)) * rng.uniform(0.1, 10.0, size=p)  # columns of mixed scale
    x = rng.normal(size=p)
    y = a @ x
    if noise is not None:
        y = y + rng.normal(size=y.shape) * np.asarray(noise)
    return a, y, x


def test_exact_recovery_noise_free_both_accumulations():
    a, y, x = _problem()
    for kind in ("qr", "normal"):
        est = LeastSquares(accumulation=kind).fit(a, y, chunk_size=999)
        np.testing.assert_allclose(est.coef_, x, rtol=1e-12 if kind == "qr" else 1e-9)
        assert est.rank_ == 6
        # the Gram form loses half the digits in the residual (cancellation in v^T G v)
        scale = np.sqrt(np.mean(y**2)) * (1e-12 if kind == "qr" else 1e-6)
        assert np.all(est.residual_rms_ < scale)


def test_factor_reproduces_the_weighted_objective_for_any_x():
    a, y, _ = _problem(noise=[0.1, 1.0, 5.0])
    w = np.array([3.0, 1.0, 0.2])
    for kind in ("qr", "normal"):
        acc = accumulate(empty(6, 3, kind=kind), a, y)
        r, z, rss = acc.factor(w)
        for x in np.random.default_rng(1).normal(size=(3, 6)):
            direct = sum(w[g] * np.sum((a[:, g] @ x - y[:, g]) ** 2) for g in range(3))
            assert np.isclose(np.sum((r @ x - z) ** 2) + rss, direct, rtol=1e-9)
            np.testing.assert_allclose(acc.group_rss(x), ((a @ x - y) ** 2).sum(axis=0), rtol=1e-9)


def test_merge_equals_one_accumulation():
    a, y, _ = _problem(noise=0.3)
    whole = accumulate(empty(6, 3), a, y)
    merged = accumulate(empty(6, 3), a[:1000], y[:1000]).merge(
        accumulate(empty(6, 3), a[1000:], y[1000:])
    )
    np.testing.assert_allclose(merged.gram(), whole.gram(), rtol=1e-10)


def test_wls_weights_groups_by_their_noise():
    noise = np.array([0.01, 1.0, 10.0])
    a, y, x = _problem(noise=noise, n=20000)
    ols = LeastSquares().fit(a, y)
    wls = LeastSquares(weighting="wls").fit(a, y)
    np.testing.assert_allclose(wls.sigma_, noise, rtol=0.05)
    # WLS is much more precise here, and its reported std reflects that
    assert np.all(wls.std_ < 0.2 * ols.std_)
    assert np.all(np.abs(wls.coef_ - x) < 5 * wls.std_)
    known = LeastSquares(weighting="wls", noise_std=noise).fit(a, y)
    np.testing.assert_allclose(known.coef_, wls.coef_, rtol=1e-3, atol=1e-6)


def test_known_partition_moves_known_columns_to_the_right_hand_side():
    a, y, x = _problem(noise=0.05)
    known = {1: x[1], 4: x[4]}
    est = LeastSquares(known=known).fit(a, y)
    assert est.coef_[1] == x[1] and est.coef_[4] == x[4]
    assert est.std_[1] == 0.0 and est.std_[4] == 0.0
    unknown = [0, 2, 3, 5]
    direct = np.linalg.lstsq(
        a[:, :, unknown].reshape(-1, 4), (y - a[:, :, [1, 4]] @ x[[1, 4]]).ravel(), rcond=None
    )[0]
    np.testing.assert_allclose(est.coef_[unknown], direct, rtol=1e-10)
    # the same on the accumulated factor, without another pass over the data
    acc = LeastSquares().fit(a, y).accumulation_
    again = LeastSquares(known=known).fit_accumulation(acc, a.shape[0])
    np.testing.assert_allclose(again.coef_, est.coef_, rtol=1e-10)


def test_rank_deficient_data_name_the_unidentifiable_direction():
    a, y, _ = _problem()
    a[:, :, 3] = 2.0 * a[:, :, 2]  # columns 3 and 4 (1-based) only act together
    names = ["m1", "mx1", "Izz1", "Izz2", "m2", "mx2"]
    with pytest.raises(NotExcitedError) as info:
        LeastSquares(feature_names=names).fit(a, y)
    err = info.value
    assert err.rank == 5 and err.n_params == 6
    assert len(err.unidentifiable) == 1
    text = err.unidentifiable[0]
    assert "Izz1" in text and "Izz2" in text and "m1" not in text
    assert "rank 5 of 6" in str(err)


def test_unexcited_column_is_named():
    a, y, _ = _problem()
    a[:, :, 5] = 0.0
    with pytest.raises(NotExcitedError, match="x6"):
        LeastSquares().fit(a, y)


def test_weak_excitation_warns():
    a, y, _ = _problem()
    wiggle = np.random.default_rng(5).normal(size=a.shape[:2]) * np.std(a[:, :, 2])
    a[:, :, 3] = 2.0 * a[:, :, 2] + 1e-5 * wiggle  # independent, but barely
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = LeastSquares(weak_rcond=1e-3).fit(a, y)
    assert any(issubclass(w.category, PoorExcitationWarning) for w in caught)
    assert est.diagnostics_["weak_directions"]


def test_nan_rows_are_rejected():
    a, y, _ = _problem()
    y[17, 1] = np.nan
    with pytest.raises(InputError, match="index 17"):
        LeastSquares().fit(a, y)


@pytest.mark.slow
@pytest.mark.parametrize("weighting", ["ols", "wls"])
def test_monte_carlo_reported_std_matches_the_spread(weighting):
    """200 runs: empirical std within 0.8-1.2 of the reported one, bias below 0.3 sigma.

    The std of a 200-sample std is about 5 %, of a 200-sample mean 0.07 sigma: both bands are
    about 4 of those (measured: ratios 0.885-1.087, bias up to 0.13 sigma).
    """
    a, _, x = _problem(seed=3, n=3000)
    noise = np.array([0.5, 0.5, 0.02]) if weighting == "wls" else 0.3
    rng = np.random.default_rng(11)
    coefs, stds = [], []
    for _ in range(200):
        y = a @ x + rng.normal(size=(a.shape[0], 3)) * noise
        est = LeastSquares(weighting=weighting).fit(a, y)
        coefs.append(est.coef_)
        stds.append(est.std_)
    coefs, stds = np.array(coefs), np.array(stds)
    ratio = coefs.std(axis=0, ddof=1) / stds.mean(axis=0)
    bias = np.abs(coefs.mean(axis=0) - x) / stds.mean(axis=0)
    print(weighting, "std ratio", np.round(ratio, 3), "bias/sigma", np.round(bias, 3))
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio
    assert np.all(bias < 0.3), bias


def test_many_weak_directions_warn_in_a_few_readable_lines():
    """Eight barely independent columns: five listed, one line each, the rest counted."""
    a, y, _ = _problem(n=2000, p=16)
    rng = np.random.default_rng(6)
    for k in range(8, 16):
        a[:, :, k] = a[:, :, k - 8] + 1e-5 * rng.normal(size=a.shape[:2]) * np.std(a[:, :, 0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = LeastSquares(weak_rcond=1e-3).fit(a, y)
    weak = [str(w.message) for w in caught if issubclass(w.category, PoorExcitationWarning)]
    assert len(weak) == 1
    lines = weak[0].splitlines()
    assert lines[0].startswith("8 weakly excited parameter direction(s)")
    assert len(lines) == 1 + 5 + 1
    assert lines[-1].strip() == "... and 3 more weakly excited directions"
    assert len(est.diagnostics_["weak_directions"]) == 8
