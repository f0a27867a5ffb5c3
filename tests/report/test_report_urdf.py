"""``ident export-urdf``: identify with --physical, export, and let Pinocchio predict.

Logs are generated from a known motion (a Fourier excitation, exact q, dq, ddq) and the
model's own wrench and torques, written as real CSV files and identified through the CLI.
The exported URDF is then loaded by Pinocchio, whose inverse dynamics (``rnea``; a free-flyer
model for the base wrench) on held-out states must equal the estimate's own prediction,
``regressor @ standard``.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.estimation.estimate import Estimate
from ident.ingest import Log, write_log
from ident.params import min_pseudo_inertia_eigenvalues
from ident.regressors import base_wrench, joint_torque
from ident.robot import bundled_urdfs, load_robot
from ident.robot.parsed import layout_fingerprint
from ident.trajectory import fourier_excitation

runner = CliRunner()
PANDA_URDF = bundled_urdfs()["panda"]
HAND = ("panda_link8", "panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_hand_tcp")
# a 1.5 kg tool, centre of mass 8 cm out along the flange axis (the payload workflow's)
LOAD = np.array([1.5, 0.03, -0.015, 0.12, 0.02, 0.001, 0.025, -0.002, 0.0015, 0.012])


def _invoke(*args: str) -> str:
    result = runner.invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return result.output


def _log(robot, pi, path, seed=2) -> None:
    traj = fourier_excitation(
        robot.n_joints, period=2.0, harmonics=4, duration=2.0, seed=seed,
        position_limits=robot.position_limits, velocity_limits=robot.velocity_limits,
    )  # fmt: skip
    t = np.arange(0.0, 2.0, 1 / 250)
    q, dq, ddq = traj.evaluate(t)
    wrench = base_wrench(robot, q, dq, ddq) @ pi
    tau = joint_torque(robot, q, dq, ddq) @ pi
    write_log(Log(t=t, q=q, dq=dq, ddq=ddq, tau=tau, wrench=wrench,
                  joint_names=robot.joint_names), path)  # fmt: skip


def _held_out(robot, n=25, seed=11):
    rng = np.random.default_rng(seed)
    lower, upper = robot.position_limits.T
    return rng.uniform(lower, upper, (n, robot.n_joints)), *rng.normal(size=(2, n, robot.n_joints))


def _pinocchio_predictions(urdf, q, dq, ddq):
    """Joint torques and the base wrench of the URDF's moving links, by Pinocchio's rnea."""
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    tau = np.array([pin.rnea(model, data, *s) for s in zip(q, dq, ddq, strict=True)])
    ff = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    ff.inertias[1] = pin.Inertia.Zero()  # the root link (the sensor sees it as a constant)
    fdata = ff.createData()
    base, zero = np.array([0, 0, 0, 0, 0, 0, 1.0]), np.zeros(6)
    wrench = np.array([
        -pin.rnea(ff, fdata, np.r_[base, a], np.r_[zero, b], np.r_[zero, c])[:6]
        for a, b, c in zip(q, dq, ddq, strict=True)
    ])  # fmt: skip
    return tau, wrench


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def physical_estimate(tmp_path_factory, panda):
    folder = tmp_path_factory.mktemp("physical")
    pi = panda.nominal.copy()
    pi[0::10] *= 1.1  # not the URDF's values, so that every body is rewritten
    _log(panda, pi, folder / "run.csv")
    _invoke("identify", str(folder / "run.csv"), "--robot", "panda", "--model", "combined",
            "--filter", "accel", "--physical", "--out", str(folder / "est.json"),
            "--quiet")  # fmt: skip
    return folder


@pytest.fixture(scope="module")
def payload_estimate(tmp_path_factory, panda):
    folder = tmp_path_factory.mktemp("payload")
    pi = panda.nominal.copy()
    pi[-10:] += LOAD
    _log(panda, pi, folder / "loaded.csv", seed=5)
    known = dict(zip(panda.param_names[:-10], map(float, panda.nominal[:-10]), strict=True))
    (folder / "known.json").write_text(json.dumps(known))
    _invoke("identify", str(folder / "loaded.csv"), "--robot", "panda", "--filter", "accel",
            "--known", str(folder / "known.json"), "--physical",
            "--out", str(folder / "est.json"), "--quiet")  # fmt: skip
    return folder


def test_round_trip_pinocchio_reproduces_the_estimates_predictions(physical_estimate, panda):
    est_path, out = physical_estimate / "est.json", physical_estimate / "identified.urdf"
    printed = _invoke("export-urdf", str(est_path), "--robot", "panda", "--out", str(out))
    estimate = Estimate.from_json(est_path)
    q, dq, ddq = _held_out(panda)
    tau, wrench = _pinocchio_predictions(out, q, dq, ddq)
    own_tau = joint_torque(panda, q, dq, ddq) @ estimate.standard
    own_wrench = base_wrench(panda, q, dq, ddq) @ estimate.standard
    # measured 4e-16 for both: the file carries every digit
    assert _rel(tau, own_tau) <= 1e-13
    assert _rel(wrench, own_wrench) <= 1e-13
    # ident's own loader reads back the identified base parameters (the directions the data
    # leave free are the URDF's: test_the_unidentifiable_directions_come_from_the_urdf)
    scale = np.abs(estimate.standard).max()
    read = load_robot(out)
    base = estimate.base_matrix
    np.testing.assert_allclose(base @ read.nominal, base @ estimate.standard, atol=1e-13 * scale)
    # and, with --prior none, the solver's standard parameters as they are
    kept = physical_estimate / "solver.urdf"
    _invoke("export-urdf", str(est_path), "--robot", "panda", "--prior", "none",
            "--out", str(kept), "--quiet")  # fmt: skip
    np.testing.assert_allclose(load_robot(kept).nominal, estimate.standard, atol=1e-13 * scale)
    # the exported URDF is the same robot for the estimate (same kinematics: same fingerprint)
    assert layout_fingerprint(read) == layout_fingerprint(panda)
    # the hand and fingers, merged into link 7 by Pinocchio, are stated and emptied
    assert "merged links " + ", ".join(HAND) in printed
    links = {link.get("name"): link for link in ET.parse(out).getroot().iter("link")}
    assert all(links[name].find("inertial") is None for name in HAND)
    assert links["panda_link0"].find("inertial") is not None  # the root link is not identified


def test_the_unidentifiable_directions_come_from_the_urdf(physical_estimate, panda):
    """The solver's values in the null space of the base map are arbitrary (link 2: 3.4 kg
    against the URDF's 0.647); the export takes the URDF's there, keeps the identified base
    parameters, stays physically consistent, and says so, masses next to the URDF's."""
    est_path, out = physical_estimate / "est.json", physical_estimate / "filled.urdf"
    estimate = Estimate.from_json(est_path)
    printed = _invoke("export-urdf", str(est_path), "--robot", "panda", "--out", str(out))
    directions = estimate.standard.size - np.linalg.matrix_rank(estimate.base_matrix)
    assert f"unidentifiable directions: {directions}, filled from the URDF prior" in printed
    assert directions == 22  # 70 standard parameters, 48 base ones
    written = load_robot(out).nominal
    masses, urdf, solver = written[0::10], panda.nominal[0::10], estimate.standard[0::10]
    for i, (m, m_urdf) in enumerate(zip(masses, urdf, strict=True)):
        link = f"panda_link{i + 1} (panda_joint{i + 1}): identified body written; "
        assert f"{link}mass {m:.3f} kg (URDF {m_urdf:.3f} kg)" in printed
    assert solver[1] > 3 * urdf[1]  # the solver's link 2: 3.4 kg
    # measured 0.669 kg: the data (masses 1.1 x the URDF's) fix only combinations
    assert abs(masses[1] - urdf[1]) < 0.15 * urdf[1]
    assert np.abs(masses - 1.1 * urdf).max() < np.abs(solver - 1.1 * urdf).max() / 3
    # the base parameters are those identified, to rounding, and the bodies are consistent
    scale = np.abs(estimate.standard).max()
    base = estimate.base_matrix
    np.testing.assert_allclose(base @ written, base @ estimate.standard, atol=1e-13 * scale)
    assert min_pseudo_inertia_eigenvalues(written).min() >= -1e-12
    # --prior none keeps the solver's and says nothing of directions
    kept = _invoke("export-urdf", str(est_path), "--robot", "panda", "--prior", "none",
                   "--out", str(physical_estimate / "kept.urdf"))  # fmt: skip
    assert "unidentifiable" not in kept and f"mass {solver[1]:.3f} kg (URDF 0.647 kg)" in kept


def test_everything_but_the_inertials_is_kept(physical_estimate):
    out = physical_estimate / "kept.urdf"
    _invoke("export-urdf", str(physical_estimate / "est.json"), "--robot", "panda",
            "--out", str(out), "--quiet")  # fmt: skip

    def tree(e):  # structure, attributes and text, whitespace aside
        return (e.tag, e.attrib, (e.text or "").strip(), [tree(c) for c in e])

    def without_inertials(path):
        root = ET.parse(path).getroot()
        for link in root.iter("link"):
            for inertial in link.findall("inertial"):
                link.remove(inertial)
        return tree(root)

    assert without_inertials(out) == without_inertials(PANDA_URDF)
    assert "export-urdf" in out.read_text()  # the file says what was done to it


def test_payload_estimate_becomes_a_payload_link_on_the_flange(payload_estimate, panda):
    est_path, out = payload_estimate / "est.json", payload_estimate / "with_payload.urdf"
    printed = _invoke("export-urdf", str(est_path), "--robot", "panda", "--out", str(out))
    assert "payload: link 'payload' fixed to 'panda_link7'" in printed
    root = ET.parse(out).getroot()
    original = ET.parse(PANDA_URDF).getroot()
    # the robot's own links are untouched: the payload carries the difference
    for a, b in zip(original.iter("link"), root.iter("link"), strict=False):
        assert ET.tostring(a) == ET.tostring(b)
    joint = next(j for j in root.iter("joint") if j.get("name") == "payload_joint")
    assert joint.get("type") == "fixed" and joint.find("parent").get("link") == "panda_link7"
    payload = next(link for link in root.iter("link") if link.get("name") == "payload")
    mass = float(payload.find("inertial/mass").get("value"))
    com = np.array([float(v) for v in payload.find("inertial/origin").get("xyz").split()])
    # the payload is the identified last body minus the URDF's, in the link's frame
    estimate = Estimate.from_json(est_path)
    difference = estimate.standard[-10:] - panda.nominal[-10:]
    assert mass == pytest.approx(difference[0], rel=1e-14)
    np.testing.assert_allclose(com * mass, difference[1:4], rtol=1e-13)
    # noise-free data: the load itself comes back (measured 2e-5 on the mass: the physical
    # fit's small regularization)
    assert mass == pytest.approx(LOAD[0], rel=2e-4)
    np.testing.assert_allclose(com * mass, LOAD[1:4], atol=2e-4)
    # and Pinocchio's robot + payload predicts what the estimate does, known links exactly
    standard = estimate.standard.copy()
    standard[:-10] = panda.nominal[:-10]  # the known parameters at their known values
    assert np.abs(estimate.standard[:-10] - panda.nominal[:-10]).max() <= 1e-6
    q, dq, ddq = _held_out(panda, seed=12)
    tau, wrench = _pinocchio_predictions(out, q, dq, ddq)
    assert _rel(tau, joint_torque(panda, q, dq, ddq) @ standard) <= 1e-13
    assert _rel(wrench, base_wrench(panda, q, dq, ddq) @ standard) <= 1e-13


def test_payload_on_another_link_of_the_flange_and_no_payload(payload_estimate, panda):
    est_path = payload_estimate / "est.json"
    estimate = Estimate.from_json(est_path)
    standard = np.r_[panda.nominal[:-10], estimate.standard[-10:]]
    q, dq, ddq = _held_out(panda, seed=13)
    own = joint_torque(panda, q, dq, ddq) @ standard
    on_hand = payload_estimate / "on_hand.urdf"
    _invoke("export-urdf", str(est_path), "--robot", "panda", "--out", str(on_hand),
            "--payload-parent", "panda_hand", "--payload-link", "tool", "--quiet")  # fmt: skip
    root = ET.parse(on_hand).getroot()
    joint = next(j for j in root.iter("joint") if j.get("name") == "tool_joint")
    assert joint.find("parent").get("link") == "panda_hand"
    assert _rel(_pinocchio_predictions(on_hand, q, dq, ddq)[0], own) <= 1e-13
    merged = payload_estimate / "merged.urdf"
    printed = _invoke("export-urdf", str(est_path), "--robot", "panda", "--out", str(merged),
                      "--no-payload")  # fmt: skip
    assert "panda_link7 (panda_joint7): identified body written" in printed
    assert _rel(_pinocchio_predictions(merged, q, dq, ddq)[0], own) <= 1e-13


def test_refusals_are_one_error_line(physical_estimate, payload_estimate, tmp_path):
    run = physical_estimate / "run.csv"
    plain = tmp_path / "plain.json"
    _invoke("identify", str(run), "--robot", "panda", "--filter", "accel", "--out", str(plain),
            "--quiet")  # fmt: skip
    est = str(physical_estimate / "est.json")
    out = str(tmp_path / "x.urdf")
    cases = [
        ([str(plain), "--robot", "panda", "--out", out], "--physical"),
        ([est, "--robot", "planar3", "--out", out], "joints"),
        ([est, "--robot", "nosuch", "--out", out], "needs a URDF"),
        ([est, "--robot", str(PANDA_URDF), "--out", str(PANDA_URDF)], "own URDF"),
        ([est, "--robot", "panda", "--out", out, "--payload"], "not a payload estimate"),
        ([str(tmp_path / "none.json"), "--robot", "panda", "--out", out], "no such file"),
        ([str(payload_estimate / "est.json"), "--robot", "panda", "--out", out,
          "--payload-parent", "panda_link3"], "not fixed to the last"),
        ([str(payload_estimate / "est.json"), "--robot", "panda", "--out", out,
          "--payload-link", "panda_hand"], "already has"),
    ]  # fmt: skip
    for args, message in cases:
        result = runner.invoke(app, ["export-urdf", *args])
        assert result.exit_code == 1, (args, result.output)
        assert "error:" in result.output and message in result.output, result.output
        assert not (tmp_path / "x.urdf").exists()
