"""Regressors against Pinocchio (an independent implementation) and against identities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ident import regressors
from ident.errors import InputError
from ident.robot import Sensor, planar3
from ident.robot.urdf import to_pinocchio
from tests.conftest import random_states


def _rel(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


def test_joint_torque_matches_pinocchio(any_robot):
    q, dq, ddq = random_states(any_robot, 25)
    y = regressors.joint_torque(any_robot, q, dq, ddq)
    model = to_pinocchio(any_robot)
    data = model.createData()
    for k in range(len(q)):
        expected = pin.computeJointTorqueRegressor(model, data, q[k], dq[k], ddq[k])
        assert _rel(y[k], expected) <= 1e-10


def test_base_wrench_matches_pinocchio_free_flyer(any_robot):
    """Rows 0-5 of a free-flyer model at rest are the wrench ON the root body: W = -those."""
    q, dq, ddq = random_states(any_robot, 25, seed=1)
    w = regressors.base_wrench(any_robot, q, dq, ddq)
    model = to_pinocchio(any_robot, free_flyer=True)
    data = model.createData()
    base = np.array([0, 0, 0, 0, 0, 0, 1.0])
    for k in range(len(q)):
        y = pin.computeJointTorqueRegressor(
            model, data, np.r_[base, q[k]], np.r_[np.zeros(6), dq[k]], np.r_[np.zeros(6), ddq[k]]
        )
        assert _rel(w[k], -y[:6, 10:]) <= 1e-10


def test_base_wrench_times_pi_is_rnea_free_flyer_wrench(any_robot):
    q, dq, ddq = random_states(any_robot, 10, seed=2)
    pi = any_robot.nominal
    w = regressors.base_wrench(any_robot, q, dq, ddq) @ pi
    model = to_pinocchio(any_robot, free_flyer=True)
    data = model.createData()
    base = np.array([0, 0, 0, 0, 0, 0, 1.0])
    for k in range(len(q)):
        tau = pin.rnea(
            model, data, np.r_[base, q[k]], np.r_[np.zeros(6), dq[k]], np.r_[np.zeros(6), ddq[k]]
        )
        assert _rel(w[k], -tau[:6]) <= 1e-10


def test_at_rest_the_wrench_is_the_weight_pushing_down(any_robot):
    q, _, _ = random_states(any_robot, 5, seed=3)
    zeros = np.zeros_like(q)
    w = regressors.base_wrench(any_robot, q, zeros, zeros) @ any_robot.nominal
    total_mass = any_robot.nominal[0::10].sum()
    weight = total_mass * any_robot.gravity
    np.testing.assert_allclose(
        w[:, :3], np.tile(weight, (5, 1)), rtol=0, atol=1e-12 * np.abs(weight).max()
    )
    np.testing.assert_allclose(
        regressors.gravity_wrench(any_robot, q),
        regressors.base_wrench(any_robot, q, zeros, zeros),
        rtol=1e-12,
        atol=1e-12,
    )
    g, h = regressors.gravity_and_momentum(any_robot, q, random_states(any_robot, 5, seed=4)[1])
    np.testing.assert_array_equal(g, regressors.gravity_wrench(any_robot, q))
    np.testing.assert_array_equal(
        h, regressors.momentum(any_robot, q, random_states(any_robot, 5, seed=4)[1])
    )


def test_wrench_is_gravity_minus_momentum_rate(any_robot):
    """W = G - dH/dt along a smooth trajectory, dH/dt by central differences in time."""
    n = any_robot.n_joints
    t = np.linspace(0.0, 2.0, 401)
    h = 1e-5
    freq = 0.5 + 0.3 * np.arange(n)

    def traj(time):
        arg = np.outer(time, freq)
        return np.sin(arg), np.cos(arg) * freq, -np.sin(arg) * freq**2

    q, dq, ddq = traj(t)
    w = regressors.base_wrench(any_robot, q, dq, ddq)
    g = regressors.gravity_wrench(any_robot, q)
    qp, dqp, _ = traj(t + h)
    qm, dqm, _ = traj(t - h)
    dh = (regressors.momentum(any_robot, qp, dqp) - regressors.momentum(any_robot, qm, dqm)) / (
        2 * h
    )
    assert _rel(w, g - dh) <= 1e-8  # measured 9.1e-10 (central differences, h = 1e-5 s)


def test_momentum_matches_pinocchio_spatial_momentum(any_robot):
    """H pi is the sum of the links' spatial momenta, from Pinocchio's body velocities."""
    q, dq, _ = random_states(any_robot, 5, seed=4)
    hm = regressors.momentum(any_robot, q, dq) @ any_robot.nominal
    model = to_pinocchio(any_robot)
    data = model.createData()
    for k in range(len(q)):
        pin.forwardKinematics(model, data, q[k], dq[k])
        total = pin.Force.Zero()
        for jid in range(1, model.njoints):
            total += data.oMi[jid].act(model.inertias[jid] * data.v[jid])
        assert _rel(hm[k], total.vector) <= 1e-10


def test_reference_regressor_is_christoffel_consistent(any_robot):
    """Y(q, dq, e_j, 0) pi - g gives C; it equals Pinocchio's Coriolis matrix, dM/dt = C + C^T."""
    q, dq, _ = random_states(any_robot, 3, seed=5)
    n = any_robot.n_joints
    pi = any_robot.nominal
    model = to_pinocchio(any_robot)
    data = model.createData()
    for k in range(len(q)):
        qk = np.repeat(q[k : k + 1], n + 1, axis=0)
        dqk = np.repeat(dq[k : k + 1], n + 1, axis=0)
        dq_r = np.vstack([np.eye(n), np.zeros((1, n))])
        y = regressors.joint_torque_reference(any_robot, qk, dqk, dq_r, np.zeros((n + 1, n)))
        tau = y @ pi
        c = (tau[:n] - tau[n]).T
        expected = pin.computeCoriolisMatrix(model, data, q[k], dq[k])
        assert _rel(c, expected) <= 1e-10
    q, dq, ddq = random_states(any_robot, 4, seed=6)
    np.testing.assert_allclose(
        regressors.joint_torque_reference(any_robot, q, dq, dq, ddq),
        regressors.joint_torque(any_robot, q, dq, ddq),
        atol=1e-12,
    )


def test_sensor_rows_transform_and_bias():
    robot = planar3()
    angle = 0.3
    rot = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    offset = np.array([0.1, -0.2, -0.05])
    mounted = robot.replace(
        sensor=Sensor(rotation=rot, translation=offset, axes=robot.sensor.axes, sign=-1)
    )
    q, dq, ddq = random_states(robot, 7, seed=7)
    f_b = regressors.base_wrench(robot, q, dq, ddq) @ robot.nominal
    # independent transform: force R^T f, torque about sensor origin R^T (n - p x f), then sign
    f_s = -np.hstack([f_b[:, :3] @ rot, (f_b[:, 3:] - np.cross(offset, f_b[:, :3])) @ rot])
    rows = regressors.sensor_rows(mounted, regressors.base_wrench(robot, q, dq, ddq), bias=True)
    assert rows.shape == (7, 3, 33)
    bias = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(
        rows @ np.r_[robot.nominal, bias], f_s[:, [0, 1, 5]] + bias, atol=1e-12
    )


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros((4, 2)), r"shape \(N, 3\)"),
        (np.zeros(3), r"shape \(N, 3\)"),
        (np.full((4, 3), np.nan), "non-finite"),
    ],
)
def test_bad_input_raises_input_error(q, message):
    robot = planar3()
    good = np.zeros((4, 3))
    with pytest.raises(InputError, match=message):
        regressors.base_wrench(robot, q, good, good)


def test_mismatched_sample_counts():
    robot = planar3()
    with pytest.raises(InputError, match="samples"):
        regressors.joint_torque(robot, np.zeros((4, 3)), np.zeros((5, 3)), np.zeros((4, 3)))


def test_selected_columns_of_gravity_and_momentum(any_robot):
    q, dq, _ = random_states(any_robot, 9, seed=21)
    g, h = regressors.gravity_and_momentum(any_robot, q, dq)
    rng = np.random.default_rng(3)
    columns = rng.choice(any_robot.n_params, size=any_robot.n_params // 2, replace=False)
    known = np.setdiff1d(np.arange(any_robot.n_params), columns)[:4]
    values = rng.normal(size=known.size)
    gs, hs = regressors.gravity_and_momentum_columns(any_robot, q, dq, columns, known, values)
    for full, part in ((g, gs), (h, hs)):
        np.testing.assert_array_equal(part[..., :-1], full[..., columns])
        np.testing.assert_allclose(part[..., -1], full[..., known] @ values, rtol=1e-13, atol=1e-13)
    with pytest.raises(InputError, match="column indices"):
        regressors.gravity_and_momentum_columns(any_robot, q, dq, [any_robot.n_params], [], [])


def test_momentum_rows_match_pinocchio(any_robot):
    """P = Y(q, 0, dq) without gravity (P pi = M dq); B pi = g - C^T dq (Coriolis matrix)."""
    q, dq, _ = random_states(any_robot, 25, seed=7)
    rows = regressors.momentum_torque(any_robot, q, dq)
    assert rows.p.shape == rows.b.shape == (25, any_robot.n_joints, any_robot.n_params)
    model = to_pinocchio(any_robot)
    data = model.createData()
    gravity = model.gravity.linear.copy()
    pi = any_robot.nominal
    for k in range(len(q)):
        model.gravity.linear = np.zeros(3)
        expected_p = pin.computeJointTorqueRegressor(model, data, q[k], np.zeros_like(q[k]), dq[k])
        model.gravity.linear = gravity
        assert _rel(rows.p[k], expected_p) <= 1e-12
        coriolis = pin.computeCoriolisMatrix(model, data, q[k], dq[k])
        g = pin.computeGeneralizedGravity(model, data, q[k])
        assert _rel(rows.b[k] @ pi, g - coriolis.T @ dq[k]) <= 1e-12


def test_momentum_rows_rate_is_the_torque_regressor(any_robot):
    """Along a smooth path, d/dt P + B = Y(q, dq, ddq) (five-point derivative, 1.3e-11 on panda)."""
    t = np.linspace(0.0, 1.0, 2001)
    dt = t[1] - t[0]
    n = any_robot.n_joints
    freq = 1.0 + np.arange(n)[None, :] * 0.37
    q = 0.6 * np.sin(freq * t[:, None] + 0.3)
    dq = 0.6 * freq * np.cos(freq * t[:, None] + 0.3)
    ddq = -0.6 * freq**2 * np.sin(freq * t[:, None] + 0.3)
    rows = regressors.momentum_torque(any_robot, q, dq)
    p = rows.p
    rate = (p[:-4] - 8 * p[1:-3] + 8 * p[3:-1] - p[4:]) / (12 * dt)
    y = regressors.joint_torque(any_robot, q, dq, ddq)[2:-2]
    assert _rel(rate + rows.b[2:-2], y) <= 1e-10
