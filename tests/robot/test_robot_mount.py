"""The robot's mount: sensor pose, sign and axes, gravity, and a sensor at a URDF link."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ident.errors import InputError, RobotError
from ident.regressors import base_wrench, sensor_rows
from ident.robot import RobotMount, load_robot, planar3, read_sensor_file, rpy_matrix
from ident.robot.urdf import from_urdf
from tests.conftest import random_states

# a sensor link under the UR5's base: base_link -> ft_mount -> ft_sensor, both joints fixed
MOUNT_XYZ, MOUNT_RPY = (0.01, -0.02, -0.05), (0.1, -0.2, 0.3)
SENSOR_XYZ, SENSOR_RPY = (0.0, 0.0, -0.03), (0.0, 0.0, 1.5707963267948966)
SENSOR_LINKS = f"""
  <link name="ft_mount"/>
  <joint name="ft_mount_joint" type="fixed"><parent link="base_link"/><child link="ft_mount"/>
    <origin xyz="{" ".join(map(str, MOUNT_XYZ))}" rpy="{" ".join(map(str, MOUNT_RPY))}"/></joint>
  <link name="ft_sensor"/>
  <joint name="ft_sensor_joint" type="fixed"><parent link="ft_mount"/><child link="ft_sensor"/>
    <origin xyz="{" ".join(map(str, SENSOR_XYZ))}" rpy="{" ".join(map(str, SENSOR_RPY))}"/></joint>
"""


@pytest.fixture(scope="module")
def ur5_with_sensor(tmp_path_factory):
    from ident.robot import datasets_dir

    text = (datasets_dir() / "robots" / "ur5.urdf").read_text()
    path = tmp_path_factory.mktemp("urdf") / "ur5_ft.urdf"
    path.write_text(text.replace("</robot>", SENSOR_LINKS + "</robot>"))
    return from_urdf(path)


def test_rpy_is_the_urdf_convention():
    rng = np.random.default_rng(3)
    for rpy in rng.uniform(-3, 3, (20, 3)):
        np.testing.assert_allclose(rpy_matrix(rpy), pin.rpy.rpyToMatrix(*rpy), atol=1e-15)


def test_a_mount_sets_what_it_gives_and_keeps_the_rest():
    robot = planar3()
    mounted = RobotMount.parse(
        sensor={"xyz": [0.1, 0, -0.2], "rpy": "0 0 1.0", "sign": -1}, gravity="0,-9.81,0"
    ).apply(robot)
    np.testing.assert_array_equal(mounted.sensor.translation, [0.1, 0, -0.2])
    np.testing.assert_allclose(mounted.sensor.rotation, pin.rpy.rpyToMatrix(0, 0, 1.0))
    assert mounted.sensor.sign == -1 and mounted.sensor.axes == robot.sensor.axes
    np.testing.assert_array_equal(mounted.gravity, [0, -9.81, 0])
    assert robot.sensor.sign == 1 and robot.gravity[2] == -9.81  # the description is untouched
    axes = RobotMount.parse(sensor={"axes": "fx, fy"}).apply(robot)
    assert axes.sensor.axes == ("fx", "fy")
    np.testing.assert_array_equal(axes.gravity, robot.gravity)
    assert RobotMount.parse().apply(robot) is robot
    mount = RobotMount.parse(sensor={"xyz": [1, 2, 3], "axes": ["fz"]}, gravity=[0, 0, -9.8])
    assert RobotMount.parse(**mount.words) == mount


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sensor": {"pose": [0, 0, 0]}}, r"unknown keys \['pose'\]"),
        ({"sensor": {"sign": 2}}, "sign must be"),
        ({"sensor": {"axes": ["fw"]}}, "sensor axes must be"),
        ({"sensor": {"xyz": [0, 0]}}, "xyz must be three"),
        ({"sensor": {"rpy": ["a", 0, 0]}}, "rpy must be three numbers"),
        ({"gravity": "0,0"}, "gravity must be three"),
        ({"gravity": "0,0,nan"}, "three finite numbers"),
        ({"sensor": {"frame": "a", "xyz": [0, 0, 0]}}, "pose is given twice"),
        ({"sensor": {"frame": "a"}, "sensor_frame": "b"}, "frame is given twice"),
    ],
)
def test_bad_mount_words_say_what_is_expected(kwargs, match):
    with pytest.raises(InputError, match=match):
        RobotMount.parse(**kwargs)


def test_a_sensor_frame_takes_the_pose_of_a_link_fixed_to_the_root(ur5_with_sensor):
    mounted = RobotMount.parse(sensor_frame="ft_sensor").apply(ur5_with_sensor)
    # the composition of the two fixed joints, from the XML numbers (independent of Pinocchio)
    r1, r2 = rpy_matrix(MOUNT_RPY), rpy_matrix(SENSOR_RPY)
    np.testing.assert_allclose(mounted.sensor.rotation, r1 @ r2, atol=1e-15)
    expected = np.array(MOUNT_XYZ) + r1 @ np.array(SENSOR_XYZ)
    np.testing.assert_allclose(mounted.sensor.translation, expected, atol=1e-15)
    # the same sensor given by its pose measures the same rows
    by_pose = RobotMount.parse(sensor={"xyz": mounted.sensor.translation.tolist(),
                                       "rpy": pin.rpy.matrixToRpy(r1 @ r2).tolist()}
                               ).apply(ur5_with_sensor)  # fmt: skip
    q, dq, ddq = random_states(ur5_with_sensor, 20)
    a = sensor_rows(mounted, base_wrench(mounted, q, dq, ddq))
    b = sensor_rows(by_pose, base_wrench(by_pose, q, dq, ddq))
    np.testing.assert_allclose(a, b, atol=1e-12)
    at_root = sensor_rows(ur5_with_sensor, base_wrench(ur5_with_sensor, q, dq, ddq))
    assert np.abs(a - at_root).max() > 0.1  # and not the rows of a sensor at the root


def test_a_moving_or_unknown_link_is_refused_clearly(ur5_with_sensor):
    with pytest.raises(RobotError, match=r"moves with joint 'wrist_3_joint'.*fixed to the root"):
        RobotMount.parse(sensor_frame="ee_link").apply(ur5_with_sensor)
    with pytest.raises(RobotError, match=r"no link frame 'ft'.*\['base_link', 'base', 'ft_mount'"):
        RobotMount.parse(sensor_frame="ft").apply(ur5_with_sensor)
    with pytest.raises(RobotError, match="only URDF robots list their links"):
        RobotMount.parse(sensor_frame="base").apply(planar3())
    ur5 = load_robot("ur5")  # the UR5's "base" link: base_link turned by pi about z
    np.testing.assert_allclose(RobotMount.parse(sensor_frame="base").apply(ur5).sensor.rotation,
                               rpy_matrix((0, 0, -3.14159265359)), atol=1e-15)  # fmt: skip


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_sensor_files_in_yaml_and_json(tmp_path, suffix):
    path = tmp_path / f"sensor{suffix}"
    if suffix == ".yaml":
        path.write_text("xyz: [0, 0, -0.05]\nrpy: [0, 0, 3.14159]\nsign: -1\naxes: [fx, fy, tz]\n")
    else:
        path.write_text('{"xyz": [0, 0, -0.05], "rpy": [0, 0, 3.14159], "sign": -1, '
                        '"axes": ["fx", "fy", "tz"]}')  # fmt: skip
    mount = RobotMount.parse(sensor=read_sensor_file(path))
    assert mount == RobotMount(xyz=(0, 0, -0.05), rpy=(0, 0, 3.14159), sign=-1,
                               axes=("fx", "fy", "tz"))  # fmt: skip
    bad = tmp_path / f"bad{suffix}"
    bad.write_text("[1, 2]")
    with pytest.raises(InputError, match="must hold a mapping"):
        read_sensor_file(bad)
    with pytest.raises(InputError, match="cannot read"):
        read_sensor_file(tmp_path / "missing.yaml")
