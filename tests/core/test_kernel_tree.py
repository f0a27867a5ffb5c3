"""The kernels' named tuples: the packed tree is the robot, the workspace has the link shapes."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ident._kernels.kinematics import workspace
from ident._kernels.tree import KinematicTree, Workspace, pack_tree
from ident.robot import Sensor, datasets_dir, load_robot

ROBOTS = ["planar3", "ur5", "panda", "puma560", "rpr"]


@pytest.mark.parametrize("name", ROBOTS)
def test_packed_tree_is_the_robot_pinocchio_reads(name):
    """Every field against Pinocchio's own parse of the same URDF (parents, placements, axes,
    supports), the gravity and the sensor map, with the dtypes and layout the kernels take."""
    sensor = Sensor(
        rotation=pin.utils.rpyToMatrix(0.1, -0.2, 0.3),
        translation=[0.01, -0.02, 0.05],
        axes=("fx", "fy", "tz"),
        sign=-1,
    )
    robot = load_robot(name, sensor=sensor)
    model = pin.buildModelFromUrdf(str(datasets_dir() / "robots" / f"{name}.urdf"))
    tree = pack_tree(robot)
    n, k = robot.n_joints, 3

    assert isinstance(tree, KinematicTree)
    assert tree._fields == (
        "parents",
        "prismatic",
        "rot0",
        "trans0",
        "axes",
        "ancestors",
        "a_root",
        "sensor",
    )
    shapes = {
        "parents": ((n,), np.int64),
        "prismatic": ((n,), np.bool_),
        "rot0": ((n, 3, 3), np.float64),
        "trans0": ((n, 3), np.float64),
        "axes": ((n, 3), np.float64),
        "ancestors": ((n, n), np.bool_),
        "a_root": ((6,), np.float64),
        "sensor": ((k, 6), np.float64),
    }
    for field, (shape, dtype) in shapes.items():
        value = getattr(tree, field)
        assert value.shape == shape, field
        assert value.dtype == dtype, field
        assert value.flags.c_contiguous, field

    assert model.njoints - 1 == n
    np.testing.assert_array_equal(tree.parents, np.array(model.parents[1:]) - 1)
    for i in range(n):
        placement = model.jointPlacements[i + 1]
        np.testing.assert_allclose(tree.rot0[i], placement.rotation, atol=1e-15)
        np.testing.assert_allclose(tree.trans0[i], placement.translation, atol=1e-15)
        short = model.joints[i + 1].shortname()
        assert tree.prismatic[i] == ("JointModelP" in short)
        for j in range(n):
            assert tree.ancestors[j, i] == (j + 1 in model.supports[i + 1]), (j, i)
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    for i in range(n):
        # column i of the joint Jacobian of joint i, in its own frame, is its unit axis
        jac = pin.getJointJacobian(model, data, i + 1, pin.ReferenceFrame.LOCAL)[:, i]
        axis = jac[:3] if tree.prismatic[i] else jac[3:]
        np.testing.assert_allclose(tree.axes[i], axis, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(tree.axes[i]), 1.0, atol=1e-12)
    np.testing.assert_array_equal(tree.a_root, [0.0, 0.0, 9.81, 0.0, 0.0, 0.0])
    # the sensor map: robot-on-sensor sign -1, force R^T f, torque R^T (n - p x f), 3 axes
    rt = sensor.rotation.T
    p = sensor.translation
    p_hat = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    full = np.block([[rt, np.zeros((3, 3))], [-rt @ p_hat, rt]])
    np.testing.assert_allclose(tree.sensor, -full[[0, 1, 5]], atol=1e-15)


def test_packed_tree_keeps_the_robot_gravity():
    robot = load_robot("planar3").replace(gravity=[1.0, -2.0, 3.0])
    np.testing.assert_array_equal(pack_tree(robot).a_root, [-1.0, 2.0, -3.0, 0.0, 0.0, 0.0])


def test_workspace_has_one_row_per_link():
    n = 4
    ws = workspace(n)
    assert isinstance(ws, Workspace)
    shapes = {
        "rot_link": (n, 3, 3),
        "pos_link": (n, 3),
        "rot_rel": (n, 3, 3),
        "trans_rel": (n, 3),
        "v": (n, 6),
        "v_r": (n, 6),
        "a_r": (n, 6),
        "blocks": (n, 6, 10),
        "scratch": (6, 10),
        "wrench": (n, 6),
        "motion": (n, 6),
    }
    assert ws._fields == tuple(shapes)
    for field, shape in shapes.items():
        assert getattr(ws, field).shape == shape, field
