"""cvxpy on the R factor: agreement with the closed form, bounds, physical consistency."""

from __future__ import annotations

import numpy as np
import pytest

from ident.baseparams import base_parameters
from ident.errors import SolverError
from ident.estimation import ConstrainedLeastSquares, LeastSquares
from ident.identification import RowSpec, identify, predict
from ident.params import is_physically_consistent, min_pseudo_inertia_eigenvalues
from ident.robot import load_robot


def _problem(seed=0, n=3000, g=3, p=8, noise=0.1):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, g, p)) * rng.uniform(0.1, 10.0, size=p)
    x = rng.normal(size=p)
    return a, a @ x + noise * rng.normal(size=(n, g)), x


@pytest.mark.parametrize("weighting", ["ols", "wls"])
def test_cvxpy_matches_the_closed_form_partition_on_unconstrained_problems(weighting):
    a, y, x = _problem()
    known = {1: x[1], 5: x[5], 6: -0.3}
    closed = LeastSquares(known=known, weighting=weighting).fit(a, y)
    cvx = ConstrainedLeastSquares(known=known, weighting=weighting).fit(a, y)
    assert cvx.status_ == "optimal" and cvx.solver_ == "CLARABEL"
    rel = np.abs(cvx.coef_ - closed.coef_) / np.abs(closed.coef_)
    assert rel.max() <= 1e-8, rel
    assert [cvx.coef_[k] for k in known] == pytest.approx(list(known.values()), abs=1e-12)


def test_bounds_are_active_and_respected():
    a, y, x = _problem()
    lower = {0: x[0] + 0.5}
    upper = {3: x[3] - 0.5}
    est = ConstrainedLeastSquares(lower=lower, upper=upper).fit(a, y)
    assert est.coef_[0] >= lower[0] - 1e-9 and est.coef_[0] == pytest.approx(lower[0], abs=1e-7)
    assert est.coef_[3] <= upper[3] + 1e-9 and est.coef_[3] == pytest.approx(upper[3], abs=1e-7)


def test_infeasible_problem_raises_solver_error():
    a, y, _ = _problem()
    with pytest.raises(SolverError, match="CLARABEL"):
        ConstrainedLeastSquares(lower={0: 1.0}, upper={0: 0.0}).fit(a, y)


def test_scs_fallback_is_used_when_asked_first():
    a, y, _ = _problem()
    est = ConstrainedLeastSquares(solver="SCS").fit(a, y)
    closed = LeastSquares().fit(a, y)
    assert est.solver_ == "SCS"
    np.testing.assert_allclose(est.coef_, closed.coef_, rtol=1e-4, atol=1e-5)


@pytest.fixture(scope="module")
def rpr():
    return load_robot("rpr")


def test_physical_fit_returns_consistent_standard_parameters_and_their_base_parameters(synth, rpr):
    log = synth.make_log(
        rpr, duration=8.0, wrench_noise=[0.5, 0.5, 0.5, 0.02, 0.02, 0.02][: len(rpr.sensor.axes)]
    )
    est = identify([log], rpr, method="constrained", physical=True, prior=rpr.nominal,
                   spec=RowSpec(form="accel"))  # fmt: skip
    assert est.standard is not None
    assert is_physically_consistent(est.standard, tol=1e-9)
    bp = base_parameters(rpr, known=rpr.known)
    np.testing.assert_allclose(bp.values(est.standard), est.base_values, atol=1e-7)
    assert est.diagnostics["status"] in ("optimal", "optimal_inaccurate")


@pytest.mark.slow
def test_constrained_fit_predicts_held_out_wrenches_at_least_as_well_when_ols_is_inconsistent(
    synth, rpr
):
    k = len(rpr.sensor.axes)
    spec = RowSpec(form="accel")
    val = synth.make_log(rpr, duration=10.0, seed=99)
    found = 0
    for seed in range(12):
        train = synth.make_log(rpr, duration=0.5, seed=seed, wrench_noise=[4.0] * k, amp=0.3)
        ols = identify([train], rpr, method="ols", spec=spec)
        # OLS base parameters have no consistent standard parameters behind them when the
        # physical fit cannot reproduce them
        phys = identify([train], rpr, method="constrained", physical=True, prior=rpr.nominal,
                        spec=spec)  # fmt: skip
        assert np.all(min_pseudo_inertia_eigenvalues(phys.standard) >= -1e-9)
        gap = np.linalg.norm(phys.base_values - ols.base_values)
        if gap < 1e-3 * np.linalg.norm(ols.base_values):
            continue  # OLS was already consistent on this draw
        found += 1
        _, meas, pred_ols = predict(ols, rpr, val, spec)
        _, _, pred_phys = predict(phys, rpr, val, spec)
        rms_ols = np.sqrt(np.mean((meas - pred_ols) ** 2))
        rms_phys = np.sqrt(np.mean((meas - pred_phys) ** 2))
        assert rms_phys <= rms_ols * 1.0001, (seed, rms_phys, rms_ols)
    assert found >= 3


def test_accepted_statuses_are_cvxpys_and_the_module_does_not_import_it():
    """The module names cvxpy's statuses without importing cvxpy (loaded by the fits)."""
    import subprocess
    import sys

    import cvxpy as cp

    from ident.estimation import constrained

    assert constrained.ACCEPTED == (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    code = "import sys, ident.estimation.constrained; print('cvxpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
