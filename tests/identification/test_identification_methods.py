"""The method table: every method runs through it; unknown names and options are refused."""

from __future__ import annotations

import typing

import numpy as np
import pytest

from ident.baseparams import base_parameters
from ident.errors import InputError
from ident.estimation import (
    ConstrainedLeastSquares,
    GradientLaw,
    KalmanFilter,
    LeastSquares,
    RecursiveLeastSquares,
)
from ident.identification import (
    METHODS,
    IdentifyConfig,
    RowSpec,
    StreamIdentifier,
    check_log,
    identify,
    iter_rows,
    make_problem,
    method_named,
)
from ident.robot import planar3

CLASSES = {
    "ols": LeastSquares,
    "wls": LeastSquares,
    "constrained": ConstrainedLeastSquares,
    "irls": LeastSquares,  # fed the rows reweighted pass by pass (ident.identification.robust)
    "gradient": GradientLaw,
    "rls": RecursiveLeastSquares,
    "kalman": KalmanFilter,
}


@pytest.fixture(scope="module")
def log():
    from tests.estimation.conftest import make_log

    return make_log(planar3(), duration=6.0)


def test_the_table_holds_the_seven_methods_with_their_estimators():
    assert tuple(METHODS) == ("ols", "wls", "constrained", "irls", "gradient", "rls", "kalman")
    for name, method in METHODS.items():
        assert method.name == name and method.estimator is CLASSES[name]
        assert method.recursive == (name in ("gradient", "rls", "kalman"))
        assert method.passes == (name == "irls")
        assert method_named(name) is method
        assert "known" not in method.options and set(method.options) < set(
            method.estimator.param_names()
        )
    assert "weighting" not in METHODS["ols"].options  # the name says it
    assert "weighting" in METHODS["constrained"].options
    assert {"gain", "dt", "discretization", "record_every"} <= set(METHODS["gradient"].options)


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_builds_its_estimator_with_the_problems_known_values(name):
    robot = planar3()
    problem = make_problem(robot, RowSpec(form="accel"), {"beta2": 0.5})
    options = {"gain": 3.0, "forgetting": 0.99, "process_noise": 1e-9, "no_such_option": 1}
    estimator = METHODS[name].build(problem, options, 2e-3)
    assert type(estimator) is CLASSES[name]
    params = estimator.get_params()
    assert params["known"] == {1: 0.5}
    for option, value in options.items():  # passed on where taken, ignored elsewhere
        if option in METHODS[name].options:
            assert params[option] == value
    if name in ("ols", "wls", "irls"):
        assert params["weighting"] == {"irls": "wls"}.get(name, name)
        assert params["feature_names"][0].startswith("beta1 (")
    if name == "gradient":
        assert params["dt"] == 2e-3


def _direct(name, a, y, dt):
    """The method's estimator made by hand and fed the same rows."""
    if name == "gradient":  # the table's default gain: ~10 1/s per column on the first rows
        first = a[:4096]
        power = np.einsum("ngp,ngp->p", first, first) / first.shape[0]
        return GradientLaw(gain=10.0 / power, dt=dt).fit(a, y)
    params = {"ols": {"weighting": "ols"}, "wls": {"weighting": "wls"},
              "irls": {"weighting": "wls"}}.get(name, {})  # fmt: skip
    # irls on noise-free rows: no residual to down-weight, the wls fit
    return CLASSES[name](**params).fit(a, y)


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_identifies_noise_free_rows_through_the_table(log, name):
    robot = planar3()
    spec = RowSpec(form="accel")
    est = identify([log], robot, method=name, spec=spec)
    assert est.method == name and est.names == tuple(f"beta{j + 1}" for j in range(6))
    assert (est.path is not None) == METHODS[name].recursive
    if name != "constrained":  # the recursive ones from the side accumulation
        assert est.diagnostics["rank"] == 6
    problem = make_problem(robot, spec)
    parts = list(iter_rows(robot, check_log(robot, log, spec), spec, problem.reduce))
    a, y = np.concatenate([p.a for p in parts]), np.concatenate([p.y for p in parts])
    direct = _direct(name, a, y, log.dt)
    np.testing.assert_allclose(est.values, direct.coef_, rtol=1e-10, atol=1e-12)
    truth = base_parameters(robot).values(robot.nominal)
    if name == "gradient":  # converging in time: 6 s take the error down ~9x from the start
        assert np.linalg.norm(est.values - truth) < 0.2 * np.linalg.norm(truth)
        return
    tol = 1e-3 if name == "constrained" else 1e-6  # measured: 1.2e-4 (the solver) and 1e-8
    np.testing.assert_allclose(est.values, truth, rtol=tol)


def test_physical_consistency_runs_the_constrained_method_with_the_asked_weighting(log):
    robot = planar3()
    est = identify([log], robot, IdentifyConfig(method="wls", physical=True,
                                                spec=RowSpec(form="accel")))  # fmt: skip
    assert est.method == "constrained" and est.options["weighting"] == "wls"
    assert est.standard is not None and est.options["physical"] is True
    with pytest.raises(InputError, match="batch method, not 'rls'"):
        identify([log], robot, method="rls", physical=True)


def test_a_config_object_and_keywords_give_the_same_estimate(log):
    robot = planar3()
    config = IdentifyConfig(method="ols", spec=RowSpec(form="accel"), known={"beta6": 2.5})
    a = identify([log], robot, config)
    b = identify([log], robot, method="ols", spec=RowSpec(form="accel"), known={"beta6": 2.5})
    c = identify([log], robot, config, known=None)  # a keyword overrides the config's field
    np.testing.assert_array_equal(a.values, b.values)
    assert a.values[5] == 2.5 and c.values[5] != 2.5
    with pytest.raises(TypeError):
        identify([log], robot, mehtod="ols")


def test_unknown_method_is_an_input_error_listing_the_methods(log):
    for call in (
        lambda: method_named("magic"),
        lambda: identify([log], planar3(), method="magic"),
        lambda: StreamIdentifier(planar3(), method="magic"),
    ):
        with pytest.raises(InputError) as exc:
            call()
        assert "'magic'" in str(exc.value)
        assert all(repr(name) in str(exc.value) for name in METHODS)


def test_a_stream_refuses_options_its_estimator_does_not_take():
    with pytest.raises(InputError, match=r"unknown options \['forgetting'\] for method 'ols'"):
        StreamIdentifier(planar3(), method="ols", options={"forgetting": 0.9})
    with pytest.raises(InputError, match="record_every"):  # a stream records no path
        StreamIdentifier(planar3(), method="rls", options={"record_every": 1})
    StreamIdentifier(
        planar3(), method="rls", options={"initial_covariance": 1e4, "update": "joseph"}
    )


def test_the_service_offers_the_tables_methods():
    from ident_service.schemas import EstimateRequest
    from ident_service.stream_protocol import StreamConfig

    http = typing.get_args(EstimateRequest.model_fields["method"].annotation)
    ws = typing.get_args(StreamConfig.model_fields["method"].annotation)
    assert set(http) == set(METHODS)
    # a cvxpy solve per report, passes over all the rows: batch only
    assert set(ws) == set(METHODS) - {"constrained", "irls"}
