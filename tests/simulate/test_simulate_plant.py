"""The plant on its own: energy, power balance, base wrench vs Pinocchio, friction semantics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import simpson

from ident.baseparams import base_parameters
from ident.control import CompositeAdaptive, Parameterization, PDPlus
from ident.dynamics import base_wrench_value, inverse_dynamics, kinetic_energy, potential_energy
from ident.errors import InputError, SimulationError
from ident.robot import planar3
from ident.robot.urdf import to_pinocchio
from ident.simulate import OnlineGradientLaw, Plant, SimulationConfig, simulate
from ident.trajectory import fourier_excitation, paper_maneuver
from tests.conftest import bundled_robot


def _energy(robot, res):
    return kinetic_energy(robot, robot.nominal, res.q, res.dq) + potential_energy(
        robot, robot.nominal, res.q
    )


@pytest.mark.parametrize("name", ["panda", "planar3_tilted"])
def test_energy_is_conserved_without_control_or_friction(name):
    if name == "panda":
        robot = bundled_robot("panda")
        q0 = np.array([0.3, -0.5, 0.2, -1.8, 0.4, 1.2, 0.1])
    else:  # the paper's arm with gravity tilted into its plane: a triple pendulum
        robot = planar3().replace(gravity=np.array([0.0, -9.81 * np.sin(0.4), -9.81 * np.cos(0.4)]))
        q0 = np.array([0.7, -0.4, 0.9])
    n = robot.n_joints
    param = Parameterization.from_base(base_parameters(robot))
    dq0 = np.linspace(0.5, -0.5, n)
    traj = fourier_excitation(n, seed=0)  # irrelevant: zero gains and zero estimates
    # RK4's error is O(h^4): the drift is 6.1e-7 at h = 1 ms for the Panda, 2.6e-8 at 0.5 ms
    # (the pendulum: 1.9e-8 and 1.2e-9)
    res = simulate(
        robot,
        PDPlus(kp=0.0, kd=0.0),
        traj,
        param,
        q0=q0,
        dq0=dq0,
        theta0=np.zeros(param.n),
        config=SimulationConfig(duration=10.0, max_step=5e-4),
    )
    assert np.abs(res.tau).max() == 0.0
    energy = _energy(robot, res)
    ke = kinetic_energy(robot, robot.nominal, res.q, res.dq)
    assert ke.max() > 1.0  # it really swings
    drift = np.abs(energy - energy[0]).max() / ke.max()
    assert drift <= 3e-7, drift


def test_power_balance_with_control_and_friction():
    robot = bundled_robot("panda")
    plant = Plant(robot, viscous=0.3, coulomb=0.5, torque_constant=0.9)
    param = Parameterization.from_base(base_parameters(robot))
    traj = fourier_excitation(
        7,
        period=4.0,
        seed=2,
        position_limits=robot.position_limits,
        velocity_limits=robot.velocity_limits,
        max_velocity=1.0,
    )
    theta = base_parameters(robot).values(robot.nominal)  # CAD-exact feedforward
    res = simulate(
        plant,
        PDPlus(kp=100.0, kd=20.0),
        traj,
        param,
        theta0=theta,
        config=SimulationConfig(duration=2.0, rate=2000.0),
    )
    energy = _energy(robot, res)
    power = np.einsum("ni,ni->n", res.tau_applied, res.dq)
    work = np.concatenate(
        [[0.0], [simpson(power[: k + 1], x=res.time[: k + 1]) for k in range(200, len(power), 200)]]
    )
    idx = np.concatenate([[0], np.arange(200, len(power), 200)])
    scale = simpson(np.abs(power), x=res.time)
    np.testing.assert_allclose(
        energy[idx] - energy[0], work, atol=4e-10 * scale
    )  # measured 5.5e-11 (3.9e-11 over 4 s)
    # friction and the torque constant act between motor and link
    expected = 0.9 * res.tau - 0.3 * res.dq - 0.5 * np.tanh(res.dq / plant.coulomb_velocity)
    np.testing.assert_allclose(res.tau_applied, expected, atol=1e-12)
    np.testing.assert_allclose(
        inverse_dynamics(robot, robot.nominal, res.q, res.dq, res.ddq),
        res.tau_applied,
        rtol=1e-12,
        atol=1e-12,
    )


@pytest.mark.parametrize("stem", ["planar3", "panda", "rpr"])
def test_simulated_base_wrench_equals_pinocchio_free_flyer_rnea(stem):
    robot = planar3() if stem == "planar3" else bundled_robot(stem)
    robot = robot.replace(gravity=np.array([0.5, -1.0, -9.81]))
    plant = Plant(robot, viscous=0.2)  # friction must not change the base-wrench physics
    param = Parameterization.from_base(base_parameters(robot))
    traj = fourier_excitation(
        robot.n_joints,
        period=3.0,
        seed=1,
        position_limits=robot.position_limits,
        velocity_limits=robot.velocity_limits,
    )
    theta = base_parameters(robot).values(robot.nominal) * 1.2  # a 20 % wrong prior
    res = simulate(
        plant,
        PDPlus(kp=50.0, kd=10.0),
        traj,
        param,
        theta0=theta,
        estimator=OnlineGradientLaw(gain=0.2),
        config=SimulationConfig(duration=1.0),
    )
    model = to_pinocchio(robot, robot.nominal, free_flyer=True)
    data = model.createData()
    for k in range(0, len(res.time), 97):
        qf = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], res.q[k]])
        vf = np.concatenate([np.zeros(6), res.dq[k]])
        af = np.concatenate([np.zeros(6), res.ddq[k]])
        on_root = pin.rnea(model, data, qf, vf, af)[:6]
        np.testing.assert_allclose(res.wrench[k], -on_root, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        res.wrench,
        base_wrench_value(robot, robot.nominal, res.q, res.dq, res.ddq),
        rtol=1e-12,
        atol=1e-12,
    )
    np.testing.assert_allclose(res.wrench_sensor, res.wrench @ robot.sensor.matrix.T, atol=1e-12)


def test_bad_configuration_raises():
    robot = planar3()
    param = Parameterization.from_base(base_parameters(robot))
    with pytest.raises(InputError):
        simulate(robot, PDPlus(), paper_maneuver(2), param)
    with pytest.raises(InputError):
        simulate(robot, PDPlus(), paper_maneuver(3), param, config=SimulationConfig(method="euler"))
    with pytest.raises(InputError):
        Plant(robot, viscous=-1.0)
    with pytest.raises(InputError):
        simulate(robot, PDPlus(), paper_maneuver(3), param, theta0=np.zeros(4))
    other = Parameterization.from_base(base_parameters(bundled_robot("rpr")))
    with pytest.raises(InputError):
        simulate(robot, PDPlus(), paper_maneuver(3), other)
    with pytest.raises(SimulationError, match="diverged"):
        simulate(
            robot,
            CompositeAdaptive(kd=10, lam=5, p=[5, 5, 20, 5, 20, 1], sign="printed"),
            paper_maneuver(3),
            param,
            config=SimulationConfig(duration=1.0),
        )
