"""The filtered (acceleration-free) regressor equation, streaming and zero-phase."""

from __future__ import annotations

import numpy as np
import pytest

from ident import filtering
from ident.dynamics import base_wrench_value
from ident.errors import InputError
from ident.regressors import sensor_wrench
from ident.robot import planar3
from tests.conftest import bundled_robot

SPECS = [filtering.FirstOrder(bandwidth=30.0), filtering.Butterworth(order=4, cutoff_hz=5.0)]


def _smooth_log(robot, duration=6.0, dt=1e-3):
    t = np.arange(0.0, duration, dt)
    n = robot.n_joints
    freq = 0.6 + 0.45 * np.arange(n)
    arg = np.outer(t, freq)
    q = 0.8 * np.sin(arg)
    dq = 0.8 * np.cos(arg) * freq
    ddq = -0.8 * np.sin(arg) * freq**2
    wrench = sensor_wrench(robot, base_wrench_value(robot, robot.nominal, q, dq, ddq))
    return q, dq, wrench, dt


@pytest.mark.parametrize("spec", SPECS, ids=["first-order", "butterworth"])
@pytest.mark.parametrize("stem", ["planar3", "panda"])
def test_filtered_identity_after_transient(spec, stem):
    robot = planar3() if stem == "planar3" else bundled_robot(stem)
    q, dq, wrench, dt = _smooth_log(robot)
    rows, target, _ = filtering.bilinear_rows(robot, q, dq, wrench, dt=dt, spec=spec)
    start = filtering.transient_samples(spec, dt)
    residual = rows[start:] @ robot.nominal - target[start:]
    # measured 1.0e-7 (panda) .. 3.2e-7 (planar3) at 1 kHz
    assert np.linalg.norm(residual) / np.linalg.norm(target[start:]) <= 3e-6
    # the identity is O(dt^2): halving dt shrinks the residual (about 2-4x, the transient tail
    # and round-off set a floor)
    q2, dq2, wrench2, dt2 = _smooth_log(robot, dt=dt / 2)
    rows2, target2, _ = filtering.bilinear_rows(robot, q2, dq2, wrench2, dt=dt2, spec=spec)
    start2 = filtering.transient_samples(spec, dt2)
    r2 = np.linalg.norm(rows2[start2:] @ robot.nominal - target2[start2:]) / np.linalg.norm(
        target2[start2:]
    )
    r1 = np.linalg.norm(residual) / np.linalg.norm(target[start:])
    assert 1.8 < r1 / r2 < 6.0


@pytest.mark.parametrize("spec", SPECS, ids=["first-order", "butterworth"])
def test_chunked_equals_one_shot(spec):
    robot = planar3()
    q, dq, wrench, dt = _smooth_log(robot, duration=2.0)
    rows, target, final = filtering.bilinear_rows(robot, q, dq, wrench, dt=dt, spec=spec, bias=True)
    state = None
    parts_rows, parts_target = [], []
    for start in range(0, len(q), 333):
        stop = start + 333
        r, t, state = filtering.bilinear_rows(
            robot,
            q[start:stop],
            dq[start:stop],
            wrench[start:stop],
            dt=dt,
            spec=spec,
            state=state,
            bias=True,
        )
        parts_rows.append(r)
        parts_target.append(t)
    np.testing.assert_array_equal(np.concatenate(parts_rows), rows)
    np.testing.assert_array_equal(np.concatenate(parts_target), target)
    assert state.n_samples_seen == final.n_samples_seen == len(q)


def test_bias_columns_absorb_a_constant_offset():
    robot = planar3()
    q, dq, wrench, dt = _smooth_log(robot, duration=2.0)
    bias = np.array([0.5, -1.0, 0.25])
    spec = SPECS[0]
    rows, target, _ = filtering.bilinear_rows(
        robot, q, dq, wrench + bias, dt=dt, spec=spec, bias=True
    )
    start = filtering.transient_samples(spec, dt)
    residual = rows[start:] @ np.r_[robot.nominal, bias] - target[start:]
    assert np.linalg.norm(residual) / np.linalg.norm(target[start:]) <= 3e-6  # measured 3.3e-7


@pytest.mark.parametrize("spec", SPECS, ids=["first-order", "butterworth"])
def test_zero_phase_identity_and_no_lag(spec):
    robot = planar3()
    q, dq, wrench, dt = _smooth_log(robot)
    rows, target = filtering.bilinear_zero_phase_rows(robot, q, dq, wrench, dt=dt, spec=spec)
    edge = filtering.transient_samples(spec, dt)
    inner = slice(edge, len(q) - edge)
    residual = rows[inner] @ robot.nominal - target[inner]
    assert np.linalg.norm(residual) / np.linalg.norm(target[inner]) <= 3e-6  # measured 3.1e-7
    # zero phase: the filtered wrench peaks where the raw one does (causal lags behind)
    _, causal_target, _ = filtering.bilinear_rows(robot, q, dq, wrench, dt=dt, spec=spec)
    assert abs(_best_lag(target[inner, 0], wrench[inner, 0])) <= 1
    assert _best_lag(causal_target[inner, 0], wrench[inner, 0]) > 3


def _best_lag(filtered, raw, max_lag=300):
    """The shift (samples) by which ``filtered`` lags ``raw``: least squared difference."""
    core = slice(max_lag, len(raw) - max_lag)
    errors = [
        np.sum((filtered[core] - raw[max_lag - lag : len(raw) - max_lag - lag]) ** 2)
        for lag in range(-max_lag, max_lag)
    ]
    return int(np.argmin(errors)) - max_lag


def test_parse_filter_and_errors():
    assert filtering.parse_filter("first:25") == filtering.FirstOrder(25.0)
    assert filtering.parse_filter("butter:2:3.5") == filtering.Butterworth(2, 3.5)
    with pytest.raises(InputError, match="butter:ORDER:CUTOFF_HZ"):
        filtering.parse_filter("lowpass")
    robot = planar3()
    z = np.zeros((10, 3))
    with pytest.raises(InputError, match=r"wrench must have shape \(N, 3\)"):
        filtering.bilinear_rows(robot, z, z, np.zeros((10, 6)), dt=1e-3)
    with pytest.raises(InputError, match="too fast"):
        filtering.bilinear_rows(robot, z, z, z, dt=1.0, spec=filtering.FirstOrder(100.0))


@pytest.mark.parametrize("stem", ["planar3", "panda"])
def test_central_difference_form_is_fourth_order_and_streams(stem):
    """L[F] = L[G] pi - L[D4 H] pi, two samples late: far tighter than the bilinear pair."""
    robot = planar3() if stem == "planar3" else bundled_robot(stem)
    q, dq, wrench, dt = _smooth_log(robot)
    spec = SPECS[1]
    rows, target, _ = filtering.central_rows(robot, q, dq, wrench, dt=dt, spec=spec)
    start = filtering.transient_samples(spec, dt, decades=9)
    residual = rows[start:] @ robot.nominal - target[start:]
    assert np.linalg.norm(residual) / np.linalg.norm(target[start:]) <= 1e-9
    state, parts = None, []
    for first in range(0, len(q), 777):
        r, t, state = filtering.central_rows(
            robot,
            q[first : first + 777],
            dq[first : first + 777],
            wrench[first : first + 777],
            dt=dt,
            spec=spec,
            state=state,
        )
        parts.append((r, t))
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), rows)
    np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), target)


def test_compiled_sosfilt_matches_scipy_and_streams():
    import scipy.signal

    pair = filtering.design(filtering.Butterworth(4, 7.0), 1e-3)
    x = np.random.default_rng(0).normal(size=(1000, 5))
    zi = filtering.steady_zi(pair.sos_l, x[0])
    expected, expected_zf = scipy.signal.sosfilt(pair.sos_l, x, axis=0, zi=zi)
    got, zf = filtering.sosfilt_time_major(pair.sos_l, x, zi)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(zf, expected_zf, rtol=1e-12, atol=1e-12)
    first, z1 = filtering.sosfilt_time_major(pair.sos_l, x[:400], zi)
    second, z2 = filtering.sosfilt_time_major(pair.sos_l, x[400:], z1)
    np.testing.assert_array_equal(np.concatenate([first, second]), got)
    np.testing.assert_array_equal(z2, zf)


def _designs():
    """Butterworth orders 1-10 over cutoffs and rates (both L and s L), and first-order filters."""
    for order in range(1, 11):
        for fc in (0.5, 1.0, 2.5, 5.0, 10.0, 20.0, 50.0, 123.4):
            for fs in (100.0, 250.0, 500.0, 1000.0, 2000.0, 8000.0):
                if 2 * np.pi * fc / fs <= 2.0:
                    yield filtering.Butterworth(order=order, cutoff_hz=fc), fs
    for lam in (1.0, 10.0, 31.4, 100.0, 500.0):
        for fs in (100.0, 1000.0, 8000.0):
            yield filtering.FirstOrder(bandwidth=lam), fs


def test_numpy_design_is_scipy_signal_to_the_last_bit():
    """ident.filtering.zpk against scipy.signal: every section and steady state bit-identical."""
    import scipy.signal

    from ident.filtering import zpk

    n = 0
    for spec, fs in _designs():
        if isinstance(spec, filtering.Butterworth):
            wc = 2 * np.pi * spec.cutoff_hz
            z, p, k = scipy.signal.butter(spec.order, wc, analog=True, output="zpk")
            ours = zpk.butter_analog_zpk(spec.order, wc)
            assert np.array_equal(ours[0], z) and np.array_equal(ours[1], p) and ours[2] == k
        z, p, k = spec.analog_zpk()
        expected = []
        for zeros in (z, np.append(z, 0.0)):  # L and s L
            expected.append(scipy.signal.zpk2sos(*scipy.signal.bilinear_zpk(zeros, p, k, fs)))
            sos = zpk.zpk2sos(*zpk.bilinear_zpk(zeros, p, k, fs))
            assert np.array_equal(sos, expected[-1]), (spec, fs)
            assert np.array_equal(zpk.sosfilt_zi(sos), scipy.signal.sosfilt_zi(expected[-1]))
            n += 1
        if np.max(np.abs(p)) / fs <= 2.0:  # what design() accepts
            pair = filtering.design(spec, 1.0 / fs)
            assert np.array_equal(pair.sos_l, expected[0])
            assert np.array_equal(pair.sos_sl, expected[1])
    assert n == 930


@pytest.mark.parametrize("spec", SPECS, ids=["first-order", "butterworth"])
def test_impulse_response_matches_scipy(spec):
    import scipy.signal

    pair = filtering.design(spec, 1e-3)
    impulse = np.zeros(5000)
    impulse[0] = 1.0
    expected = scipy.signal.sosfilt(pair.sos_l, impulse)
    got = filtering.impulse_response(pair.sos_l, 5000)
    # bit-identical here; the kernel's fastmath may contract to FMAs on other machines
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-16)
