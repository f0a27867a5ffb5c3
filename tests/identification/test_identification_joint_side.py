"""Friction and armature in the torque and combined models, without accelerations."""

from __future__ import annotations

import numpy as np
import pytest

from ident.errors import InputError
from ident.identification import RowSpec, identify
from ident.identification.jointside import JointSide, dahl_shape, identifiable_armature
from ident.robot import load_robot


def _joint_torques(robot, log, fv, fc, fo, ia, shape):
    return log.tau + fv * log.dq + fc * shape + fo + ia * log.ddq


@pytest.mark.parametrize("robot_name", ["planar3", "panda"])
@pytest.mark.parametrize(
    ("model", "friction"),
    [("torque", "viscous,coulomb,offset"), ("combined", "viscous,coulomb:dahl:0.002,offset")],
)
def test_noise_free_friction_and_armature_are_recovered(synth, robot_name, model, friction):
    robot = load_robot(robot_name)
    n = robot.n_joints
    log = synth.make_log(robot, duration=20.0)
    rng = np.random.default_rng(3)
    fv, fc, fo = rng.uniform(0.1, 0.6, (3, n))
    keep = identifiable_armature(robot)
    ia = np.zeros(n)
    ia[list(keep)] = rng.uniform(0.05, 0.2, len(keep))
    side = JointSide.parse(friction, armature=True)
    if side.coulomb_shape == "dahl":
        shape, _ = dahl_shape(log.q, log.dq, side.width, None)
    else:
        shape = np.tanh(log.dq / side.width)
    log = log.replace(tau=_joint_torques(robot, log, fv, fc, fo, ia, shape), ddq=None)
    spec = RowSpec(model=model, friction=friction, armature=True)
    est = identify([log], robot, method="ols", spec=spec, true_params=robot.nominal)
    names = list(est.names)
    truth = {f"{p}{j + 1}": v for p, vals in (("fv", fv), ("fc", fc), ("fo", fo), ("Ia", ia))
             for j, v in enumerate(vals)}  # fmt: skip
    joint = [name for name in names if name[:2] in ("fv", "fc", "fo", "Ia")]
    assert len(joint) == 3 * n + len(keep)
    for name in joint:
        value = est.values[names.index(name)]
        assert abs(value - truth[name]) <= 1e-6 * max(abs(truth[name]), 0.1), (name, value)
    nb = est.values.size - len(joint)
    true = est.true_values[:nb]
    err = np.abs(est.values[:nb] - true) / np.maximum(np.abs(true), 1e-2 * np.abs(true).max())
    assert err.max() <= 1e-6


def test_planar_armature_of_the_first_joint_folds_into_izz():
    assert 0 not in identifiable_armature(load_robot("planar3"))
    assert JointSide.parse("viscous", armature=True).names(load_robot("planar3"))[:3] == (
        "fv1",
        "fv2",
        "Ia2",
    )


def test_dahl_shape_chunked_equals_one_shot_and_builds_up_over_xc():
    t = np.linspace(0, 4, 4001)
    q = np.c_[0.1 * np.sin(2 * np.pi * t), 0.05 * np.cos(3 * t)]
    dq = np.gradient(q, t, axis=0)
    whole, _ = dahl_shape(q, dq, 0.002, None)
    state, parts = None, []
    for sl in (slice(0, 3), slice(3, 1500), slice(1500, None)):
        s, state = dahl_shape(q[sl], dq[sl], 0.002, state)
        parts.append(s)
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    assert np.all(np.abs(whole) <= 1.0)
    # up 10 mrad then down: after the reversal s = -1 + 2 exp(-d / xc), d the travel since
    up = np.linspace(0.0, 0.01, 101)
    path = np.r_[up, up[::-1][1:]][:, None]
    rate = np.r_[np.ones(101), -np.ones(100)][:, None]
    s, _ = dahl_shape(path, rate, 0.002, None)
    np.testing.assert_array_equal(s[:101, 0], 1.0)
    travel = 0.01 - path[101:, 0]
    np.testing.assert_allclose(s[101:, 0], -1 + 2 * np.exp(-travel / 0.002), rtol=0, atol=1e-14)


@pytest.mark.parametrize(
    ("words", "match"),
    [
        ({"friction": "sticky", "model": "torque"}, "friction terms"),
        ({"friction": "coulomb:dahl:-1", "model": "torque"}, "positive"),
        ({"friction": "coulomb:box", "model": "torque"}, "shape"),
        ({"friction": "viscous"}, "base wrench does not see"),
        ({"armature": True}, "base wrench does not see"),
    ],
)
def test_bad_friction_words_are_input_errors(words, match):
    with pytest.raises(InputError, match=match):
        RowSpec.parse(**words)


def test_cli_identify_combined_with_friction_and_armature_without_accelerations(synth, tmp_path):
    """``ident identify --model combined --friction ... --armature`` on a log with no ddq."""
    import json

    from typer.testing import CliRunner

    from ident.cli import app
    from ident.ingest.csv import write_csv

    robot = load_robot("planar3")
    log = synth.make_log(robot, duration=10.0)
    fv = np.array([0.3, 0.2, 0.1])
    log = log.replace(tau=log.tau + fv * log.dq, ddq=None)
    write_csv(log, tmp_path / "log.csv")
    out = tmp_path / "est.json"
    result = CliRunner().invoke(app, [
        "identify", str(tmp_path / "log.csv"), "--robot", "planar3", "--model", "combined",
        "--friction", "viscous", "--armature", "--method", "ols", "--out", str(out), "--quiet",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    est = json.loads(out.read_text())
    names = est["names"]
    assert est["options"]["friction"] == "viscous" and est["options"]["armature"] is True
    values = dict(zip(names, est["values"], strict=True))
    np.testing.assert_allclose([values["fv1"], values["fv2"], values["fv3"]], fv, rtol=1e-6)
    assert abs(values["Ia2"]) < 1e-6 and "Ia1" not in values
    bad = CliRunner().invoke(app, [
        "identify", str(tmp_path / "log.csv"), "--robot", "planar3", "--friction", "viscous",
        "--out", str(out),
    ])  # fmt: skip
    assert bad.exit_code == 1 and "base wrench does not" in bad.output
