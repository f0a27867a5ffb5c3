"""Batched dynamics against Pinocchio's RNEA, CRBA and ABA."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ident import dynamics
from ident.errors import InputError
from ident.robot import planar3
from ident.robot.urdf import to_pinocchio
from tests.conftest import random_states


def test_inverse_mass_forward_dynamics_match_pinocchio(any_robot):
    q, dq, ddq = random_states(any_robot, 12, seed=11)
    pi = any_robot.nominal
    model = to_pinocchio(any_robot)
    data = model.createData()
    tau = dynamics.inverse_dynamics(any_robot, pi, q, dq, ddq)
    m = dynamics.mass_matrix(any_robot, pi, q)
    acc = dynamics.forward_dynamics(any_robot, pi, q, dq, tau)
    g = dynamics.gravity_torque(any_robot, pi, q)
    c = dynamics.coriolis_matrix(any_robot, pi, q, dq)
    for k in range(len(q)):
        np.testing.assert_allclose(
            tau[k], pin.rnea(model, data, q[k], dq[k], ddq[k]), rtol=1e-10, atol=1e-10
        )
        full = pin.crba(model, data, q[k])
        full = np.triu(full) + np.triu(full, 1).T
        np.testing.assert_allclose(m[k], full, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(
            g[k], pin.computeGeneralizedGravity(model, data, q[k]), atol=1e-10
        )
        np.testing.assert_allclose(
            c[k], pin.computeCoriolisMatrix(model, data, q[k], dq[k]), atol=1e-10
        )
        np.testing.assert_allclose(
            acc[k], pin.aba(model, data, q[k], dq[k], tau[k]), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(acc[k], ddq[k], rtol=1e-12, atol=1e-12)  # measured 1e-13


def test_energy_terms_match_pinocchio(any_robot):
    q, dq, _ = random_states(any_robot, 6, seed=12)
    pi = any_robot.nominal
    model = to_pinocchio(any_robot)
    data = model.createData()
    ke = dynamics.kinetic_energy(any_robot, pi, q, dq)
    pe = dynamics.potential_energy(any_robot, pi, q)
    for k in range(len(q)):
        assert ke[k] == pytest.approx(pin.computeKineticEnergy(model, data, q[k], dq[k]), rel=1e-10)
        assert pe[k] == pytest.approx(
            pin.computePotentialEnergy(model, data, q[k]), rel=1e-10, abs=1e-10
        )


def test_base_wrench_value_equals_regressor_times_pi(any_robot):
    from ident.regressors import base_wrench

    q, dq, ddq = random_states(any_robot, 9, seed=13)
    pi = any_robot.nominal
    np.testing.assert_allclose(
        dynamics.base_wrench_value(any_robot, pi, q, dq, ddq),
        base_wrench(any_robot, q, dq, ddq) @ pi,
        rtol=1e-11,
        atol=1e-10,
    )


def test_wrong_parameter_shape():
    robot = planar3()
    with pytest.raises(InputError, match=r"pi must have shape \(30,\)"):
        dynamics.mass_matrix(robot, np.zeros(10), np.zeros((1, 3)))
