"""URDFs under ReadLimits (size, nesting, joints: checked before Pinocchio sees the file), the
inertial checks, and the isolated parser process; with positive controls at every limit.

Before these checks, a chain of 4000 joints killed the process that parsed it (SIGSEGV in
Pinocchio's recursive parser) and 3000 joints took 24 s.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from ident.errors import RobotError
from ident.limits import MiB, ReadLimits
from ident.robot import datasets_dir, load_robot
from ident.robot.isolated import from_urdf_isolated, urdf_worker
from ident.robot.urdf import from_urdf
from ident.robot.urdf_check import check_urdf
from tests.ingest.bombs import chain_urdf

ROBOTS = datasets_dir() / "robots"
LINK = (
    '<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>'
    '<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>'
)
JOINT = (
    '<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
)


def one_link(tmp_path: Path, mass="1", ixx="0.01", iyy="0.02", izz="0.02", head="") -> Path:
    text = (
        f'{head}<robot name="one"><link name="base"/>'
        + LINK.format(name="l1", mass=mass, ixx=ixx, iyy=iyy, izz=izz)
        + JOINT.format(name="j1", parent="base", child="l1")
        + "</robot>"
    )
    path = tmp_path / "one.urdf"
    path.write_text(text)
    return path


def write(tmp_path: Path, text: str, name: str = "r.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_chain_at_max_joints_loads_and_one_more_is_refused_before_pinocchio(tmp_path):
    limits = ReadLimits(max_joints=64)
    robot = from_urdf(write(tmp_path, chain_urdf(64)), limits=limits)
    assert robot.n_joints == 64  # positive control at the limit
    start = time.perf_counter()
    with pytest.raises(RobotError, match=r"more than 64 joints \(max_joints\)"):
        from_urdf(write(tmp_path, chain_urdf(65)), limits=limits)
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("n", [4000, 10_000])
def test_chains_that_crashed_or_stalled_pinocchio_are_refused_in_milliseconds(tmp_path, n):
    path = write(tmp_path, chain_urdf(n))
    start = time.perf_counter()
    with pytest.raises(RobotError, match="max_joints"):
        from_urdf(path)
    with pytest.raises(RobotError, match="max_joints"):
        load_robot(path)
    assert time.perf_counter() - start < 2.0  # measured ~10 ms; Pinocchio: SIGSEGV


def test_the_default_joint_limit_takes_every_example_robot_data_urdf():
    """Positive control: the joint counts of real robots are far below ``max_joints``."""
    from importlib.metadata import distribution  # example-robot-data (dev extra), via cmeel

    root = Path(
        distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data")
    )
    counts = [
        check_urdf(p.read_bytes(), p.name).joints
        for p in sorted(root.glob("**/*.urdf"))
        if p.stat().st_size < ReadLimits().max_urdf_bytes
    ]
    assert len(counts) > 50 and max(counts) < ReadLimits().max_joints


def test_deep_nesting_is_refused_without_recursion(tmp_path):
    deep = "<robot name='d'>" + "<a>" * 100_000 + "</a>" * 100_000 + "</robot>"
    with pytest.raises(RobotError, match=r"nested deeper than 32 \(max_xml_depth\)"):
        from_urdf(write(tmp_path, deep))


def test_entities_and_internal_dtds_are_refused(tmp_path):
    laughs = (
        '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">'
        + "".join(
            f'<!ENTITY a{i} "{"&a;" * 10 if i == 0 else f"&a{i - 1};" * 10}">' for i in range(9)
        )
        + ']><robot name="&a8;"><link name="base"/></robot>'
    )
    with pytest.raises(RobotError, match="internal subset"):
        from_urdf(write(tmp_path, laughs))
    # positive control: an XML declaration and a plain DOCTYPE are fine
    path = one_link(tmp_path, head='<?xml version="1.0"?><!DOCTYPE robot>')
    assert from_urdf(path).n_joints == 1


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16", "utf-16-le", "utf-16-be"])
def test_entities_are_refused_in_any_encoding_before_they_expand(tmp_path, encoding):
    """The inertial check parses with ElementTree (which expands internal entities): the
    declaration is refused first, whatever the encoding (a byte search for UTF-8 ``<!ENTITY``
    missed UTF-16)."""
    from ident.robot.inertials import urdf_inertial_problems

    name = "UTF-8" if encoding == "utf-8" else "UTF-16"
    bom = {"utf-16-le": b"\xff\xfe", "utf-16-be": b"\xfe\xff"}.get(encoding, b"")
    head = f'<?xml version="1.0" encoding="{name}"?>'
    laughs = (
        head + '<!DOCTYPE robot [<!ENTITY a "aaaaaaaaaa">'
        + "".join(f'<!ENTITY a{i} "{("&a;" if i == 0 else f"&a{i - 1};") * 10}">' for i in range(9))
        + ']><robot name="&a8;"><link name="base"/></robot>'
    )  # fmt: skip
    data = bom + laughs.encode(encoding)
    with pytest.raises(RobotError, match="declares XML entities"):
        urdf_inertial_problems(data)
    path = tmp_path / "laughs.urdf"
    path.write_bytes(data)
    with pytest.raises(RobotError, match=r"internal subset|declares XML entities"):
        from_urdf(path, strict_inertials=True)
    # positive control: the same encoding without the DTD is read, its bad mass named
    plain = head + '<robot name="r"><link name="l"><inertial><mass value="-1"/><inertia ixx="1" ' \
        'iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>'  # fmt: skip
    assert urdf_inertial_problems(bom + plain.encode(encoding)) == [
        "link l: mass must be > 0 kg, got -1"
    ]


def test_a_file_over_max_urdf_bytes_is_refused_before_reading(tmp_path):
    path = write(tmp_path, chain_urdf(3) + "<!--" + "x" * (2 * MiB) + "-->")
    with pytest.raises(RobotError, match=r"more than the limit of 1048576 \(max_urdf_bytes\)"):
        from_urdf(path, limits=ReadLimits(max_urdf_bytes=1 * MiB))
    assert from_urdf(path, limits=ReadLimits(max_urdf_bytes=3 * MiB)).n_joints == 3


def test_a_urdf_must_be_a_regular_file(tmp_path):
    zero = tmp_path / "zero.urdf"
    zero.symlink_to("/dev/zero")
    with pytest.raises(RobotError, match="not a regular file"):
        from_urdf(zero)


@pytest.mark.parametrize(
    "values, pattern",
    [
        ({"mass": "nan"}, r"mass value='nan' is not a finite number"),
        ({"mass": "-1"}, r"negative mass -1.0 kg"),
        ({"ixx": "inf"}, r"inertia ixx='inf' is not a finite number"),
        ({"izz": "1e400"}, r"inertia izz='1e400' is not a finite number"),
        ({"mass": "heavy"}, r"mass value='heavy' is not a finite number"),
    ],
)
def test_non_finite_inertials_and_negative_masses_are_always_refused(tmp_path, values, pattern):
    with pytest.raises(RobotError, match=pattern):
        from_urdf(one_link(tmp_path, **values))


@pytest.mark.parametrize(
    "values, pattern",
    [
        ({"ixx": "0.01", "iyy": "0.02", "izz": "0.04"}, "triangle inequality"),
        ({"ixx": "-0.01", "iyy": "0.02", "izz": "0.02"}, "positive semidefinite"),
    ],
)
def test_non_physical_inertia_tensors_are_refused_when_strict(tmp_path, values, pattern):
    path = one_link(tmp_path, **values)
    with pytest.raises(RobotError, match=rf"inertials are not physical: .*{pattern}"):
        from_urdf(path, strict_inertials=True)
    assert from_urdf(path).n_joints == 1  # the default accepts them, as published URDFs need


def test_the_strict_check_holds_for_real_bodies_and_names_the_known_exception():
    """Boxes, rods and the bundled arms pass; the PUMA 560 table (link 1: Izz only) does not."""
    for stem in ("planar3", "rpr", "panda", "ur5"):
        assert from_urdf(ROBOTS / f"{stem}.urdf", strict_inertials=True).nominal is not None
    with pytest.raises(RobotError, match=r"link1.*triangle inequality"):
        from_urdf(ROBOTS / "puma560.urdf", strict_inertials=True)
    a, b, c = 0.3, 0.2, 0.1  # a solid box: I = m/12 (b² + c², ...)
    box = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) / 12
    assert check_urdf(one_link_bytes(*np.diag(box)), "box", strict_inertials=True).joints == 1


def one_link_bytes(ixx: float, iyy: float, izz: float) -> bytes:
    return (
        '<robot name="one"><link name="base"/>'
        + LINK.format(name="l1", mass=1, ixx=ixx, iyy=iyy, izz=izz)
        + JOINT.format(name="j1", parent="base", child="l1")
        + "</robot>"
    ).encode()


# -- the isolated parser ---------------------------------------------------------------------


def test_the_isolated_parser_gives_the_in_process_robot():
    for stem in ("panda", "rpr", "puma560"):
        isolated = from_urdf_isolated(ROBOTS / f"{stem}.urdf")
        direct = from_urdf(ROBOTS / f"{stem}.urdf")
        assert isolated.joint_names == direct.joint_names and isolated.name == direct.name
        np.testing.assert_array_equal(isolated.nominal, direct.nominal)
        for a, b in zip(isolated.joints, direct.joints, strict=True):
            np.testing.assert_array_equal(a.rotation, b.rotation)
            np.testing.assert_array_equal(a.translation, b.translation)


def test_the_isolated_parser_reports_the_checks_and_parser_errors(tmp_path):
    with pytest.raises(RobotError, match="max_joints"):
        from_urdf_isolated(write(tmp_path, chain_urdf(300)))
    with pytest.raises(RobotError, match=r"'shown\.urdf' does not parse"):
        from_urdf_isolated(write(tmp_path, "<robot name='x'><link"), label="shown.urdf")
    broken = write(tmp_path, chain_urdf(2).replace('link="l1"/><origin', 'link="zz"/><origin'))
    with pytest.raises(RobotError, match="does not parse"):
        from_urdf_isolated(broken)


@pytest.mark.slow
def test_a_parser_crash_is_contained_and_the_next_parse_works(tmp_path):
    """With the joint limit lifted, 10 000 joints crash Pinocchio: in the worker, not here."""
    lifted = ReadLimits(max_joints=20_000, max_urdf_bytes=64 * MiB)
    from_urdf_isolated(ROBOTS / "rpr.urdf")
    before = urdf_worker().pid
    with pytest.raises(RobotError, match=r"parser crashed on this file \(SIGSEGV\)"):
        from_urdf_isolated(write(tmp_path, chain_urdf(10_000)), limits=lifted)
    assert from_urdf_isolated(ROBOTS / "rpr.urdf").n_joints == 3  # a new worker
    assert urdf_worker().pid not in (None, before)
    start = time.perf_counter()
    with pytest.raises(RobotError, match="took longer than 1 s"):
        from_urdf_isolated(write(tmp_path, chain_urdf(3000)), limits=lifted, timeout=1.0)
    assert time.perf_counter() - start < 10.0
    assert from_urdf_isolated(ROBOTS / "rpr.urdf").n_joints == 3
