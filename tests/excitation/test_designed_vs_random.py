"""Identification on a simulated run of the designed trajectory is more precise than on its
random Fourier start: same robot (the bundled Panda), same noise, same duration, same
harmonics. The design minimizes ``-log det`` of the column-scaled information matrix, so the
claim checked is on the covariance's volume (the geometric mean of the std ratios) and that no
parameter gets worse."""

from __future__ import annotations

import numpy as np
import pytest

from ident.excitation import design_excitation
from ident.identification import RowSpec, identify
from ident.robot import load_robot
from ident.simulate import SensorModel
from ident.simulate.experiments import tracking_run

NOISE = [0.5, 0.5, 0.5, 0.02, 0.02, 0.02]  # N, N·m


def std_ratios(seed=0):
    panda = load_robot("panda")
    design = design_excitation(panda, "wrench", max_acceleration=6.0, seed=seed, duration=4.0,
                               harmonics=4, max_iterations=30, criterion_rate=25.0)  # fmt: skip
    estimates = []
    for traj in (design.trajectory, design.initial):
        run = tracking_run(panda, traj, controller="computed-torque",
                           sensors=SensorModel(wrench_noise=NOISE, seed=3))  # fmt: skip
        estimates.append(identify([run.log], panda, method="ols", spec=RowSpec.parse("none"),
                                  true_params=panda.nominal))  # fmt: skip
    designed, random = estimates
    return designed, random, designed.std / random.std


@pytest.fixture(scope="module")
def compared():
    return std_ratios()


def test_designed_run_reports_smaller_standard_deviations(compared):
    designed, random, ratio = compared
    assert designed.names == random.names and ratio.size == 48
    # measured: geometric mean 0.34, median 0.35, max 0.9999 (the total mass, seen through the
    # constant weight on fz as much as through the motion)
    assert np.exp(np.mean(np.log(ratio))) < 0.5
    assert np.median(ratio) < 0.5
    assert ratio.max() < 1.0 + 1e-3
    # the reported std is honest on both runs: the errors are within a few sigma
    for est in (designed, random):
        assert np.max(np.abs(est.values - est.true_values) / est.std) < 5
