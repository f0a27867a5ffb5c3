"""ident.feedforward against Pinocchio's RNEA, exact polynomial cases and the deduction rule."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ident import feedforward as ff
from ident.baseparams import base_parameters
from ident.errors import FeedforwardError, TrajectoryError
from ident.robot import load_robot, planar3
from ident.robot.urdf import to_pinocchio


def rnea(robot, pi, traj, *, gravity=True):
    model = to_pinocchio(robot, pi)
    if not gravity:
        model.gravity = pin.Motion.Zero()
    data = model.createData()
    return np.array(
        [pin.rnea(model, data, traj.q[k], traj.dq[k], traj.ddq[k]) for k in range(traj.t.size)]
    )


def test_paper_arm_true_parameters_equal_rnea_mddq_plus_cdq():
    robot = planar3()
    traj = ff.paper_trajectory(3, rate=200.0)
    beta_bp = base_parameters(robot, "wrench")
    model = ff.torque_model_from_wrench(robot, beta_bp, beta_bp.values(robot.nominal))
    table = ff.feedforward_table(robot, model, traj)
    # gravity is normal to the plane of the arm: G = 0, tau = M ddq + C dq exactly
    expected = rnea(robot, robot.nominal, traj, gravity=False)
    assert table.tau_ff.shape == (2401, 3)
    np.testing.assert_allclose(table.tau_ff, expected, rtol=0, atol=1e-9)
    assert np.abs(expected).max() > 1.0  # the test compares something that is not zero
    np.testing.assert_allclose(model.values, [0.333, 0.5, 1.333, 1.5, 2.333], atol=1e-12)


@pytest.mark.parametrize("name", ["puma560", "panda"])
def test_spatial_robot_with_gravity_equals_rnea(name):
    robot = load_robot(name)
    rng = np.random.default_rng(1)
    q0 = rng.uniform(-1, 1, robot.n_joints)
    traj = ff.quintic_trajectory(q0, q0 + rng.uniform(-1, 1, robot.n_joints), 2.0, rate=50.0)
    model = ff.torque_model_from_estimate(
        {
            "model": "wrench",
            "names": list(base_parameters(robot, "wrench").names),
            "values": base_parameters(robot, "wrench").values(robot.nominal).tolist(),
        },
        robot,
    )
    table = ff.feedforward_table(robot, model, traj)
    expected = rnea(robot, robot.nominal, traj)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(table.tau_ff, expected, rtol=0, atol=1e-9 * max(scale, 1.0))


def test_covariance_is_propagated_linearly():
    robot = planar3()
    beta_bp = base_parameters(robot, "wrench")
    beta = beta_bp.values(robot.nominal)
    rng = np.random.default_rng(0)
    a = rng.normal(size=(6, 6))
    cov = 1e-4 * a @ a.T
    traj = ff.quintic_trajectory([0, 0, 0], [1, -0.5, 2], 2.0, rate=20.0)
    model = ff.torque_model_from_wrench(robot, beta_bp, beta, cov)
    table = ff.feedforward_table(robot, model, traj)
    # Monte Carlo over beta ~ N(beta, cov): the empirical std of tau_ff matches the reported one
    draws = rng.multivariate_normal(beta, cov, size=1000)
    taus = np.stack(
        [
            ff.feedforward_table(
                robot, ff.TorqueModel(base=model.base, values=model.transform @ d), traj
            ).tau_ff
            for d in draws
        ]
    )
    empirical = taus.std(axis=0)
    mask = table.tau_ff_std > 1e-3
    ratio = empirical[mask] / table.tau_ff_std[mask]
    assert 0.88 < ratio.min() and ratio.max() < 1.12


def test_refuses_when_alpha_is_not_deducible_from_beta():
    robot = planar3().replace(sensor=planar3().sensor.replace(axes=("fx", "fy")))
    beta_bp = base_parameters(robot, "wrench")
    with pytest.raises(FeedforwardError, match="cannot be deduced"):
        ff.torque_model_from_wrench(robot, beta_bp, beta_bp.values(robot.nominal))


def test_estimate_for_another_robot_is_refused():
    robot = planar3()
    with pytest.raises(FeedforwardError, match="does not fit robot"):
        ff.torque_model_from_estimate({"names": ["m1", "m2"], "values": [1.0, 2.0]}, robot)
    with pytest.raises(FeedforwardError, match="wrench-model"):
        ff.torque_model_from_estimate({"model": "torque", "names": ["a"], "values": [1.0]}, robot)


def test_table_trajectory_reproduces_a_sampled_quintic():
    exact = ff.quintic_trajectory([0.0, 1.0], [1.0, -2.0], 3.0, rate=50.0)
    table = ff.table_trajectory(exact.t, exact.q)
    np.testing.assert_allclose(table.q, exact.q, atol=1e-12)
    np.testing.assert_allclose(table.dq, exact.dq, atol=1e-7)
    np.testing.assert_allclose(table.ddq, exact.ddq, atol=1e-6)
    resampled = ff.table_trajectory(exact.t, exact.q, rate=200.0)
    assert resampled.t.size == 601
    fine = ff.quintic_trajectory([0.0, 1.0], [1.0, -2.0], 3.0, rate=200.0)
    np.testing.assert_allclose(resampled.ddq, fine.ddq, atol=1e-5)


def test_csv_round_trip_and_columns():
    robot = planar3()
    traj = ff.quintic_trajectory([0, 0, 0], [1, 1, 1], 1.0, rate=10.0)
    table = ff.feedforward_table(robot, ff.torque_model_from_standard(robot, robot.nominal), traj)
    text = table.to_csv()
    header = text.splitlines()[0]
    assert header.split(",")[:2] == ["t", "q_d_joint1"]
    assert header.split(",")[-1] == "tau_ff_joint3"
    back = np.loadtxt(text.splitlines()[1:], delimiter=",")
    np.testing.assert_array_equal(back, table.matrix())  # %.17g round-trips exactly
    again = ff.FeedforwardTable.from_dict(table.to_dict())
    np.testing.assert_array_equal(again.tau_ff, table.tau_ff)


@pytest.mark.parametrize(
    "spec",
    ["nonsense", "quintic:1:2", "quintic:a:b:c", "quintic:0:1,2:3", "paper:x", "quintic:0:1:-1"],
)
def test_bad_trajectory_specs_raise_trajectory_error(spec):
    with pytest.raises(TrajectoryError):
        ff.parse_trajectory_spec(spec, 3, rate=100.0)


def test_bad_tables_raise_trajectory_error():
    with pytest.raises(TrajectoryError, match="at least 6"):
        ff.table_trajectory([0, 1, 2], [[0], [1], [2]])
    with pytest.raises(TrajectoryError, match="increasing"):
        ff.table_trajectory([0, 1, 2, 2, 3, 4], np.zeros((6, 1)))
    with pytest.raises(TrajectoryError, match="NaN"):
        ff.table_trajectory(np.arange(6.0), [[0], [1], [np.nan], [3], [4], [5]])
    with pytest.raises(TrajectoryError, match="first column"):
        ff.read_table_csv("a,b\n1,2\n")
    with pytest.raises(TrajectoryError, match="non-numeric"):
        ff.read_table_csv("t,q1\n0,x\n")
    robot = planar3()
    with pytest.raises(TrajectoryError, match="joints"):
        ff.feedforward_table(
            robot,
            ff.torque_model_from_standard(robot, robot.nominal),
            ff.quintic_trajectory([0, 0], [1, 1], 1.0, rate=10.0),
        )
