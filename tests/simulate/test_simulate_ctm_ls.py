"""Computed torque with the online least-squares law on the base wrench (Ciliz-Narendra).

Independent check: the continuous least-squares law integrates to the regularized least
squares of the run, ``theta(t) = (P0^-1 + int W^T W)^-1 (P0^-1 theta0 + int W^T F)``, computed
here from the logged signals with the trapezoidal rule.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid
from typer.testing import CliRunner

from ident.baseparams import base_parameters
from ident.cli import app
from ident.control import Parameterization
from ident.errors import InputError
from ident.regressors import base_wrench, sensor_rows
from ident.robot import planar3
from ident.simulate import OnlineLeastSquares
from ident.simulate.experiments import CTM_LS_GAINS, ctm_least_squares, leg_rms, run_experiment


@pytest.fixture(scope="module")
def run():
    return ctm_least_squares(safety=0.5)


def test_estimates_converge_to_the_true_base_parameters(run):
    true = run.true_values
    rel = np.abs(run.estimates - true) / np.abs(true)
    assert rel[0].max() == pytest.approx(0.5)  # the prior: half the true values
    assert rel[-1].max() < 0.03  # measured 0.26 %: the weakest direction (eigenvalue 0.025)
    assert rel[run.time >= 1.0].max() < 0.03  # converged within the first second


def test_tracking_error_decreases_as_the_model_is_learned(run):
    legs = leg_rms(run, run.tracking_error).max(axis=1)
    assert legs.shape == (4,)
    assert legs[-1] < legs[0] / 20 and legs[-1] < 5e-4  # measured 1.0e-2 -> 5.2e-5 rad
    assert np.all(np.diff(legs[:2]) < 0)


def test_the_estimate_is_the_regularized_least_squares_of_the_run(run):
    robot, param = run.robot, run.parameterization
    x = sensor_rows(robot, base_wrench(robot, run.q, run.dq, run.ddq))
    w = x @ param.matrix
    f = run.wrench_sensor - x @ param.offset
    dt = float(run.time[1] - run.time[0])
    gram = trapezoid(np.einsum("nki,nkj->nij", w, w), dx=dt, axis=0)
    moment = trapezoid(np.einsum("nki,nk->ni", w, f), dx=dt, axis=0)
    p0_inv = np.eye(param.n) / CTM_LS_GAINS["p0"]
    expected = np.linalg.solve(p0_inv + gram, p0_inv @ run.estimates[0] + moment)
    scale = np.abs(run.true_values).max()
    assert np.abs(run.estimates[-1] - expected).max() / scale < 1e-4  # measured 6.7e-6


def test_a_bad_p0_is_refused_and_the_experiment_runs_by_name(tmp_path):
    robot = planar3()
    param = Parameterization.from_base(base_parameters(robot))
    with pytest.raises(InputError, match="P0 must be positive"):
        OnlineLeastSquares(gain=-1.0).kernel_spec(robot, param)
    short = run_experiment("computed-torque-ls", duration=1.0)
    assert short.info["controller"] == "ComputedTorque" and short.time[-1] == pytest.approx(1.0)
    out = tmp_path / "ctm.csv"
    result = CliRunner().invoke(app, ["simulate", "--controller", "computed-torque-ls",
                                      "--duration", "3", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert out.exists() and "at the end" in result.output
    bad = CliRunner().invoke(app, ["simulate", "--controller", "computed-torque-ls",
                                   "--trajectory", str(out), "--out", str(out)])  # fmt: skip
    assert bad.exit_code == 1 and "drop --trajectory" in bad.output
