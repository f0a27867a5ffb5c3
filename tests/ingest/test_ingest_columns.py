"""Column maps (``--columns``): parsed once from the user's words, resolved on a header, read."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.errors import InputError, LogError, UnknownJointError
from ident.ingest import ColumnMap, Log, LogMapping, inspect_file, read_log
from ident.robot import load_robot, planar3
from tests.conftest import bundled_robot, shared_dir
from tests.estimation.conftest import make_log

PANDA_MAP = "q={joint}_pos,dq={joint}_vel,tau={joint}_effort"


def _panda_files():
    folder = shared_dir("realdata", "panda-gaz2019")
    return folder / "panda_exciting_traj1_DERIVED.csv", folder / "panda_arm_gaz2019_DERIVED.urdf"


def _write(path, columns, data):
    path.write_text(",".join(columns) + "\n" + "\n".join(
        ",".join(f"{v:.17g}" for v in row) for row in data) + "\n")  # fmt: skip


# -- the words -------------------------------------------------------------------------------


def test_words_parse_into_patterns_plain_names_and_a_time_column():
    cmap = ColumnMap.parse("q={joint}_pos, dq={joint}_vel,tau={joint}_effort,fx=force.x,t=time")
    assert dict(cmap.joints) == {"q": "{joint}_pos", "dq": "{joint}_vel", "tau": "{joint}_effort"}
    assert dict(cmap.axes) == {"fx": "force.x"} and cmap.time == "time" and cmap.strict
    assert ColumnMap.parse(str(cmap)) == cmap  # the words round-trip
    assert ColumnMap.parse('{"q": "{joint}_pos", "t": "time"}') == ColumnMap.parse(
        "q={joint}_pos,t=time"
    )
    assert ColumnMap.parse({"dq": "v{j}", "time_scale": "1e-9"}).time_scale == 1e-9
    assert not ColumnMap.parse("rostopic").strict  # presets name columns that may be absent
    assert ColumnMap.parse(None) == ColumnMap()


@pytest.mark.parametrize(
    ("words", "match"),
    [
        ("q=pos", r"needs exactly one of \{joint\}, \{i\}, \{j\}"),
        ("q={joint}", "needs text besides"),
        ("qq={joint}_x", "unknown role 'qq'"),
        ("q", "expected ROLE=COLUMN"),
        ("q={joint}_a,q={joint}_b", "given twice"),
        ("time_scale=fast", "time_scale must be a number"),
        ("time_scale=-1", "time_scale must be a positive number"),
        ("name={joint}", r"needs exactly one of \{i\}, \{j\}"),
        ("{not json", "invalid JSON"),
    ],
)
def test_bad_words_say_what_is_expected(words, match):
    with pytest.raises(InputError, match=match):
        ColumnMap.parse(words)


# -- resolving on a header -------------------------------------------------------------------


def test_joint_patterns_name_the_joints_after_the_columns():
    header = ["stamp", "b.position", "a.position", "b.velocity", "a.velocity", "force.x"]
    roles = ColumnMap.parse("t=stamp,q={joint}.position,dq={joint}.velocity,fx=force.x").resolve(
        header
    )
    assert roles.names == ("b", "a") and roles.joint_columns("dq") == [3, 4]
    assert roles.time == 0 and roles.axes == (("fx", 5),)
    assert roles.describe()["q"] == ["b.position", "a.position"]


def test_the_robots_joints_leave_other_columns_out_and_fix_the_spelling():
    header = ["t", "Arm_J1_pos", "finger_pos", "Arm_J1_vel", "finger_vel", "arm_j1_eff"]
    cmap = ColumnMap.parse("q={joint}_pos,dq={joint}_vel,tau={joint}_eff")
    with pytest.raises(LogError, match="do not match the q columns"):
        cmap.resolve(header)  # the finger has no torque column
    roles = cmap.resolve(header, joint_names=["arm_j1"])
    assert roles.names == ("arm_j1",) and roles.joint_columns("tau") == [5]


def test_a_column_the_map_names_must_be_there_unless_a_preset_names_it():
    with pytest.raises(LogError, match=r"tau=\{joint\}_effort, which matches no column"):
        ColumnMap.parse("q={joint}_pos,tau={joint}_effort").resolve(["t", "a_pos"])
    with pytest.raises(LogError, match=r"fx=force.x, no such column"):
        ColumnMap.parse("fx=force.x").resolve(["t", "q1", "dq1"])
    with pytest.raises(LogError, match="time column 'time'"):
        ColumnMap.parse("t=time").resolve(["t", "q1"])
    roles = ColumnMap.parse("ur_rtde").resolve(["timestamp", "actual_q_0", "actual_qd_0"])
    assert roles.joint_columns("ddq") is None and roles.names == ("1",)


def test_unmapped_quantities_keep_their_default_names():
    roles = ColumnMap.parse("q={joint}_pos").resolve(["t", "a_pos", "dq_a", "fx", "tz"])
    assert roles.joint_columns("dq") == [2] and [a for a, _ in roles.axes] == ["fx", "tz"]


# -- reading ---------------------------------------------------------------------------------


def test_ros_style_names_read_into_the_log_they_were_written_from(tmp_path):
    """``shoulder_pan_joint.effort``-style columns of a UR5 export, wrench as ``force.x``."""
    robot = bundled_robot("ur5")
    log = make_log(robot, duration=0.2)
    columns, data = ["time"], [log.t[:, None]]
    for field, values in (("position", log.q), ("velocity", log.dq), ("effort", log.tau)):
        columns += [f"{j}.{field}" for j in robot.joint_names]
        data.append(values)
    columns += ["force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z", "note"]
    data += [log.wrench, np.zeros((log.n_samples, 1))]
    path = tmp_path / "ur5_export.csv"
    _write(path, columns, np.hstack(data))
    words = ("t=time,q={joint}.position,dq={joint}.velocity,tau={joint}.effort,fx=force.x,"
             "fy=force.y,fz=force.z,tx=torque.x,ty=torque.y,tz=torque.z")  # fmt: skip
    back = LogMapping.parse(words).read(path, robot=robot)
    assert back.equals(log.replace(ddq=None))
    assert inspect_file(path, LogMapping.parse(words))["layout"] == "wide"


def test_numbered_patterns_take_the_robots_names_and_time_scale_converts(tmp_path):
    t_ns = 1_000_000_000 + np.arange(5) * 2_000_000
    data = np.column_stack([t_ns, np.ones((5, 6)), np.full((5, 3), 2.0)])
    path = tmp_path / "numbered.csv"
    _write(path, ["stamp_ns", "pos1", "pos2", "pos3", "vel1", "vel2", "vel3", "fx", "fy", "tz"],
           data)  # fmt: skip
    words = "t=stamp_ns,time_scale=1e-9,q=pos{j},dq=vel{j}"
    log = read_log(path, robot=planar3(), column_map=words)
    assert log.joint_names == planar3().joint_names
    np.testing.assert_allclose(np.diff(log.t), 2e-3, rtol=1e-12)


def test_a_pair_of_files_takes_the_joint_words_for_one_and_the_axes_for_the_other(tmp_path):
    js, ws = tmp_path / "j.csv", tmp_path / "w.csv"
    _write(js, ["t", "a_pos", "a_vel"], np.column_stack([np.arange(10) * 0.01, np.ones((10, 2))]))
    _write(ws, ["t", "Fx"], np.column_stack([np.arange(10) * 0.01, np.arange(10.0)]))
    log = read_log((js, ws), column_map="q={joint}_pos,dq={joint}_vel,fx=Fx")
    assert log.joint_names == ("a",) and log.axes == ("fx",)


def test_mapping_words_are_checked_and_round_trip():
    mapping = LogMapping.parse(PANDA_MAP, joint_topic="/franka/joint_states", time_source="log")
    assert LogMapping.from_words(mapping.words) == mapping
    assert mapping.override(LogMapping.parse(time_source="header")) == mapping  # defaults unset
    with pytest.raises(InputError, match="time_source must be one of"):
        LogMapping.parse(time_source="wall")
    with pytest.raises(InputError, match="without spaces"):
        LogMapping.parse(joint_topic="/a b")
    with pytest.raises(InputError, match="unknown mapping options"):
        LogMapping.from_words({"column": "q={joint}_p"})


# -- the real Panda log (Gaz et al. 2019) ----------------------------------------------------


@pytest.fixture(scope="module")
def panda_raw():
    """The raw exports the CSV was reshaped from (sample-major text files): an independent read."""
    raw = shared_dir("realdata", "panda-gaz2019", "raw")
    t = np.loadtxt(raw / "exciting_traj_time.txt")
    q = np.loadtxt(raw / "exciting_traj_positions.txt").reshape(-1, 7)
    tau = np.loadtxt(raw / "exciting_traj_torques.txt").reshape(-1, 7)
    return t, q, tau


def test_the_panda_log_reads_through_columns_as_joint_data_only(panda_raw):
    csv, urdf = _panda_files()
    robot = load_robot(urdf)
    log = LogMapping.parse(PANDA_MAP).read(csv, robot=robot)
    assert isinstance(log, Log) and log.n_samples == 20544
    assert log.joint_names == robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert not log.has_wrench and log.ddq is None and log.tau is not None
    t, q, tau = panda_raw
    np.testing.assert_array_equal(log.t, t)
    np.testing.assert_array_equal(log.q, q)
    np.testing.assert_array_equal(log.tau, tau)


def test_the_panda_log_without_columns_has_no_joints_and_says_how_to_name_them():
    csv, urdf = _panda_files()
    with pytest.raises(LogError, match=r"no joint position columns.*--columns"):
        read_log(csv, robot=load_robot(urdf))
    with pytest.raises(UnknownJointError, match=r"names the joints.*none of the robot's"):
        read_log(csv, robot=planar3(), column_map=PANDA_MAP)


def test_inspect_finds_the_panda_roles_under_the_columns():
    csv, urdf = _panda_files()
    result = CliRunner().invoke(app, ["inspect", str(csv), "--columns", PANDA_MAP, "--robot",
                                      str(urdf), "--json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["layout"] == "joints" and summary["time_column"] == "t"
    assert summary["joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert summary["roles"]["tau"] == [f"panda_joint{i}_effort" for i in range(1, 8)]
    assert summary["roles"]["dq"][0] == "panda_joint1_vel" and "ddq" not in summary["roles"]
    assert summary["joint_columns"] == {"q": 7, "dq": 7, "tau": 7} and summary["axes"] == []
    table = CliRunner().invoke(app, ["inspect", str(csv), "--columns", PANDA_MAP])
    assert table.exit_code == 0 and "roles" in table.output
    assert "panda_joint7_effort" in table.output
