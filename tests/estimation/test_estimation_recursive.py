"""Recursive estimators: frozen-state steps, convergence to batch, the paper's gradient law."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident.errors import InputError
from ident.estimation import (
    GradientLaw,
    KalmanFilter,
    LeastSquares,
    RecursiveLeastSquares,
    gradient_step,
    initial_state,
    rls_step,
)
from tests.conftest import DATA


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6000, 3, 5))
    x = np.array([0.3, 1.5, -2.0, 0.7, 1.1])
    return a, a @ x + 0.05 * rng.normal(size=(6000, 3)), x


def test_step_functions_are_pure_and_chunking_is_exact(data):
    a, y, _ = data
    s0 = initial_state(5, 3, covariance=1e6)
    s_one, path_one = rls_step(s0, a, y, record_every=10)
    s = s0
    paths = []
    for start in range(0, a.shape[0], 777):
        s, p = rls_step(s, a[start : start + 777], y[start : start + 777], record_every=10)
        paths.append(p)
    assert np.array_equal(s.coef, s_one.coef) and np.array_equal(s.covariance, s_one.covariance)
    assert np.array_equal(np.concatenate(paths), path_one)
    assert not s0.coef.any() and s0.n_samples == 0  # the input state is untouched
    with pytest.raises(ValueError):
        s.coef[0] = 1.0  # frozen arrays


@pytest.mark.parametrize("update", ["joseph", "standard"])
def test_rls_and_kalman_converge_to_the_batch_solution(data, update):
    a, y, _ = data
    batch = LeastSquares().fit(a, y)
    for est in (RecursiveLeastSquares(update=update), KalmanFilter(update=update)):
        est.fit(a, y)
        np.testing.assert_allclose(est.coef_, batch.coef_, rtol=1e-8, atol=1e-10)
        # with unit noise variance P is (A^T A)^-1: scaled by sigma^2 it is the batch covariance
        rss = np.sum(batch.residual_rms_**2) * a.shape[0]
        sigma2 = rss / (a.shape[0] * a.shape[1] - a.shape[2])
        np.testing.assert_allclose(
            est.covariance_ * sigma2,
            batch.covariance_,
            rtol=1e-4,
            atol=1e-6 * batch.std_.max() ** 2,
        )
        eig = np.linalg.eigvalsh(est.covariance_)
        assert eig.min() > 0


def test_rls_forgetting_tracks_a_parameter_change_and_bounds_the_covariance():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(8000, 2, 3))
    x1, x2 = np.array([1.0, 2.0, 3.0]), np.array([1.5, 2.0, 2.0])
    y = np.concatenate([a[:4000] @ x1, a[4000:] @ x2]) + 0.01 * rng.normal(size=(8000, 2))
    plain = RecursiveLeastSquares().fit(a, y)
    forget = RecursiveLeastSquares(forgetting=0.99, max_trace=10.0).fit(a, y)
    assert np.abs(forget.coef_ - x2).max() < 0.01
    assert np.abs(plain.coef_ - x2).max() > 0.1  # no forgetting: averages both regimes
    # no excitation: the covariance winds up without a bound, stays bounded with one
    idle = np.zeros((5000, 2, 3))
    wound = RecursiveLeastSquares(forgetting=0.99).fit(idle, np.zeros((5000, 2)))
    bounded = RecursiveLeastSquares(forgetting=0.99, max_trace=10.0).fit(idle, np.zeros((5000, 2)))
    assert np.trace(bounded.covariance_) <= 10.0 + 1e-9
    assert np.trace(wound.covariance_) > 1e10


def test_kalman_random_walk_tracks_a_drifting_parameter():
    rng = np.random.default_rng(1)
    n = 6000
    a = rng.normal(size=(n, 2, 2))
    drift = np.column_stack([np.linspace(0.0, 1.0, n), np.ones(n)])
    y = np.einsum("ngp,np->ng", a, drift) + 0.01 * rng.normal(size=(n, 2))
    kf = KalmanFilter(process_noise=[1e-7, 0.0], noise_var=1e-4).fit(a, y)
    assert abs(kf.coef_[0] - 1.0) < 0.01 and abs(kf.coef_[1] - 1.0) < 0.005


def test_gradient_law_converges_on_exciting_data(data):
    a, y, _ = data
    est = GradientLaw(gain=2.0, dt=1e-2).fit(a, y)
    batch = LeastSquares().fit(a, y)
    np.testing.assert_allclose(est.coef_, batch.coef_, atol=0.02)


def test_gradient_exact_discretization_is_stable_where_euler_diverges():
    # one direction with rate 5000 1/s at dt = 1 ms: forward Euler's |1 - 5| > 1 diverges
    a = np.tile(np.array([[[1.0, 0.0], [0.0, 0.01]]]), (200, 1, 1))
    x = np.array([2.0, -1.0])
    y = a @ x
    gain = [5000.0, 5000.0]
    exact = GradientLaw(gain=gain, dt=1e-3, discretization="exact").fit(a, y)
    midpoint = GradientLaw(gain=gain, dt=1e-3).fit(a, y)
    implicit = GradientLaw(gain=gain, dt=1e-3, discretization="implicit").fit(a, y)
    euler = GradientLaw(gain=gain, dt=1e-3, discretization="euler").fit(a, y)
    assert abs(exact.coef_[0] - 2.0) < 1e-12 and abs(implicit.coef_[0] - 2.0) < 1e-6
    assert not np.isfinite(euler.coef_[0]) or abs(euler.coef_[0]) > 1e10
    # the slow direction: rate 0.5 1/s over 0.2 s, exactly 1 - exp(-0.1) of the way
    assert exact.coef_[1] == pytest.approx(-(1 - np.exp(-0.1)), rel=1e-9)
    # midpoint: 199 intervals between 200 samples (the estimate is at the last sample's time)
    assert midpoint.coef_[1] == pytest.approx(-(1 - np.exp(-0.5 * 0.199)), rel=1e-9)


def test_gradient_step_validates_its_arguments(data):
    a, y, _ = data
    s = initial_state(5, 3)
    with pytest.raises(InputError, match="discretization"):
        gradient_step(s, a, y, gain=1.0, dt=1e-3, discretization="rk4")
    with pytest.raises(InputError, match="dt"):
        gradient_step(s, a, y, gain=1.0, dt=0.0)
    with pytest.raises(InputError, match="covariance"):
        rls_step(s, a, y)


@pytest.mark.parametrize(
    "make, says",
    [
        (lambda: RecursiveLeastSquares(forgetting="nan"), "forgetting must be a number"),
        (lambda: RecursiveLeastSquares(forgetting=float("nan")), "forgetting must be in"),
        (lambda: RecursiveLeastSquares(forgetting=[0.9, 0.9]), "forgetting must be one number"),
        (lambda: RecursiveLeastSquares(max_trace="big"), "max_trace must be a number"),
        (lambda: RecursiveLeastSquares(noise_var="x"), "noise_var must be numbers"),
        (lambda: RecursiveLeastSquares(noise_var=[1.0, 2.0]), "noise_var must be 3 positive"),
        (lambda: RecursiveLeastSquares(initial_covariance=0.0), "positive definite"),
        (lambda: RecursiveLeastSquares(initial_covariance=[1, 1, 0, 1, 1]), "positive definite"),
        (lambda: KalmanFilter(initial_covariance=-1.0), "positive semidefinite"),
        (lambda: KalmanFilter(process_noise=["a"] * 5), "process_noise must be numbers"),
        (lambda: GradientLaw(gain="fast"), "gain must be numbers"),
        (lambda: GradientLaw(dt="1ms"), "dt must be a number"),
    ],
)
def test_recursive_options_that_are_not_numbers_or_not_positive_are_input_errors(data, make, says):
    """A wrong option is an InputError naming it, never a TypeError from a comparison or an
    estimate of zeros with std 0 (P0 = 0 says "the parameters are known to be 0")."""
    a, y, _ = data
    with pytest.raises(InputError, match=says):
        make().fit(a[:100], y[:100])


def test_recursive_options_positive_control(data):
    a, y, x = data
    for estimator in (
        RecursiveLeastSquares(forgetting=1, initial_covariance=[1e6] * 5, noise_var=[1, 1, 1]),
        KalmanFilter(process_noise=[0.0] * 5),
    ):
        sigma = 0.05 / np.sqrt(y.size)  # the noise's, per parameter (a ~ N(0, 1))
        np.testing.assert_allclose(estimator.fit(a, y).coef_, x, atol=4 * sigma)


@pytest.mark.slow
def test_gradient_law_on_the_simulators_paper_log_reproduces_its_convergence():
    """Section VI-A: replaying Eq. 6 on the simulator's log gives the simulator's estimates.

    The paper's expectation: the first moments within 2 % at 12 s, two weakly excited
    directions of beta staying off.
    """
    import ident.simulate.core as sim
    from ident.baseparams import base_parameters
    from ident.control import Parameterization, PDPlus
    from ident.identification import RowSpec, identify
    from ident.robot import planar3
    from ident.simulate.estimator import OnlineGradientLaw as OnlineGradient
    from ident.trajectory import paper_maneuver

    robot = planar3()
    gain = [12.0, 3.0, 10.0, 3.0, 55.0, 15.0]
    param = Parameterization.from_base(base_parameters(robot))
    res = sim.simulate(robot, PDPlus(kp=10.0, kd=5.0), paper_maneuver(3), param,
                       estimator=OnlineGradient(gain=gain),
                       config=sim.SimulationConfig(rate=1000.0))  # fmt: skip
    est = identify(
        [res.log], robot, method="gradient", spec=RowSpec(form="accel"),
        options={"gain": gain, "record_every": 1}, true_params=robot.nominal,
    )  # fmt: skip
    true = est.true_values
    path = np.asarray(est.path["values"])
    t = np.asarray(est.path["t"])
    ref_file = DATA / "reference" / "paper_reference.json"
    reference = json.loads(ref_file.read_text())["VI_A_pdplus_online"]["estimates"]
    for when in (3.0, 6.0, 12.0):
        i = int(np.argmin(np.abs(t - when)))
        offline = path[i]
        online = res.at(when)
        assert np.all(np.abs(offline - online) <= 0.005 * np.abs(true)), (when, offline, online)
        # the independent reference simulation of the paper's Section VI-A
        paper = np.array(reference[f"t={when:g}"])
        assert np.all(np.abs(offline - paper) <= 0.005 * paper), (when, offline, paper)
    final = est.values
    rel = np.abs(final - true) / np.abs(true)
    assert np.all(rel[[1, 3, 5]] < 0.02), rel  # first moments (mx3, mx2 + m3, mx1 + ...)
    assert rel.max() > 0.02  # the weakly excited directions are not hidden
    assert est.diagnostics["scaled_condition_number"] > 10.0
