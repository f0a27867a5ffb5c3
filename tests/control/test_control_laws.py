"""Control laws against formulas built from independent pieces (ident.dynamics, regressors)."""

from __future__ import annotations

import numpy as np
import pytest

from ident.baseparams import base_parameters
from ident.control import (
    CompositeAdaptive,
    ComputedTorque,
    Parameterization,
    PDPlus,
    SlotineLi,
)
from ident.dynamics import coriolis_matrix, gravity_torque, inverse_dynamics, mass_matrix
from ident.errors import InputError
from ident.regressors import base_wrench, joint_torque, joint_torque_reference, sensor_rows
from ident.robot import planar3
from tests.conftest import bundled_robot, random_states


def _setup(robot, seed=0, n=7):
    base = base_parameters(robot)
    param = Parameterization.from_base(base)
    q, dq, _ = random_states(robot, n, seed)
    qd, dqd, ddqd = random_states(robot, n, seed + 1)
    rng = np.random.default_rng(seed)
    theta = base.values(robot.nominal) * (1 + 0.3 * rng.normal(size=base.n_base))
    pi_hat = param.standard(theta)
    return base, param, q, dq, qd, dqd, ddqd, theta, pi_hat


@pytest.fixture(params=["planar3", "panda"])
def robot(request):
    return planar3() if request.param == "planar3" else bundled_robot("panda")


def test_parameterization_reproduces_the_regressor_products(robot):
    base, _param, q, dq, _, _, ddq, theta, pi_hat = _setup(robot)
    w = sensor_rows(robot, base_wrench(robot, q, dq, ddq))
    np.testing.assert_allclose(
        w @ pi_hat, base.regressor(w) @ theta + base.known_contribution(w), atol=1e-10
    )


def test_pdplus_is_eq11(robot):
    _, param, q, dq, qd, dqd, ddqd, theta, pi_hat = _setup(robot)
    kp, kd = np.linspace(5, 12, robot.n_joints), 3.0
    tau = PDPlus(kp=kp, kd=kd).torque(robot, param, q, dq, qd, dqd, ddqd, theta)
    m = mass_matrix(robot, pi_hat, q)
    c = coriolis_matrix(robot, pi_hat, q, dq)
    g = gravity_torque(robot, pi_hat, q)
    expected = (
        np.einsum("nij,nj->ni", m, ddqd)
        + np.einsum("nij,nj->ni", c, dqd)
        + g
        - kp * (q - qd)
        - kd * (dq - dqd)
    )
    np.testing.assert_allclose(tau, expected, atol=1e-9)


def test_computed_torque(robot):
    _, param, q, dq, qd, dqd, ddqd, theta, pi_hat = _setup(robot)
    tau = ComputedTorque(kp=100.0, kd=20.0).torque(robot, param, q, dq, qd, dqd, ddqd, theta)
    v = ddqd - 100.0 * (q - qd) - 20.0 * (dq - dqd)
    np.testing.assert_allclose(tau, inverse_dynamics(robot, pi_hat, q, dq, v), atol=1e-9)


def test_slotine_li_is_eq13_to_15(robot):
    _, param, q, dq, qd, dqd, ddqd, theta, pi_hat = _setup(robot)
    lam, kd = 5.0, 10.0
    ctrl = SlotineLi(kd=kd, lam=lam, p=2.0)
    tau = ctrl.torque(robot, param, q, dq, qd, dqd, ddqd, theta)
    e, de = q - qd, dq - dqd
    dqr, ddqr, s = dqd - lam * e, ddqd - lam * de, de + lam * e
    m = mass_matrix(robot, pi_hat, q)
    c = coriolis_matrix(robot, pi_hat, q, dq)
    g = gravity_torque(robot, pi_hat, q)
    expected = np.einsum("nij,nj->ni", m, ddqr) + np.einsum("nij,nj->ni", c, dqr) + g - kd * s
    np.testing.assert_allclose(tau, expected, atol=1e-9)
    # Eq. 14 with the regressor of ident.regressors
    rate = ctrl.adaptation(
        robot,
        param,
        q,
        dq,
        ddqd,
        np.zeros(3 if robot.name == "planar3" else 6),
        tau,
        qd,
        dqd,
        ddqd,
        theta,
    )
    y = joint_torque_reference(robot, q, dq, dqr, ddqr) @ param.matrix
    np.testing.assert_allclose(rate, -2.0 * np.einsum("njb,nj->nb", y, s), atol=1e-9)


def test_composite_law_sign_and_r_zero_reduce_to_slotine_li():
    robot = planar3()
    base, _, q, dq, qd, dqd, ddqd, theta, _pi_hat = _setup(robot)
    param = Parameterization.from_base(base, known=[5])
    theta[5] = base.values(robot.nominal)[5]
    ddq = ddqd + 0.1
    w_true = sensor_rows(robot, base_wrench(robot, q, dq, ddq)) @ robot.nominal
    p = [5.0, 5.0, 20.0, 5.0, 20.0]
    args = (robot, param, q, dq, ddq, w_true, np.zeros_like(q), qd, dqd, ddqd, theta)
    comp = CompositeAdaptive(kd=10, lam=5, p=p, r=1.0).adaptation(*args)
    printed = CompositeAdaptive(kd=10, lam=5, p=p, r=1.0, sign="printed").adaptation(*args)
    r0 = CompositeAdaptive(kd=10, lam=5, p=p, r=0.0).adaptation(*args)
    sl = SlotineLi(kd=10, lam=5, p=p).adaptation(*args)
    np.testing.assert_allclose(printed, -comp, atol=1e-12)
    np.testing.assert_allclose(r0, sl, atol=1e-12)
    assert np.all(comp[:, 5] == 0.0)  # beta6 is known: never adapted
    # the corrected law: -P (Y2^T s + W2^T R eps), from independent regressors
    e, de = q - qd, dq - dqd
    s = de + 5 * e
    y = joint_torque_reference(robot, q, dq, dqd - 5 * e, ddqd - 5 * de) @ param.matrix
    w = sensor_rows(robot, base_wrench(robot, q, dq, ddq)) @ param.matrix
    eps = w @ theta - w_true
    grad = np.einsum("njb,nj->nb", y, s) + np.einsum("nkb,nk->nb", w, eps)
    expected = -grad[:, :5] * np.array(p)
    np.testing.assert_allclose(comp[:, :5], expected, atol=1e-9)


def test_torque_prediction_variant_uses_joint_torque_error():
    robot = planar3()
    base = base_parameters(robot, "torque")
    param = Parameterization.from_base(base)
    q, dq, ddq = random_states(robot, 5, 3)
    qd, dqd, ddqd = random_states(robot, 5, 4)
    theta = base.values(robot.nominal) * 0.8
    tau_meas = inverse_dynamics(robot, robot.nominal, q, dq, ddq)
    ctrl = CompositeAdaptive(kd=10, lam=5, p=1.0, r=2.0, prediction="torque")
    rate = ctrl.adaptation(robot, param, q, dq, ddq, np.zeros(3), tau_meas, qd, dqd, ddqd, theta)
    e, de = q - qd, dq - dqd
    s = de + 5 * e
    yr = joint_torque_reference(robot, q, dq, dqd - 5 * e, ddqd - 5 * de) @ param.matrix
    yt = joint_torque(robot, q, dq, ddq) @ param.matrix
    eps = yt @ theta - tau_meas
    expected = -(np.einsum("njb,nj->nb", yr, s) + 2.0 * np.einsum("njb,nj->nb", yt, eps))
    np.testing.assert_allclose(rate, expected, atol=1e-9)


@pytest.mark.parametrize(
    "make",
    [
        lambda: PDPlus(kp=-1.0),
        lambda: PDPlus(kd=[[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        lambda: PDPlus(kp=np.ones(2)),
        lambda: SlotineLi(p=[1.0, 2.0]),
        lambda: CompositeAdaptive(prediction="power"),
        lambda: CompositeAdaptive(sign="plus"),
        lambda: CompositeAdaptive(r=-1.0),
    ],
)
def test_bad_gains_raise_input_error(make):
    robot = planar3()
    param = Parameterization.from_base(base_parameters(robot))
    z = np.zeros((1, 3))
    with pytest.raises(InputError):
        make().torque(robot, param, z, z, z, z, z, np.zeros(6))
