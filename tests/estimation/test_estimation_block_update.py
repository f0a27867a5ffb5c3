"""The rank-g update per sample of RLS and the Kalman filter equals the row-by-row recursion.

The kernels (:mod:`ident.estimation._recursive_kernels`) take the ``g`` rows of a sample in one
update (a g x g Cholesky factor of the innovation covariance) instead of ``g`` scalar updates.
In exact arithmetic both are the same recursion; here they agree to rounding, on everything
the state carries: the estimate, the covariance, every row's prior innovation and the recorded
path, with forgetting, the trace bound and process noise, Joseph and short form, for the row
counts of the bundled robots' models (1 to 13 rows, 5 to 48 parameters). The reference is the
textbook recursion written out in numpy, one row at a time.
"""

from __future__ import annotations

import numpy as np
import pytest

from ident.estimation import _recursive_kernels as kernels
from ident.estimation import initial_state, kalman_step, rls_step

RTOL = 1e-9


def _row_by_row(coef, cov, a, y, r, *, joseph, forgetting=1.0, max_trace=0.0, q=None, every=0):
    """The per-row recursion (the kernels before issue 24), in numpy."""
    coef, cov = coef.copy(), cov.copy()
    n, g, p = a.shape
    innov = np.empty((n, g))
    path = []
    for t in range(n):
        if q is not None:
            cov = cov + q
        if forgetting < 1.0:
            cov = cov / forgetting
        if max_trace > 0.0 and np.trace(cov) > max_trace:
            cov = cov * (max_trace / np.trace(cov))
        for k in range(g):
            row = a[t, k]
            u = cov @ row
            s = r[k] + row @ u
            e = y[t, k] - row @ coef
            innov[t, k] = e
            if s <= 0.0:
                continue
            gain = u / s
            coef = coef + gain * e
            if joseph:
                m = cov - np.outer(gain, u)
                cov = m - np.outer(m @ row, gain) + r[k] * np.outer(gain, gain)
            else:
                cov = cov - np.outer(u, u) / s
        cov = 0.5 * (cov + cov.T)
        if every and (t + 1) % every == 0:
            path.append(coef.copy())
    return coef, cov, innov, np.array(path).reshape(-1, p)


def _problem(p, g, n=400, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, g, p)) * rng.uniform(0.1, 10.0, size=p)  # columns of all scales
    y = a @ rng.normal(size=p) + 0.01 * rng.normal(size=(n, g))
    r = rng.uniform(0.5, 2.0, size=g) * 1e-2
    return a, y, r


def _close(got, want, what):
    scale = max(np.abs(want).max(), np.finfo(float).tiny)
    err = np.abs(np.asarray(got) - want).max() / scale
    assert err <= RTOL, (what, err)


def _all_close(got, want):
    for g, w, what in zip(got, want, ("coef", "cov", "innov", "path"), strict=False):
        _close(g, w, what)


SHAPES = [(48, 6), (48, 7), (48, 13), (5, 1), (5, 2), (13, 3), (13, 4), (9, 13)]


@pytest.mark.parametrize("joseph", [True, False], ids=["joseph", "standard"])
@pytest.mark.parametrize(("p", "g"), SHAPES)
def test_rls_block_equals_row_by_row(p, g, joseph):
    a, y, r = _problem(p, g)
    coef0, cov0 = np.zeros(p), 1e3 * np.eye(p)
    for forgetting, max_trace in ((1.0, 0.0), (0.995, 50.0 * p)):
        coef, cov = coef0.copy(), cov0.copy()
        innov = np.empty(y.shape)
        path = np.empty((a.shape[0] // 25, p))
        kernels.rls_chunk(coef, cov, a, y, r, forgetting, max_trace, joseph, innov, path, 0, 25)
        ref = _row_by_row(coef0, cov0, a, y, r, joseph=joseph, forgetting=forgetting,
                          max_trace=max_trace, every=25)  # fmt: skip
        _all_close((coef, cov, innov, path), ref)
        assert np.array_equal(cov, cov.T)


@pytest.mark.parametrize("joseph", [True, False], ids=["joseph", "standard"])
@pytest.mark.parametrize(("p", "g"), SHAPES[:5])
@pytest.mark.parametrize("full_q", [False, True], ids=["diagonal Q", "full Q"])
def test_kalman_block_equals_row_by_row(p, g, joseph, full_q):
    a, y, r = _problem(p, g, seed=1)
    rng = np.random.default_rng(2)
    q = np.diag(rng.uniform(0.0, 1e-4, size=p))
    if full_q:
        x = rng.normal(size=(p, p)) * 1e-3
        q = q + x @ x.T
    coef0, cov0 = np.zeros(p), 1e3 * np.eye(p)
    coef, cov = coef0.copy(), cov0.copy()
    innov = np.empty(y.shape)
    path = np.empty((a.shape[0] // 40, p))
    kernels.kalman_chunk(coef, cov, a, y, r, q, joseph, innov, path, 0, 40)
    ref = _row_by_row(coef0, cov0, a, y, r, joseph=joseph, q=q, every=40)
    _all_close((coef, cov, innov, path), ref)


@pytest.mark.parametrize("joseph", [True, False], ids=["joseph", "standard"])
def test_a_covariance_that_lost_its_definiteness_takes_the_rows_one_at_a_time(joseph):
    """A pivot of the innovation covariance <= 0: the block declines and the rows go one at a
    time, skipping the update of a row whose innovation variance is not positive, as before."""
    p, g = 5, 3
    a, y, r = _problem(p, g, n=20, seed=3)
    cov0 = -np.eye(p)  # what rounding could leave of a covariance in the worst case
    coef, cov = np.zeros(p), cov0.copy()
    innov = np.empty(y.shape)
    kernels.rls_chunk(coef, cov, a, y, r, 1.0, 0.0, joseph, innov, np.empty((0, p)), 0, 0)
    ref = _row_by_row(np.zeros(p), cov0, a, y, r, joseph=joseph)
    _all_close((coef, cov, innov), ref[:3])


@pytest.mark.parametrize("update", ["joseph", "standard"])
def test_chunked_steps_still_equal_one_pass_bit_for_bit(update):
    """The update is per sample: any chunking gives the same bits as one pass."""
    a, y, r = _problem(48, 6, n=1000, seed=4)
    for step, extra in ((rls_step, {"forgetting": 0.999, "max_trace": 1e4}),
                        (kalman_step, {"process_noise": 1e-8})):  # fmt: skip
        s0 = initial_state(48, 6, covariance=1e3)
        one, path_one = step(s0, a, y, noise_var=r, update=update, record_every=7, **extra)
        s, paths = s0, []
        for start in range(0, 1000, 137):
            s, part = step(s, a[start : start + 137], y[start : start + 137], noise_var=r,
                           update=update, record_every=7, **extra)  # fmt: skip
            paths.append(part)
        assert np.array_equal(s.coef, one.coef) and np.array_equal(s.covariance, one.covariance)
        # a sum of squares, added chunk by chunk: equal up to the order of the additions
        # (1000 positive terms: a few units of round-off)
        np.testing.assert_allclose(s.sum_sq_innovation, one.sum_sq_innovation, rtol=4e-16 * 8)
        assert np.array_equal(np.concatenate(paths), path_one)
