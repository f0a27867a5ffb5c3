"""Excitation design: the rest-to-rest family, the criterion and its gradient, the optimizer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ident.baseparams import base_parameters, stacked_regressor
from ident.errors import InputError, NotExcitedError, TrajectoryError
from ident.excitation import (
    DesignOptions,
    ExcitationCriterion,
    JointLimits,
    RestToRestFourier,
    design_excitation,
    sample_trajectory,
)
from ident.robot import load_robot, planar3

# Small problems keep the suite fast; the documented claim uses the CLI's defaults.
SMALL = dict(duration=4.0, harmonics=4, max_iterations=30, criterion_rate=25.0)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _random_free(family, n, seed=1):
    rng = np.random.default_rng(seed)
    return 0.3 * rng.normal(size=(n, family.n_free)), 0.3 * rng.normal(size=n)


def test_family_starts_and_ends_at_rest_and_matches_the_trajectory_kernel():
    family = RestToRestFourier(period=3.0, harmonics=4)
    z, start = _random_free(family, 3)
    traj = family.trajectory(z, start, duration=6.0)  # two periods
    q, dq, ddq = traj.evaluate(np.array([0.0, 3.0, 6.0]))
    np.testing.assert_allclose(q, np.tile(start, (3, 1)), rtol=0, atol=1e-14)
    np.testing.assert_allclose(dq, 0.0, atol=1e-14)
    np.testing.assert_allclose(ddq, 0.0, atol=1e-13)
    # the linear grid maps and ident.trajectory's own evaluation (the numba kernel) agree
    t = np.linspace(0.0, 3.0, 37)
    maps = family.grid_maps(t)
    for mine, theirs in zip(maps.motion(z, start), traj.evaluate(t), strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-13)
    z_back, start_back = family.free_coefficients(traj)
    np.testing.assert_allclose(z_back, z, atol=1e-14)
    np.testing.assert_allclose(start_back, start, atol=1e-14)


def test_family_rejects_bad_shapes():
    with pytest.raises(TrajectoryError):
        RestToRestFourier(period=2.0, harmonics=1)
    with pytest.raises(TrajectoryError):
        RestToRestFourier(period=0.0, harmonics=3)
    other = RestToRestFourier(period=2.0, harmonics=3).trajectory(
        np.zeros((2, 4)), np.zeros(2), 2.0
    )
    with pytest.raises(TrajectoryError):
        RestToRestFourier(period=2.0, harmonics=4).free_coefficients(other)


@pytest.mark.parametrize("model", ["wrench", "torque", "combined"])
def test_criterion_is_the_column_scaled_log_det_and_condition_number(panda, model):
    family = RestToRestFourier(period=4.0, harmonics=3)
    z, start = _random_free(family, panda.n_joints)
    q, dq, ddq = family.grid_maps(family.grid(80)).motion(z, start)
    value = ExcitationCriterion(panda, model).value(q, dq, ddq)
    # independently: the standard regressor's base columns, normalized, through numpy
    bp = base_parameters(panda, model)
    a = stacked_regressor(panda, model, q, dq, ddq)[:, bp.columns]
    a_s = a / np.linalg.norm(a, axis=0)
    sign, logdet = np.linalg.slogdet(a_s.T @ a_s)
    assert sign > 0
    assert value.log_det == pytest.approx(-logdet / bp.n_base, rel=1e-9)
    assert value.condition == pytest.approx(np.linalg.cond(a_s), rel=1e-9)
    assert value.log_det > 0 and value.condition > 1


@pytest.mark.parametrize("model", ["wrench", "torque"])
def test_criterion_gradient_matches_central_differences(panda, model):
    family = RestToRestFourier(period=4.0, harmonics=3)
    z, start = _random_free(family, panda.n_joints)
    maps = family.grid_maps(family.grid(60))
    crit = ExcitationCriterion(panda, model)
    grad = crit.gradient(*maps.motion(z, start))
    gz = maps.position.T @ grad.q + maps.velocity.T @ grad.dq + maps.acceleration.T @ grad.ddq
    numeric = np.zeros_like(z)
    h = 1e-6
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            up, down = z.copy(), z.copy()
            up[i, j] += h
            down[i, j] -= h
            numeric[i, j] = (
                crit.value(*maps.motion(up, start)).log_det
                - crit.value(*maps.motion(down, start)).log_det
            ) / (2 * h)
    # measured 1.4e-7 (wrench) and 4.2e-7 (torque): the forward differences in q and dq
    assert np.abs(gz.T - numeric).max() <= 5e-6 * np.abs(numeric).max()
    ds = np.zeros(panda.n_joints)
    for i in range(panda.n_joints):
        e = np.zeros(panda.n_joints)
        e[i] = h
        ds[i] = (
            crit.value(*maps.motion(z, start + e)).log_det
            - crit.value(*maps.motion(z, start - e)).log_det
        ) / (2 * h)
    assert np.abs(grad.q.sum(axis=0) - ds).max() <= 5e-6 * np.abs(ds).max()


def test_a_motion_that_leaves_a_parameter_unexcited_is_refused():
    robot = planar3()
    still = np.zeros((50, 3))
    with pytest.raises(NotExcitedError):
        ExcitationCriterion(robot).value(still, still, still)


def test_limits_from_the_urdf_scaled_about_the_middle(panda):
    limits = JointLimits.from_robot(panda, scale=0.5, max_acceleration=4.0)
    lo, hi = panda.position_limits.T
    np.testing.assert_allclose(limits.lower, 0.75 * lo + 0.25 * hi)
    np.testing.assert_allclose(limits.upper, 0.25 * lo + 0.75 * hi)
    np.testing.assert_allclose(limits.velocity, 0.5 * panda.velocity_limits)
    np.testing.assert_allclose(limits.acceleration, 2.0)
    continuous = JointLimits.from_robot(planar3())  # no position or velocity limits
    assert np.all(np.isinf(continuous.lower)) and np.all(np.isinf(continuous.upper))
    np.testing.assert_allclose(continuous.velocity, 0.9 * 2.0)  # the default speed, scaled
    for bad in (dict(scale=0.0), dict(scale=1.5), dict(max_acceleration=-1.0)):
        with pytest.raises(TrajectoryError):
            JointLimits.from_robot(panda, **bad)


def test_design_beats_its_random_start_twice_inside_the_limits(panda):
    design = design_excitation(panda, "wrench", max_acceleration=6.0, seed=0, **SMALL)
    # the claim of the issue: >= 2x better condition number than the random Fourier start
    # of the same duration and harmonics (measured here 7.5x; the torque model and the files
    # are checked through the CLI in test_excite_cli.py)
    assert design.before.condition >= 2.0 * design.after.condition
    assert design.after.log_det < design.before.log_det
    samples = sample_trajectory(design.trajectory, panda.joint_names, rate=1000.0)
    initial = sample_trajectory(design.initial, panda.joint_names, rate=1000.0)
    for s in (samples, initial):  # both inside the scaled limits at every sample
        assert design.limits.inside(s.q, s.dq, s.ddq)
        np.testing.assert_allclose(s.dq[[0, -1]], 0.0, atol=1e-12)
        np.testing.assert_allclose(s.ddq[[0, -1]], 0.0, atol=1e-12)
        np.testing.assert_allclose(s.q[-1], s.q[0], atol=1e-12)


def test_design_is_reproducible_and_seeded(panda):
    options = DesignOptions(duration=2.0, harmonics=3, max_iterations=5, criterion_rate=20.0)
    a = design_excitation(panda, "wrench", options)
    b = design_excitation(panda, "wrench", options)
    np.testing.assert_array_equal(a.trajectory.a, b.trajectory.a)
    np.testing.assert_array_equal(a.trajectory.q0, b.trajectory.q0)
    c = design_excitation(panda, "wrench", dataclasses.replace(options, seed=1))
    assert not np.allclose(c.initial.a, a.initial.a)


def test_a_given_start_posture_is_kept(panda):
    start = (0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.0)
    design = design_excitation(
        panda, "wrench", duration=2.0, harmonics=3, max_iterations=5, criterion_rate=20.0,
        start=start,
    )  # fmt: skip
    q, dq, _ = design.trajectory.evaluate(np.array([0.0, 2.0]))
    np.testing.assert_allclose(q, np.tile(start, (2, 1)), atol=1e-12)
    np.testing.assert_allclose(dq, 0.0, atol=1e-12)


def test_continuous_joints_are_limited_in_velocity_only():
    robot = planar3()
    design = design_excitation(robot, duration=4.0, harmonics=3, max_iterations=20)
    assert design.after.condition < design.before.condition
    s = sample_trajectory(design.trajectory, robot.joint_names)
    assert np.abs(s.dq).max() <= 0.9 * 2.0


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(duration=10.0, period=3.0),  # not a whole number of periods
        dict(duration=0.0),
        dict(duration=4.0, harmonics=1),
        dict(duration=4.0, limits_scale=1.2),
        dict(duration=4.0, start=(0.0, 0.0)),
        dict(duration=4.0, start=(9.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0)),  # outside the range
        dict(duration=4.0, max_iterations=0),
    ],
)
def test_bad_options_are_input_errors(panda, kwargs):
    with pytest.raises(InputError):
        design_excitation(panda, "wrench", **kwargs)


def test_unknown_model_is_an_input_error(panda):
    with pytest.raises(InputError, match="model"):
        design_excitation(panda, "energy", duration=2.0)
