"""The streaming identifier fed in chunks lands on the batch estimate of the same rows."""

from __future__ import annotations

import numpy as np
import pytest

from ident.errors import InputError
from ident.identification import RowSpec, StreamIdentifier, identify
from ident.robot import planar3

CHUNKS = (1, 7, 250, 1000, 33, 4096, 2500)  # then the rest in 1500s


@pytest.fixture(scope="module")
def log():
    from tests.estimation.conftest import make_log

    return make_log(planar3(), duration=8.0, wrench_noise=[0.5, 0.5, 0.02])


def _stream(log, *, ddq=False, **kw):
    ident = StreamIdentifier(planar3(), dt=log.dt, **kw)
    bounds = np.cumsum(CHUNKS)
    bounds = np.concatenate([[0], bounds, np.arange(bounds[-1] + 1500, log.n_samples, 1500)])
    for lo, hi in zip(bounds, [*bounds[1:], log.n_samples], strict=True):
        sl = slice(int(lo), int(hi))
        extra = log.ddq[sl] if ddq else None
        ident.feed(log.t[sl], log.q[sl], log.dq[sl], log.wrench[sl], extra)
    assert ident.n_samples == log.n_samples and ident.last_t == log.t[-1]
    return ident, ident.report()


@pytest.mark.parametrize("method", ["ols", "wls"])
@pytest.mark.parametrize("filter", [None, "first:20", "accel"])
def test_batch_least_squares_in_chunks_equal_the_batch_estimate(log, method, filter):
    batch = identify([log], planar3(), method=method, spec=RowSpec.parse(filter))
    _, report = _stream(log, method=method, filter=filter, ddq=filter == "accel")
    # the same rows accumulated in other chunks: equal to round-off (measured <= 2.5e-13)
    np.testing.assert_allclose(report.values, batch.values, rtol=3e-12)
    np.testing.assert_allclose(report.std, batch.std, rtol=3e-12)


@pytest.mark.parametrize("method", ["rls", "kalman", "gradient"])
@pytest.mark.parametrize("filter", [None, "accel"])
def test_recursive_estimators_in_chunks_follow_the_batch_path(log, method, filter):
    options = {"gain": [2.0, 1.0, 2.0, 1.0, 5.0, 2.0]} if method == "gradient" else {}
    spec = RowSpec.parse(filter)
    batch = identify([log], planar3(), method=method, spec=spec, options=options)
    ident, report = _stream(log, method=method, filter=filter, ddq=filter == "accel",
                            options=options)  # fmt: skip
    # sample by sample through the same rows: the very same estimate, bit for bit
    np.testing.assert_array_equal(report.values, batch.values)
    estimator = ident.fitting.estimator  # its innovations summed per chunk: to round-off
    np.testing.assert_allclose(estimator.residual_rms_, batch.diagnostics["innovation_rms"],
                               rtol=1e-12)  # fmt: skip
    assert report.error.n_samples == estimator.n_samples_seen_ == batch.data["n_samples_used"]


def test_reports_before_and_after_the_filters_start_up(log):
    ident = StreamIdentifier(planar3(), method="rls")
    assert ident.report().values is None and ident.report().note == "no estimate yet: no samples"
    with pytest.raises(InputError, match="2 samples to infer dt"):
        ident.feed(log.t[:1], log.q[:1], log.dq[:1], log.wrench[:1])
    ident.feed(log.t[:100], log.q[:100], log.dq[:100], log.wrench[:100])
    assert ident.dt == pytest.approx(log.dt)
    first = ident.report()
    skip = RowSpec().trim_samples(ident.dt)
    assert first.values is None and f"({skip - 100} samples to go)" in first.note
    ident.feed(log.t[100:3000], log.q[100:3000], log.dq[100:3000], log.wrench[100:3000])
    second = ident.report()
    assert second.values.shape == (6,) and second.error.n_samples == 3000 - skip
    assert np.all(second.error.rms > 0) and second.t == log.t[2999]
    assert ident.report().error.n_samples == 0  # the errors restart at every report
