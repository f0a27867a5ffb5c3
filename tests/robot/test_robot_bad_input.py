"""Bad robot descriptions and arguments raise the specific IdentError with a useful message."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ident.errors import IdentError, InputError, ParameterError, RobotError, UnknownJointError
from ident.params import (
    from_mass_com_inertia,
    from_pseudo_inertia,
    min_pseudo_inertia_eigenvalues,
    pseudo_inertia,
)
from ident.robot import Joint, Robot, Sensor, datasets_dir, load_robot, planar, planar3
from ident.robot.urdf import from_urdf, to_pinocchio

LINK = (
    '<link name="{name}"><inertial><mass value="1"/>'
    '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
)
JOINT = (
    '<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
)


def two_link_urdf(
    tmp_path: Path, names=("j1", "j2"), kinds=("revolute", "revolute"), child2="l2"
) -> Path:
    text = (
        '<robot name="two">'
        + '<link name="base"/>'
        + LINK.format(name="l1")
        + LINK.format(name="l2")
        + JOINT.format(name=names[0], kind=kinds[0], parent="base", child="l1")
        + JOINT.format(name=names[1], kind=kinds[1], parent="l1", child=child2)
        + "</robot>"
    )
    path = tmp_path / "two.urdf"
    path.write_text(text)
    return path


# -- URDF files --------------------------------------------------------------------------------


def test_valid_two_link_urdf_loads(tmp_path):
    robot = from_urdf(two_link_urdf(tmp_path))
    assert robot.joint_names == ("j1", "j2")


@pytest.mark.parametrize(
    "text", ["<robot name='x'><link", "not xml at all", ""], ids=["truncated", "text", "empty"]
)
def test_urdf_that_does_not_parse(tmp_path, text):
    path = tmp_path / "broken.urdf"
    path.write_text(text)
    with pytest.raises(RobotError, match=r"'broken\.urdf' does not parse"):
        from_urdf(path)
    with pytest.raises(RobotError, match="does not parse"):
        load_robot(path)


def test_urdf_joint_with_a_missing_child_link(tmp_path):
    with pytest.raises(RobotError, match=r"does not parse.*not contain a valid URDF"):
        from_urdf(two_link_urdf(tmp_path, child2="nowhere"))


def test_urdf_with_duplicate_joint_names(tmp_path):
    with pytest.raises(RobotError, match="does not parse"):
        from_urdf(two_link_urdf(tmp_path, names=("j", "j")))


@pytest.mark.parametrize("kind, dof", [("floating", 6), ("planar", 3)])
def test_urdf_with_an_unsupported_joint(tmp_path, kind, dof):
    path = two_link_urdf(tmp_path, kinds=(kind, "revolute"))
    with pytest.raises(
        RobotError, match=rf"joint 'j1' .* has {dof} degrees of freedom; only 1-DOF"
    ):
        from_urdf(path)


def test_urdf_without_moving_joints(tmp_path):
    path = tmp_path / "rigid.urdf"
    path.write_text(
        '<robot name="rigid"><link name="base"/>'
        + LINK.format(name="l1")
        + '<joint name="weld" type="fixed"><parent link="base"/><child link="l1"/></joint></robot>'
    )
    with pytest.raises(RobotError, match="has no moving joints"):
        from_urdf(path)


def test_missing_urdf_file(tmp_path):
    missing = tmp_path / "nope.urdf"
    with pytest.raises(RobotError, match=r"URDF file .*nope\.urdf' does not exist"):
        from_urdf(missing)
    with pytest.raises(RobotError, match=r"unknown robot .*nope\.urdf.*path to a \.urdf file"):
        load_robot(missing)


def test_unknown_robot_name_lists_the_choices():
    with pytest.raises(RobotError) as info:
        load_robot("puma600")
    message = str(info.value)
    assert "'puma600'" in message
    for name in ("planar3", "panda", "puma560", "rpr", "ur5"):
        assert name in message


def test_datasets_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("IDENT_DATASETS", str(tmp_path))
    assert datasets_dir() == tmp_path
    with pytest.raises(RobotError, match="bundled URDF \\(none\\)"):
        load_robot("panda")


# -- duplicate and unknown joint names ---------------------------------------------------------


def test_robot_with_duplicate_joint_names():
    joints = (Joint("a", "revolute", -1), Joint("a", "revolute", 0))
    with pytest.raises(RobotError, match=r"joint names must be unique, got \['a', 'a'\]"):
        Robot("dup", joints)


def test_joint_order_puts_data_in_the_robots_order():
    robot = planar3()
    names = ["joint3", "joint1", "joint2"]
    data = np.array([[3.0, 1.0, 2.0]])
    assert data[:, robot.joint_order(names)].tolist() == [[1.0, 2.0, 3.0]]


def test_joint_order_with_unknown_names():
    robot = planar3()
    with pytest.raises(UnknownJointError) as info:
        robot.joint_order(["joint1", "joint2", "elbow"])
    message = str(info.value)
    assert "unknown joints ['elbow']" in message
    assert "['joint1', 'joint2', 'joint3']" in message


def test_joint_order_with_missing_names():
    with pytest.raises(UnknownJointError, match=r"joints \['joint3'\] .* are missing"):
        planar3().joint_order(["joint2", "joint1"])


def test_joint_index_of_an_unknown_joint():
    with pytest.raises(UnknownJointError, match=r"has no joint 'wrist'; its joints are"):
        planar3().joint_index("wrist")


def test_unknown_joint_error_is_a_robot_error():
    assert issubclass(UnknownJointError, RobotError)


# -- wrong shapes and values -------------------------------------------------------------------


def test_nominal_of_the_wrong_shape():
    joints = planar3().joints
    with pytest.raises(InputError, match=r"nominal must have shape \(30,\), got \(29,\)"):
        Robot("r", joints, nominal=np.zeros(29))
    with pytest.raises(InputError, match=r"nominal must have shape \(30,\), got \(3, 10\)"):
        Robot("r", joints, nominal=np.zeros((3, 10)))


def test_nominal_with_nan():
    bad = np.array(planar3().nominal)
    bad[4] = np.nan
    with pytest.raises(InputError, match="nominal must be finite"):
        planar3().replace(nominal=bad)


def test_gravity_of_the_wrong_shape():
    with pytest.raises(InputError, match=r"gravity must have shape \(3,\), got \(2,\)"):
        planar3().replace(gravity=[0.0, -9.81])


def test_joint_with_bad_geometry():
    with pytest.raises(InputError, match=r"joint 'j' translation must have shape \(3,\)"):
        Joint("j", "revolute", -1, translation=(1.0, 2.0))
    with pytest.raises(InputError, match="joint 'j' rotation must be a rotation matrix"):
        Joint("j", "revolute", -1, rotation=2 * np.eye(3))
    with pytest.raises(InputError, match="rotation must be a rotation matrix"):
        Joint("j", "revolute", -1, rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(RobotError, match="axis must be a non-zero 3-vector"):
        Joint("j", "prismatic", -1, axis=(0.0, 0.0, 0.0))
    with pytest.raises(RobotError, match="axis must be a non-zero 3-vector"):
        Joint("j", "prismatic", -1, axis=(1.0, 0.0))


def test_joint_kind_and_parent_order():
    with pytest.raises(RobotError, match=r"kind must be one of \('revolute', 'prismatic'\)"):
        Joint("j", "spherical", -1)
    joints = (Joint("a", "revolute", 1), Joint("b", "revolute", -1))
    with pytest.raises(RobotError, match="parents must come before their children"):
        Robot("r", joints)
    with pytest.raises(RobotError, match="has no moving joints"):
        Robot("r", ())


def test_link_names_and_known_parameters():
    joints = planar3().joints
    with pytest.raises(RobotError, match="link_names must have 3 entries, got 2"):
        Robot("r", joints, link_names=("a", "b"))
    with pytest.raises(ParameterError, match="names link 4, the robot has 3 links"):
        Robot("r", joints, known={"my4": 0.0})
    with pytest.raises(ParameterError, match="unknown parameter name 'mq1'"):
        Robot("r", joints, known={"mq1": 0.0})


def test_sensor_description():
    with pytest.raises(InputError, match=r"sensor axes must be distinct names from"):
        Sensor(axes=("fx", "fw"))
    with pytest.raises(InputError, match="sensor axes must be distinct"):
        Sensor(axes=("fx", "fx"))
    with pytest.raises(InputError, match="sensor sign must be \\+1 or -1, got 0"):
        Sensor(sign=0)
    with pytest.raises(InputError, match="sensor rotation must be a rotation matrix"):
        Sensor(rotation=np.ones((3, 3)))
    with pytest.raises(InputError, match=r"sensor translation must have shape \(3,\)"):
        Sensor(translation=np.zeros(4))


def test_planar_generator_arguments():
    with pytest.raises(InputError, match="needs n >= 1 joints, got 0"):
        planar(0)
    with pytest.raises(InputError, match="lengths must be a scalar or have 3 entries, got 2"):
        planar(3, lengths=[1.0, 1.0])


def test_parameter_helpers_check_shapes():
    with pytest.raises(InputError, match=r"pi_link must have shape \(10,\), got \(9,\)"):
        pseudo_inertia(np.zeros(9))
    with pytest.raises(InputError, match=r"pi must have shape \(10 \* n_links,\), got \(7,\)"):
        min_pseudo_inertia_eigenvalues(np.zeros(7))


# -- bugs found in the lead's code (see the module docstring) ----------------------------------


def test_to_pinocchio_rejects_pi_of_the_wrong_shape():
    with pytest.raises(InputError, match=r"\(30,\)"):
        to_pinocchio(planar3(), np.zeros(29))


def test_to_pinocchio_rejects_nan_parameters():
    with pytest.raises(InputError, match="finite"):
        to_pinocchio(planar3(), np.full(30, np.nan))


def test_to_pinocchio_massless_link_is_finite():
    """A link with no mass but rotational inertia (like PUMA link 1) stays finite."""
    robot = planar3()
    pi = np.array(robot.nominal)
    pi[0:4] = 0.0
    model = to_pinocchio(robot, pi)
    assert np.all(np.isfinite(model.inertias[1].matrix()))
    assert model.inertias[1].inertia[2, 2] == pytest.approx(pi[9])


def test_to_pinocchio_keeps_a_negative_mass():
    """Unconstrained estimates can have m < 0; the model must still be the linear one."""
    robot = planar3()
    pi = np.array(robot.nominal)
    pi[10:14] = [-0.5, 0.0, 0.0, 0.0]  # link 2: its mass acts on joint 1 through l1
    model = to_pinocchio(robot, pi)
    data = model.createData()
    q, v, a = np.array([[0.3, -0.7, 1.1], [0.5, 0.2, -0.4], [1.0, -2.0, 0.5]])
    y = pin.computeJointTorqueRegressor(model, data, q, v, a)
    np.testing.assert_allclose(pin.rnea(model, data, q, v, a), y @ pi, rtol=1e-10, atol=1e-12)


def test_from_pseudo_inertia_rejects_a_3x3_matrix():
    with pytest.raises(InputError, match=r"\(4, 4\)"):
        from_pseudo_inertia(np.eye(3))


def test_from_mass_com_inertia_rejects_a_2d_com():
    with pytest.raises(InputError, match=r"\(3,\)"):
        from_mass_com_inertia(1.0, [0.0, 0.0], np.eye(3))


@pytest.mark.parametrize(
    "limits",
    [{"lower": 1.0, "upper": 0.0}, {"lower": np.nan}, {"velocity": -1.0}, {"effort": -5.0}],
    ids=["lower>upper", "nan", "negative-velocity", "negative-effort"],
)
def test_joint_rejects_bad_limits(limits):
    with pytest.raises(IdentError):
        Joint("j", "revolute", -1, **limits)
