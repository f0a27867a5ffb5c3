"""Known parameters come back exactly as given, bit for bit, from every method.

A known value is assigned into the estimate from the user's number, never read back from a
solver (cvxpy meets its equality constraints to a tolerance, in scaled variables) nor
recomputed by a product: ``values[k] == given`` with ``==``, its std exactly 0 and its
covariance row and column exactly 0. The methods are enumerated from the method table
(:data:`ident.identification.METHODS`, plus the physically consistent fit), so a new method is
covered without touching this file. The values are chosen not to survive arithmetic: 0.1, 1/3,
2.5, -7.25 (``u = x * scale`` then ``u / scale`` changes them in the last bit).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.estimation import ConstrainedLeastSquares, Estimate
from ident.estimation.base import BatchEstimator
from ident.identification import METHODS, StreamIdentifier, identify
from ident.robot import datasets_dir, planar3

#: regressor columns and their known values, for the estimators on random rows
KNOWN_COLUMNS = {0: 2.0, 2: 0.1, 3: 1 / 3, 5: -7.25}
#: known base parameters of planar3 (near the truth, so that the physical fit is feasible)
KNOWN_BASE = {"beta1": 1 / 3, "beta2": 0.1, "beta6": 2.5}
#: every method of the table, then the physically consistent fit (constrained + physical)
CASES = [*METHODS, "physical"]


def _assert_exact_known(values, std, covariance, known: dict[int, float]) -> None:
    """``values[k] == v`` bit for bit, std and the covariance's row and column exactly 0."""
    values = np.asarray(values)
    for k, v in known.items():
        assert values[k] == v, (k, values[k], v)
        if std is not None:
            assert np.asarray(std)[k] == 0.0, (k, np.asarray(std)[k])
        if covariance is not None:
            cov = np.asarray(covariance)
            assert np.all(cov[k, :] == 0.0) and np.all(cov[:, k] == 0.0), (k, cov[k], cov[:, k])


def _base(known: dict[str, float]) -> dict[int, float]:
    return {int(name.removeprefix("beta")) - 1: v for name, v in known.items()}


@pytest.fixture(scope="module")
def rows():
    rng = np.random.default_rng(11)
    a = rng.normal(size=(2000, 3, 7))
    x = np.array([2.0, -1.0, 0.1, 1 / 3, 0.75, -7.25, 3.0])
    return a, a @ x + rng.normal(size=(2000, 3)) * [0.05, 0.1, 0.2]


# -- the estimators of the table on random rows ------------------------------------------------
@pytest.mark.parametrize("name", list(METHODS))
def test_the_estimator_of_every_method_returns_known_values_as_given(name, rows):
    a, y = rows
    est = METHODS[name].estimator(known=KNOWN_COLUMNS)
    if "record_every" in est.param_names():
        est.set_params(record_every=100)
    est.fit(a, y, chunk_size=777)
    _assert_exact_known(est.coef_, est.std_, est.covariance_, KNOWN_COLUMNS)
    if "record_every" in est.param_names():  # the recorded path too
        for k, v in KNOWN_COLUMNS.items():
            assert np.all(est.path_[:, k] == v)
    assert np.all(np.isfinite(est.coef_))


@pytest.mark.parametrize(
    "name", [n for n, m in METHODS.items() if issubclass(m.estimator, BatchEstimator)]
)
def test_merged_accumulations_return_known_values_as_given(name, rows):
    a, y = rows
    cls = METHODS[name].estimator
    parts = [cls(known=KNOWN_COLUMNS).partial_fit(a[s], y[s])
             for s in (slice(0, 600), slice(600, 1300), slice(1300, None))]  # fmt: skip
    merged = parts[0].accumulation_.merge(parts[1].accumulation_).merge(parts[2].accumulation_)
    est = cls(known=KNOWN_COLUMNS).from_accumulation(merged, a.shape[0])
    _assert_exact_known(est.coef_, est.std_, est.covariance_, KNOWN_COLUMNS)
    whole = cls(known=KNOWN_COLUMNS).fit(a, y)
    np.testing.assert_allclose(est.coef_, whole.coef_, rtol=1e-12)


def test_physical_fit_of_unexcited_data_gives_known_values_zero_std(rows):
    a, y = rows
    a = a.copy()
    a[:, :, 1] = 0.0  # column 1 unseen: no unconstrained covariance, the physics decides
    base_matrix = np.eye(7, 10)  # the columns are the first 7 parameters of one link
    est = ConstrainedLeastSquares(known=KNOWN_COLUMNS, physical=True, base_matrix=base_matrix,
                                  prior=np.array([2.0, 0, 0.1, 0.3, 12, -7, 12, 0, 0, 20]),
                                  standard_known={9: 20.5}).fit(a, y)  # fmt: skip
    assert est.standard_[9] == 20.5
    _assert_exact_known(est.coef_, est.std_, est.covariance_, KNOWN_COLUMNS)
    free = [i for i in range(a.shape[2]) if i not in KNOWN_COLUMNS]
    assert np.all(np.isnan(est.std_[free]))
    # the residuals stated are those of the vector returned
    resid = y - a @ est.coef_
    np.testing.assert_allclose(est.residual_rms_, np.sqrt(np.mean(resid**2, axis=0)), rtol=1e-9)


# -- identification: batch, recursive, physical, merged logs, streaming -------------------------
@pytest.fixture(scope="module")
def logs():
    from tests.estimation.conftest import make_log

    robot = planar3()
    return [make_log(robot, duration=d, seed=s, wrench_noise=[0.3, 0.3, 0.01])
            for s, d in enumerate((4.0, 3.0, 3.5))]  # fmt: skip


def _config(case: str) -> dict:
    if case == "physical":
        return {"method": "constrained", "physical": True, "prior": planar3().nominal}
    return {"method": case}


@pytest.mark.parametrize("case", CASES)
def test_identify_returns_known_base_parameters_as_given(case, logs):
    robot = planar3()
    # several logs: the batch methods merge their accumulations (the cluster's reduction)
    est = identify(logs, robot, known=KNOWN_BASE, **_config(case))
    known = _base(KNOWN_BASE)
    # the gradient law too (no covariance, NaN std elsewhere): a known value has std 0
    _assert_exact_known(est.values, est.std, est.covariance, known)
    again = Estimate.from_json(est.to_json())  # and through the JSON
    _assert_exact_known(again.values, again.std, again.covariance, known)
    if case == "physical":
        assert est.standard is not None
        for name, v in robot.known.items():  # the robot's own known standard parameters
            assert est.standard[robot.param_index(name)] == v


def test_physical_fit_returns_known_standard_parameters_as_given(logs):
    robot = planar3()
    known = {"m3": 1.1, "mx3": 0.55, "beta1": 1 / 3}
    est = identify(logs, robot, known=known, **_config("physical"))
    for name in ("m3", "mx3", "my1", "my2", "my3"):
        given = known.get(name, robot.known.get(name))
        assert est.standard[robot.param_index(name)] == given, name
        assert est.known[name] == given
    _assert_exact_known(est.values, est.std, est.covariance, {0: 1 / 3})
    assert est.standard_by_link()["link3"]["m"] == 1.1


@pytest.mark.parametrize("case", CASES)
def test_a_stream_returns_known_base_parameters_as_given(case, logs):
    log = logs[0]
    config = _config(case)
    options = {"physical": True, "prior": planar3().nominal} if case == "physical" else {}
    ident = StreamIdentifier(planar3(), method=config["method"], options=options,
                             known=KNOWN_BASE, dt=log.dt)  # fmt: skip
    for lo in range(0, log.n_samples, 1300):
        sl = slice(lo, lo + 1300)
        ident.feed(log.t[sl], log.q[sl], log.dq[sl], log.wrench[sl])
    report = ident.report()
    _assert_exact_known(report.values, report.std, None, _base(KNOWN_BASE))


# -- the command line --------------------------------------------------------------------------
def test_cli_constrained_fit_writes_the_known_value_as_given(tmp_path):
    out = tmp_path / "est.json"
    log = datasets_dir() / "logs" / "planar3_excitation.mcap"
    result = CliRunner().invoke(app, [
        "identify", str(log), "--robot", "planar3", "--method", "constrained",
        "--known", "beta6=2.5", "--out", str(out),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "2.5000000000000004" not in result.output
    data = json.loads(out.read_text())
    k = data["names"].index("beta6")
    assert data["values"][k] == 2.5 and data["std"][k] == 0.0
    assert all(row[k] == 0.0 for row in data["covariance"]) and set(data["covariance"][k]) == {0.0}
    assert data["options"]["known_base"] == {"beta6": 2.5}
