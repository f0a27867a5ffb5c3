"""validate(): one held-out prediction and summary for the CLI and the job worker."""

from __future__ import annotations

import numpy as np
import pytest

from ident.identification import RowSpec, assess, identify, predict, validate
from ident.robot import planar3


@pytest.fixture(scope="module")
def logs():
    from tests.estimation.conftest import make_log

    robot = planar3()
    noise = [0.3, 0.3, 0.01]
    return make_log(robot, duration=6.0, wrench_noise=noise), make_log(
        robot, duration=4.0, seed=5, wrench_noise=noise
    )


def test_validate_attaches_the_summary_of_the_raw_wrench_prediction(logs):
    train, held_out = logs
    robot = planar3()
    est = identify([train], robot, method="wls")  # filtered rows
    validated, validation = validate(est, robot, held_out, name="run-2")
    summary = validation.summary
    assert validated.diagnostics["validation"] is summary and "validation" not in est.diagnostics
    assert {k: v for k, v in validated.diagnostics.items() if k != "validation"} == est.diagnostics
    assert summary["log"] == "run-2" and summary["form"] == "accel"  # the log has ddq
    t, measured, predicted = validation.prediction
    again = predict(est, robot, held_out, RowSpec(form="accel"))
    np.testing.assert_array_equal(predicted, again.predicted)
    np.testing.assert_array_equal(measured, held_out.wrench)  # raw wrenches, all samples
    rms = np.sqrt(np.mean((measured - predicted) ** 2, axis=0))
    np.testing.assert_allclose(summary["rms"], rms, rtol=1e-12)
    assert summary["groups"] == ["fx", "fy", "tz"] and summary["n_samples"] == t.size
    # a good estimate predicts the held-out wrench to the sensor noise
    np.testing.assert_allclose(summary["rms"], [0.3, 0.3, 0.01], rtol=0.1)


def test_without_accelerations_the_estimates_own_rows_are_compared(logs):
    train, held_out = logs
    robot = planar3()
    est = identify([train], robot, spec=RowSpec.parse("first:30"))
    validation = assess(est, robot, held_out.replace(ddq=None))
    assert validation.summary["form"] == "filtered" and "log" not in validation.summary
    t = validation.prediction.t
    assert t.size == held_out.n_samples - RowSpec.parse("first:30").trim_samples(held_out.dt)


def test_a_combined_estimate_is_validated_in_its_own_model(logs):
    train, held_out = logs
    robot = planar3()
    est = identify([train], robot, method="wls", spec=RowSpec.parse("accel", model="combined"))
    _, validation = validate(est, robot, held_out, name="v")
    assert validation.summary["groups"] == ["fx", "fy", "tz", "tau_joint1", "tau_joint2",
                                            "tau_joint3"]  # fmt: skip
    assert validation.prediction.predicted.shape == (held_out.n_samples, 6)
    np.testing.assert_array_equal(validation.prediction.measured[:, 3:], held_out.tau)
