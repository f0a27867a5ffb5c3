"""The bundled robot descriptions in ``datasets/robots/`` and the robot layer that reads them.

Every URDF is checked against independent references: its own XML read here with ElementTree
(joints, limits, and the inertial parameters of each rigid body, fixed-joint children merged by
hand), Pinocchio's own ``buildModelFromUrdf`` dynamics, and, for the paper's arm, the built-in
``planar3()``. The PUMA 560's base-parameter counts (36 torque, 41 base wrench) are measured on
Pinocchio's regressors, and ``ident.baseparams`` must give Pinocchio's counts for every robot.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ident.params import (
    from_mass_com_inertia,
    from_pseudo_inertia,
    is_physically_consistent,
    min_pseudo_inertia_eigenvalues,
    pseudo_inertia,
)
from ident.robot import bundled_urdfs, datasets_dir, load_robot, planar3
from ident.robot.urdf import from_urdf, to_pinocchio

ROBOTS = datasets_dir() / "robots"
# stem -> (number of moving joints, joint kinds)
EXPECTED = {
    "planar3": (3, "RRR"),
    "puma560": (6, "RRRRRR"),
    "rpr": (3, "RPR"),
    "panda": (7, "RRRRRRR"),
    "ur5": (6, "RRRRRR"),
}
STEMS = sorted(EXPECTED)


def urdf_path(stem: str) -> Path:
    return ROBOTS / f"{stem}.urdf"


# -- an independent reading of the URDF XML ---------------------------------------------------


def rpy_matrix(rpy) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _floats(text: str | None, default) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.array(default, dtype=float)


def _origin(el) -> tuple[np.ndarray, np.ndarray]:
    origin = el.find("origin") if el is not None else None
    if origin is None:
        return np.eye(3), np.zeros(3)
    return rpy_matrix(_floats(origin.get("rpy"), [0, 0, 0])), _floats(origin.get("xyz"), [0, 0, 0])


@dataclass
class XmlJoint:
    name: str
    kind: str
    parent: str
    child: str
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    limit: dict


def read_xml(path: Path) -> tuple[dict[str, np.ndarray], list[XmlJoint]]:
    """Per link its 10 standard parameters about its own frame; the joints in file order."""
    root = ET.parse(path).getroot()
    links = {}
    for link in root.findall("link"):
        pi = np.zeros(10)
        inertial = link.find("inertial")
        if inertial is not None:
            rot, com = _origin(inertial)
            mass = float(inertial.find("mass").get("value"))
            a = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
            ic = np.array(
                [
                    [a["ixx"], a["ixy"], a["ixz"]],
                    [a["ixy"], a["iyy"], a["iyz"]],
                    [a["ixz"], a["iyz"], a["izz"]],
                ]
            )
            pi = from_mass_com_inertia(mass, com, rot @ ic @ rot.T)
        links[link.get("name")] = pi
    joints = []
    for joint in root.findall("joint"):
        rot, xyz = _origin(joint)
        axis_el = joint.find("axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, [1, 0, 0])
        limit_el = joint.find("limit")
        limit = {k: float(v) for k, v in limit_el.attrib.items()} if limit_el is not None else {}
        joints.append(
            XmlJoint(
                joint.get("name"),
                joint.get("type"),
                joint.find("parent").get("link"),
                joint.find("child").get("link"),
                rot,
                xyz,
                axis / np.linalg.norm(axis),
                limit,
            )
        )
    return links, joints


def transform_params(pi: np.ndarray, rot: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Standard parameters of a body given in frame C, expressed in frame P where C = (rot, p)."""
    m = pi[0]
    c = pi[1:4] / m if m else np.zeros(3)  # a massless link (PUMA link 1) has h = 0
    i_o = np.array([[pi[4], pi[5], pi[7]], [pi[5], pi[6], pi[8]], [pi[7], pi[8], pi[9]]])
    i_c = i_o - m * (c @ c * np.eye(3) - np.outer(c, c))
    return from_mass_com_inertia(m, rot @ c + p, rot @ i_c @ rot.T)


def merged_bodies(path: Path):
    """Moving joints by name -> dict of parent (moving joint or None), placement, axis, kind,
    limits and ``pi``, the standard parameters of the rigid body the joint moves.

    Fixed joints are folded in: a moving joint's placement is taken relative to its nearest
    moving ancestor's frame, and links hanging on fixed joints are added to their moving body.
    """
    links, joints = read_xml(path)
    by_child = {j.child: j for j in joints}
    out = {}

    def frame_of(link: str):
        """(moving joint owning ``link`` or None for the root body, R, p of link in its frame)."""
        rot, p = np.eye(3), np.zeros(3)
        while link in by_child:
            j = by_child[link]
            if j.kind != "fixed":
                return j.name, rot, p
            rot, p = j.rotation @ rot, j.rotation @ p + j.translation
            link = j.parent
        return None, rot, p

    for j in joints:
        if j.kind == "fixed":
            continue
        owner, rot, p = frame_of(j.parent)
        out[j.name] = {
            "parent": owner,
            "rotation": rot @ j.rotation,
            "translation": rot @ j.translation + p,
            "axis": j.axis,
            "kind": j.kind,
            "limit": j.limit,
            "pi": np.zeros(10),
        }
    for link, pi in links.items():
        owner, rot, p = frame_of(link)
        if owner is not None:
            out[owner]["pi"] = out[owner]["pi"] + transform_params(pi, rot, p)
    return out


# -- the set of files -------------------------------------------------------------------------


def test_bundled_urdfs_are_the_documented_set():
    assert set(bundled_urdfs()) == set(EXPECTED)
    readme = (ROBOTS / "README.md").read_text()
    for stem in EXPECTED:
        assert f"{stem}.urdf" in readme


@pytest.mark.parametrize("stem", STEMS)
def test_urdf_loads_without_meshes_or_package_paths(stem):
    text = urdf_path(stem).read_text()
    assert "package://" not in text and "<mesh" not in text
    assert "<visual" not in text and "<collision" not in text


@pytest.mark.parametrize("stem", STEMS)
def test_load_robot_by_stem_matches_from_urdf(stem):
    robot = from_urdf(urdf_path(stem))
    n, kinds = EXPECTED[stem]
    assert robot.n_joints == n
    assert "".join("P" if j.kind == "prismatic" else "R" for j in robot.joints) == kinds
    loaded = load_robot(stem)
    # "planar3" names the built-in, which is the same arm (see test_planar3_urdf_is_planar3).
    assert loaded.joint_names == robot.joint_names
    np.testing.assert_allclose(loaded.nominal, robot.nominal, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(load_robot(urdf_path(stem)).nominal, robot.nominal)


@pytest.mark.parametrize("stem", STEMS)
def test_joints_limits_and_placements_match_the_xml(stem):
    robot = from_urdf(urdf_path(stem))
    ref = merged_bodies(urdf_path(stem))
    assert set(robot.joint_names) == set(ref)
    for joint in robot.joints:
        r = ref[joint.name]
        parent = robot.joints[joint.parent].name if joint.parent >= 0 else None
        assert parent == r["parent"], joint.name
        assert joint.kind == ("prismatic" if r["kind"] == "prismatic" else "revolute")
        np.testing.assert_allclose(joint.rotation, r["rotation"], atol=1e-12)
        np.testing.assert_allclose(joint.translation, r["translation"], atol=1e-12)
        np.testing.assert_allclose(joint.axis, r["axis"], atol=1e-12)
        if r["kind"] == "continuous":
            assert (joint.lower, joint.upper) == (-np.inf, np.inf)
        else:
            assert joint.lower == pytest.approx(r["limit"]["lower"], abs=1e-12)
            assert joint.upper == pytest.approx(r["limit"]["upper"], abs=1e-12)
            assert joint.lower < joint.upper
        if "velocity" in r["limit"]:
            assert joint.velocity == pytest.approx(r["limit"]["velocity"])
            assert joint.effort == pytest.approx(r["limit"]["effort"])


@pytest.mark.parametrize("stem", STEMS)
def test_nominal_parameters_match_the_xml_inertials(stem):
    """Mass, com and rotated central inertia of each body (fixed children merged) by hand."""
    robot = from_urdf(urdf_path(stem))
    ref = merged_bodies(urdf_path(stem))
    for i, name in enumerate(robot.joint_names):
        np.testing.assert_allclose(
            robot.nominal[10 * i : 10 * i + 10],
            ref[name]["pi"],
            rtol=1e-12,
            atol=1e-12,
            err_msg=name,
        )


def test_panda_hand_and_fingers_are_rigid_parts_of_link7():
    robot = from_urdf(urdf_path("panda"))
    assert robot.joint_names[-1] == "panda_joint7"
    assert robot.nominal[60] == pytest.approx(0.735522 + 0.73 + 2 * 0.015, abs=1e-12)


@pytest.mark.parametrize("stem", [s for s in STEMS if s != "puma560"])
def test_nominal_parameters_are_physically_consistent(stem):
    robot = from_urdf(urdf_path(stem))
    assert is_physically_consistent(robot.nominal)


def test_puma560_published_inertias_are_kept_verbatim_with_their_two_inconsistent_links():
    """Link 1 (m = 0 with Iyy = 0.35) and link 3 (0.086 > 0.066 + 0.0125) as published."""
    robot = from_urdf(urdf_path("puma560"))
    assert not is_physically_consistent(robot.nominal)
    bad = np.flatnonzero(min_pseudo_inertia_eigenvalues(robot.nominal) < -1e-12)
    assert bad.tolist() == [0, 2]
    # Joint 1 turns about the root z axis: link 1 contributes exactly Izz1 = 0.35 about it.
    assert robot.nominal[9] == pytest.approx(0.35, abs=1e-12)
    assert robot.nominal[10:13].tolist() == pytest.approx([17.4, 17.4 * 0.068, 17.4 * 0.006])


# -- the paper's arm ---------------------------------------------------------------------------


def test_planar3_urdf_is_planar3():
    ours, ref = from_urdf(urdf_path("planar3")), planar3()
    np.testing.assert_allclose(ours.nominal, ref.nominal, rtol=0, atol=1e-12)
    assert ours.joint_names == ref.joint_names
    assert ours.link_names == ref.link_names
    for a, b in zip(ours.joints, ref.joints, strict=True):
        assert (a.kind, a.parent) == (b.kind, b.parent)
        np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-12)
        np.testing.assert_allclose(a.translation, b.translation, atol=1e-12)
        np.testing.assert_allclose(a.axis, b.axis, atol=1e-12)
    np.testing.assert_array_equal(ours.position_limits, ref.position_limits)
    np.testing.assert_array_equal(ours.gravity, ref.gravity)


# -- Pinocchio round trip ----------------------------------------------------------------------


def random_q(robot, rng, n):
    lim = robot.position_limits
    lo = np.where(np.isfinite(lim[:, 0]), lim[:, 0], -np.pi)
    hi = np.where(np.isfinite(lim[:, 1]), lim[:, 1], np.pi)
    return rng.uniform(lo, hi, size=(n, robot.n_joints))


def pin_configuration(model: pin.Model, robot, q: np.ndarray, first: int = 1) -> np.ndarray:
    """Our one-coordinate q as the configuration of ``model`` (continuous joints: cos, sin)."""
    out = []
    for jid in range(first, model.njoints):
        value = q[robot.joint_index(model.names[jid])]
        out.extend([math.cos(value), math.sin(value)] if model.joints[jid].nq == 2 else [value])
    return np.array(out)


def rel_close(actual, desired, tol=1e-10):
    scale = max(1.0, float(np.max(np.abs(desired))))
    np.testing.assert_allclose(actual, desired, rtol=tol, atol=tol * scale)


@pytest.mark.parametrize("stem", STEMS)
def test_to_pinocchio_reproduces_pinocchio_urdf_dynamics(stem):
    robot = from_urdf(urdf_path(stem))
    ours, ref = to_pinocchio(robot), pin.buildModelFromUrdf(str(urdf_path(stem)))
    # Robot joint i is our joint i + 1, and Pinocchio's URDF model orders joints the same way.
    assert list(ours.names)[1:] == list(ref.names)[1:] == list(robot.joint_names)
    d_ours, d_ref = ours.createData(), ref.createData()
    rng = np.random.default_rng(7)
    for q in random_q(robot, rng, 20):
        v, a = rng.normal(size=(2, robot.n_joints))
        q_ref = pin_configuration(ref, robot, q)
        rel_close(pin.rnea(ours, d_ours, q, v, a), pin.rnea(ref, d_ref, q_ref, v, a))
        rel_close(np.triu(pin.crba(ours, d_ours, q)), np.triu(pin.crba(ref, d_ref, q_ref)))


@pytest.mark.parametrize("stem", STEMS)
def test_to_pinocchio_free_flyer_reproduces_pinocchio_urdf_dynamics(stem):
    """With a moving base too; the URDF model's root body is made massless like ours."""
    robot = from_urdf(urdf_path(stem))
    ours = to_pinocchio(robot, free_flyer=True)
    ref = pin.buildModelFromUrdf(str(urdf_path(stem)), pin.JointModelFreeFlyer())
    ref.inertias[1] = pin.Inertia.Zero()
    d_ours, d_ref = ours.createData(), ref.createData()
    rng = np.random.default_rng(8)
    for q in random_q(robot, rng, 10):
        base = pin.SE3ToXYZQUAT(pin.SE3.Random())
        v, a = rng.normal(size=(2, robot.n_joints + 6))
        q_ours = np.concatenate([base, q])
        q_ref = np.concatenate([base, pin_configuration(ref, robot, q, first=2)])
        rel_close(pin.rnea(ours, d_ours, q_ours, v, a), pin.rnea(ref, d_ref, q_ref, v, a))


@pytest.mark.parametrize("stem", STEMS)
def test_parameter_order_is_pinocchios(stem):
    """Pinocchio's regressor of the URDF model times pi is the torque of to_pinocchio(robot, pi)."""
    robot = from_urdf(urdf_path(stem))
    ref = pin.buildModelFromUrdf(str(urdf_path(stem)))
    rng = np.random.default_rng(9)
    pi = rng.normal(size=robot.n_params)
    pi[::10] = rng.uniform(0.5, 2.0, robot.n_joints)  # masses away from zero
    ours = to_pinocchio(robot, pi)
    d_ours, d_ref = ours.createData(), ref.createData()
    for q in random_q(robot, rng, 5):
        v, a = rng.normal(size=(2, robot.n_joints))
        y = pin.computeJointTorqueRegressor(ref, d_ref, pin_configuration(ref, robot, q), v, a)
        rel_close(y @ pi, pin.rnea(ours, d_ours, q, v, a))


# -- PUMA 560 base-parameter counts ------------------------------------------------------------


def numerical_rank(y: np.ndarray) -> int:
    s = np.linalg.svd(y, compute_uv=False)
    rank = int(np.sum(s > s[0] * max(y.shape) * np.finfo(float).eps))
    assert rank == len(s) or s[rank - 1] > 1e8 * s[rank], "no clear singular-value gap"
    return rank


def pinocchio_ranks(stem: str, n_states: int = 300) -> tuple[int, int, int]:
    """Numerical ranks of Pinocchio's torque, base-wrench and stacked regressors.

    The wrench rows come from a free-flyer model with the base at identity and still: rows 0-5
    of its regressor are the root wrench (all six axes, gravity along -z); the root body's own
    10 columns are dropped.
    """
    path = str(urdf_path(stem))
    fixed = pin.buildModelFromUrdf(path)
    ff = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    d_fixed, d_ff = fixed.createData(), ff.createData()
    rng = np.random.default_rng(3)
    robot = from_urdf(path)
    torque, wrench = [], []
    for q in random_q(robot, rng, n_states):
        v, a = rng.normal(size=(2, robot.n_joints))
        q_fixed = pin_configuration(fixed, robot, q)
        torque.append(pin.computeJointTorqueRegressor(fixed, d_fixed, q_fixed, v, a).copy())
        q_ff = np.r_[0, 0, 0, 0, 0, 0, 1, pin_configuration(ff, robot, q, first=2)]
        zero = np.zeros(6)
        y = pin.computeJointTorqueRegressor(ff, d_ff, q_ff, np.r_[zero, v], np.r_[zero, a])
        wrench.append(y[:6, 10:].copy())
    torque, wrench = np.vstack(torque), np.vstack(wrench)
    return (
        numerical_rank(torque),
        numerical_rank(wrench),
        numerical_rank(np.vstack([torque, wrench])),
    )


def test_puma560_has_36_torque_and_41_base_wrench_base_parameters():
    torque, wrench, combined = pinocchio_ranks("puma560")
    assert (torque, wrench) == (36, 41)
    # The torque model's identifiable combinations lie inside the wrench model's.
    assert combined == wrench


@pytest.mark.parametrize("stem", STEMS)
def test_ident_base_parameters_agree_with_pinocchio_ranks(stem):
    """ident.baseparams (own kernels, QR with pivoting) against Pinocchio's regressors."""
    baseparams = pytest.importorskip("ident.baseparams")
    robot = from_urdf(urdf_path(stem))
    counts = tuple(
        len(baseparams.base_parameters(robot, model, known={}).names)
        for model in ("torque", "wrench", "combined")
    )
    assert counts == pinocchio_ranks(stem)


# -- standard parameters <-> mass, com, inertia <-> pseudo-inertia -----------------------------


def point_mass_body(rng, k=6):
    """A rigid body of k point masses: its params and pseudo-inertia by their definitions."""
    masses = rng.uniform(0.1, 2.0, k)
    points = rng.normal(scale=0.3, size=(k, 3)) + rng.normal(size=3)
    m = masses.sum()
    h = masses @ points
    inertia = sum(
        mi * (x @ x * np.eye(3) - np.outer(x, x)) for mi, x in zip(masses, points, strict=True)
    )
    pi = np.array(
        [
            m,
            *h,
            inertia[0, 0],
            inertia[0, 1],
            inertia[1, 1],
            inertia[0, 2],
            inertia[1, 2],
            inertia[2, 2],
        ]
    )
    ext = np.hstack([points, np.ones((k, 1))])
    j = (masses[:, None] * ext).T @ ext
    return masses, points, pi, j


def test_pseudo_inertia_and_mass_com_inertia_round_trips_on_point_mass_bodies():
    rng = np.random.default_rng(11)
    for _ in range(50):
        masses, points, pi, j = point_mass_body(rng)
        np.testing.assert_allclose(pseudo_inertia(pi), j, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(from_pseudo_inertia(j), pi, rtol=1e-12, atol=1e-12)
        c = pi[1:4] / pi[0]
        ic = sum(
            mi * ((x - c) @ (x - c) * np.eye(3) - np.outer(x - c, x - c))
            for mi, x in zip(masses, points, strict=True)
        )
        np.testing.assert_allclose(from_mass_com_inertia(pi[0], c, ic), pi, rtol=1e-12, atol=1e-12)
        assert is_physically_consistent(pi)


def test_inconsistent_bodies_are_detected():
    # Central moments (1, 1, 3) break the triangle inequality 3 <= 1 + 1.
    assert not is_physically_consistent(
        from_mass_com_inertia(1.0, [0.1, 0, 0], np.diag([1, 1, 3.0]))
    )
    assert not is_physically_consistent(from_mass_com_inertia(-1.0, [0, 0, 0], np.eye(3)))
    assert is_physically_consistent(from_mass_com_inertia(1.0, [0.1, 0, 0], np.diag([1, 1, 2.0])))


@pytest.mark.parametrize("stem", STEMS)
def test_bundled_link_parameters_round_trip(stem):
    robot = from_urdf(urdf_path(stem))
    for link in robot.nominal.reshape(-1, 10):
        np.testing.assert_allclose(from_pseudo_inertia(pseudo_inertia(link)), link, atol=1e-14)
        m = link[0]
        if m > 0:
            c = link[1:4] / m
            i_o = np.array(
                [
                    [link[4], link[5], link[7]],
                    [link[5], link[6], link[8]],
                    [link[7], link[8], link[9]],
                ]
            )
            i_c = i_o - m * (c @ c * np.eye(3) - np.outer(c, c))
            np.testing.assert_allclose(from_mass_com_inertia(m, c, i_c), link, atol=1e-13)
