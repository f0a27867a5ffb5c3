"""The gravity model: base parameters of static postures, level and tilted bases.

Counts, derived from the physics and asserted exactly:

- planar3 moves in the horizontal plane (joint axes along gravity) and its sensor measures
  ``fx, fy, tz``: on a level base the weight acts on ``fz, tx, ty`` only, so nothing is
  identifiable. Tilted (gravity with a component in the plane), the in-plane weight of every
  link adds ``fx, fy`` and a moment about z: the first moments along each link
  (``mx3``, ``mx2 + l2 m3``, ``mx1 + l1 (m2 + m3)``; the ``my`` are known 0 in the description)
  and the total mass from the force: 4.
- the Panda (all six axes): level, 15 (the total mass from ``fz``, and the 14 first-moment
  groupings two per link that a vertical weight turns); a tilt adds ``mz1``, link 1's first
  moment along joint 1's axis, which is parallel to a level base's gravity and so never has a
  lever arm: 16.
"""

from __future__ import annotations

import numpy as np
import pytest

from ident.baseparams import base_parameters
from ident.errors import InputError, NotExcitedError
from ident.identification import IdentifyConfig, RowSpec, StreamIdentifier, identify, validate
from ident.robot import load_robot, planar3
from ident.simulate.postures import PostureConfig, posture_log

LEVEL = np.array([0.0, 0.0, -9.81])
TILTS = (
    LEVEL,
    np.array([0.0, 9.81 * np.sin(0.3), -9.81 * np.cos(0.3)]),
    np.array([9.81 * np.sin(0.3), 0.0, -9.81 * np.cos(0.3)]),
)
GRAVITY = RowSpec.parse(model="gravity")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def logs_under(robot, gravities, **options):
    options = {"n_postures": 12, "hold": 0.05, "move": 0.05, **options}
    return [
        posture_log(robot, PostureConfig(seed=i, **options), gravity=g)
        for i, g in enumerate(gravities)
    ]


def relative_error(est):
    true = est.true_values
    return np.max(np.abs(est.values - true) / np.abs(true))


def test_planar3_level_identifies_nothing_and_the_error_says_tilt():
    robot = planar3()
    assert base_parameters(robot, "gravity").n_base == 0
    with pytest.raises(NotExcitedError, match="tilted base"):
        identify(logs_under(robot, [LEVEL]), robot, spec=GRAVITY)


def test_planar3_tilted_recovers_the_four_gravity_parameters():
    robot = planar3()
    est = identify(logs_under(robot, TILTS), robot, method="ols", spec=GRAVITY,
                   log_gravity=TILTS, true_params=robot.nominal)  # fmt: skip
    assert est.expressions == ("mx3", "mx2 + 1*m3", "mx1 + 1*m2 + 1*m3", "m1 + 1*m2 + 1*m3")
    assert relative_error(est) < 1e-9  # measured ~4e-15
    assert est.options["log_gravity"][1] == pytest.approx(TILTS[1].tolist())


def test_panda_tilt_identifies_mz1_on_top_of_the_level_fifteen(panda):
    level = identify(logs_under(panda, [LEVEL]), panda, method="ols", spec=GRAVITY,
                     true_params=panda.nominal)  # fmt: skip
    tilted = identify(logs_under(panda, TILTS), panda, method="ols", spec=GRAVITY,
                      log_gravity=TILTS, true_params=panda.nominal)  # fmt: skip
    assert level.values.size == 15 and tilted.values.size == 16
    assert set(tilted.expressions) - set(level.expressions) == {"mz1"}
    assert relative_error(level) < 1e-9 and relative_error(tilted) < 1e-9  # measured ~1e-12


def test_the_static_samples_are_the_held_ones(panda):
    log = posture_log(panda, PostureConfig(n_postures=10, hold=0.05, move=0.1))
    est = identify([log], panda, method="ols", spec=GRAVITY)
    assert est.data["n_samples_used"] == int(np.sum(log.metadata["static"])) == 500
    # a threshold above the moves' speed takes moving samples: a worse fit
    loose = identify([log], panda, method="ols", spec=RowSpec.parse(model="gravity",
                     static_threshold=100.0))  # fmt: skip
    assert loose.data["n_samples_used"] == log.n_samples
    assert max(loose.diagnostics["residual_rms"]) > 1e3 * max(est.diagnostics["residual_rms"])


def test_noisy_postures_std_covers_the_error_and_validates(panda):
    noise = 0.05
    logs = logs_under(panda, TILTS, wrench_noise=noise, n_postures=20, hold=0.1)
    est = identify(logs, panda, method="ols", spec=GRAVITY, log_gravity=TILTS,
                   true_params=panda.nominal)  # fmt: skip
    z = (est.values - est.true_values) / est.std
    assert np.max(np.abs(z)) < 5
    assert max(est.diagnostics["residual_rms"]) == pytest.approx(noise, rel=0.1)
    held_out = posture_log(panda, PostureConfig(n_postures=4, hold=0.05, seed=9), gravity=TILTS[2])
    _, validation = validate(est, panda.replace(gravity=TILTS[2]), held_out, name="held")
    assert max(validation.summary["rms"]) < 1.2 * noise


def test_a_gravity_per_log_must_match_the_logs(panda):
    with pytest.raises(InputError, match="one per log"):
        identify(logs_under(panda, TILTS[:2]), panda, spec=GRAVITY, log_gravity=TILTS)
    with pytest.raises(InputError, match="finite"):
        identify(logs_under(panda, [LEVEL]), panda, spec=GRAVITY, log_gravity=[[0, 0, np.nan]])
    with pytest.raises(InputError, match="joint-side"):
        RowSpec.parse(model="gravity", friction="viscous")
    with pytest.raises(InputError, match="static_threshold"):
        RowSpec.parse(model="gravity", static_threshold=0.0)


def test_recursive_methods_and_a_stream_give_the_batch_estimate(panda):
    logs = logs_under(panda, [LEVEL])
    batch = identify(logs, panda, method="ols", spec=GRAVITY)
    rls = identify(logs, panda, IdentifyConfig(method="rls", spec=GRAVITY))
    np.testing.assert_allclose(rls.values, batch.values, rtol=1e-6)
    stream = StreamIdentifier(panda, method="ols", model="gravity")
    log = logs[0]
    for lo in range(0, log.n_samples, 100):
        sl = slice(lo, lo + 100)
        stream.feed(log.t[sl], log.q[sl], log.dq[sl], log.wrench[sl])
    np.testing.assert_allclose(stream.report().values, batch.values, rtol=1e-9)
    # streams take the torque rows too (tests/service/test_service_joint_side.py); what a
    # gravity stream refuses is a level planar arm, which sees none of its gravity parameters
    with pytest.raises(NotExcitedError, match="tilted base"):
        StreamIdentifier(planar3(), model="gravity")
