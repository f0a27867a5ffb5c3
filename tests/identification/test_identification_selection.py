"""Model selection by cross-validation over contiguous time blocks (``select="cv"``).

The fast path (one pass per filter with every candidate's columns, block accumulations, fold
fits on column subsets of their Gram matrices) is checked against a brute-force
cross-validation that builds each candidate's own rows with its own joint side and refits
every fold from the rows; and the selection is checked to find the friction model that made
the data.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.errors import InputError
from ident.estimation.estimate import Estimate
from ident.identification import IdentifyConfig, RowSpec, check_log, identify, iter_rows, make_plan
from ident.identification.jointside import JointSide, dahl_shape, identifiable_armature
from ident.identification.selection import (
    FOLDS,
    MARGIN,
    candidates,
    judging_filter,
    select,
    selects,
)
from ident.identification.uncertainty import CORRELATED_RATIO
from ident.identification.words import DEFAULT_FRICTION, STRIBECK_SPEED
from ident.ingest import write_log
from ident.report.summary import summary_text
from ident.robot import load_robot

TORQUE = RowSpec.parse(model="torque")
"""The torque model with every default (the Python API's RowSpec() is the wrench model's)."""


def _friction_log(
    synth, robot, shape: str, width: float, *, noise: float, seed: int = 0, stribeck=None
):
    """A torque log of ``robot`` with viscous, Coulomb (``shape``) and offset friction, and
    armature on the joints where it is identifiable, plus white torque noise (N·m); with
    ``stribeck`` (rad/s) a Stribeck term too."""
    log = synth.make_log(robot, duration=24.0, seed=seed)
    n = robot.n_joints
    rng = np.random.default_rng(seed + 7)
    fv, fc, fo = rng.uniform(0.2, 0.6, (3, n))
    ia = np.zeros(n)
    keep = list(identifiable_armature(robot))
    ia[keep] = rng.uniform(0.05, 0.2, len(keep))
    if shape == "dahl":
        s, _ = dahl_shape(log.q, log.dq, width, None)
    else:
        s = np.tanh(log.dq / width)
    tau = log.tau + fv * log.dq + fc * s + fo + ia * log.ddq
    if stribeck is not None:
        tau = tau + 2 * fc * np.tanh(log.dq / 0.01) * np.exp(-((log.dq / stribeck) ** 2))
    tau = tau + noise * rng.normal(size=tau.shape)
    return log.replace(tau=tau, ddq=None, wrench=None, axes=())


def _brute_force(robot, log, spec, candidate, judge_filter, weighted):
    """Held-out NRMSE per joint of ``candidate`` by refitting every fold from its own rows."""
    own = candidate.spec(spec)
    plan = make_plan(robot, IdentifyConfig(spec=own, select="none"))
    judge = replace(own, filter=judge_filter)

    def rows(s):
        chunks = list(iter_rows(robot, log, s, plan.problem.reduce))
        t = np.concatenate([c.t for c in chunks])
        a = np.concatenate([c.a for c in chunks])
        y = np.concatenate([c.y for c in chunks])
        block = np.clip((FOLDS * (t - log.t[0]) / (log.t[-1] - log.t[0])).astype(int), 0, FOLDS - 1)
        return a, y, block

    a, y, block = rows(own)
    ja, jy, jblock = rows(judge)
    sse = np.zeros(y.shape[1])
    for b in range(FOLDS):
        train = block != b
        at, yt = a[train], y[train]
        x = np.linalg.lstsq(at.reshape(-1, at.shape[2]), yt.reshape(-1), rcond=None)[0]
        if weighted:
            variance = np.mean((at @ x - yt) ** 2, axis=0)
            w = 1.0 / np.sqrt(variance)
            x = np.linalg.lstsq((at * w[None, :, None]).reshape(-1, at.shape[2]),
                                (yt * w).reshape(-1), rcond=None)[0]  # fmt: skip
        held = jblock == b
        sse += np.sum((ja[held] @ x - jy[held]) ** 2, axis=0)
    return np.sqrt(sse / jy.shape[0]) / jy.std(axis=0)


@pytest.mark.parametrize("weighted", [False, True], ids=["ols", "wls"])
def test_the_fast_folds_equal_a_brute_force_cross_validation(synth, weighted):
    robot = load_robot("planar3")
    log = _friction_log(synth, robot, "tanh", 0.02, noise=0.05)
    spec = RowSpec.parse(model="torque")
    plan = make_plan(robot, IdentifyConfig(spec=spec))
    log = check_log(robot, log, spec)
    selection = select([log], [robot], plan.problem, spec, weighted=weighted)
    pool = candidates(spec)
    # 3 corners x (7 Coulomb shapes x (no offset, offset, 2 Stribeck speeds)) x armature
    assert len(selection.scored) == len(pool) == 3 * 28 * 2
    judge = judging_filter(spec, pool)
    assert judge == "butter:4:10"
    picked = {0, 9, 17, 30, 41, 60, len(pool) - 1}  # tanh, Stribeck, no offset, other corners
    for i in sorted(picked):
        expected = _brute_force(robot, log, spec, pool[i], judge, weighted)
        # measured: agreement to 2e-12 relative (the Gram solve against lstsq on the rows)
        np.testing.assert_allclose(
            selection.scored[i].nrmse, expected, rtol=1e-9, err_msg=pool[i].label
        )


@pytest.mark.parametrize(
    ("shape", "width", "stribeck", "expected"),
    [
        ("dahl", 0.005, None, "viscous,coulomb:dahl:0.005,offset"),
        ("tanh", 0.05, None, "viscous,coulomb:tanh:0.05,offset"),
        ("dahl", 0.002, None, DEFAULT_FRICTION),
        ("tanh", 0.01, 0.1, "viscous,coulomb:tanh:0.01,stribeck:0.1,offset"),
    ],
)
def test_cross_validation_finds_the_friction_model_that_made_the_data(
    synth, shape, width, stribeck, expected
):
    robot = load_robot("planar3")
    log = _friction_log(synth, robot, shape, width, noise=0.02, seed=4, stribeck=stribeck)
    est = identify([log], robot, spec=TORQUE)
    record = est.diagnostics["selection"]
    chosen = record["candidates"][record["chosen"]]
    assert chosen["friction"] == expected
    assert chosen["armature"] is True  # the data has armature on the joints that show it
    assert est.options["friction"] == expected and est.options["select"] == "cv"
    # the chosen candidate is the best, or the default within the margin
    best = min(c["mean_percent"] for c in record["candidates"])
    assert chosen["mean_percent"] <= best * (1 + MARGIN)


def test_noise_free_data_of_the_default_model_keeps_the_default(synth):
    robot = load_robot("planar3")
    log = _friction_log(synth, robot, "dahl", 0.002, noise=0.0)
    est = identify([log], robot, method="ols", spec=TORQUE)
    record = est.diagnostics["selection"]
    assert record["chosen"] == 0
    assert record["candidates"][0]["mean_percent"] < 1e-6  # exact model: no held-out error
    truth = identify([log], robot, method="ols", spec=TORQUE, select="none")
    np.testing.assert_array_equal(est.values, truth.values)


def test_options_given_away_from_their_defaults_are_kept(synth):
    spec = RowSpec.parse(model="torque", friction="viscous,coulomb:tanh:0.05,offset",
                         filter="butter:4:8")  # fmt: skip
    pool = candidates(spec)
    assert {c.friction for c in pool} == {"viscous,coulomb:tanh:0.05,offset"}
    assert {c.filter for c in pool} == {"butter:4:8"}
    assert [c.armature for c in pool] == [True, False]
    only = RowSpec.parse(model="torque", friction="viscous", armature=False, filter="first:30")
    assert len(candidates(only)) == 1 and selects("cv", only)  # the pass: the jackknife
    # given at the default's value is given: kept too
    given = RowSpec.parse(model="torque", friction=DEFAULT_FRICTION, armature=True,
                          filter="butter:4:5")  # fmt: skip
    assert len(candidates(given)) == 1
    # a spec built field by field is taken as it is
    assert len(candidates(RowSpec(model="torque", friction=DEFAULT_FRICTION, armature=True))) == 1
    assert not selects("cv", RowSpec.parse(model="wrench"))
    with pytest.raises(Exception, match="select must be one of cv, none"):
        selects("crossval", spec)


def test_select_none_keeps_the_options_and_records_nothing(synth):
    robot = load_robot("planar3")
    log = _friction_log(synth, robot, "tanh", 0.05, noise=0.02, seed=4)
    est = identify([log], robot, spec=TORQUE, select="none")
    assert "selection" not in est.diagnostics
    assert est.options["friction"] == DEFAULT_FRICTION and est.options["select"] == "none"
    chosen = identify([log], robot, spec=TORQUE)
    assert chosen.options["friction"] != DEFAULT_FRICTION
    again = Estimate.from_json(chosen.to_json())
    assert again.diagnostics["selection"] == json.loads(json.dumps(chosen.diagnostics["selection"]))


def test_the_cli_prints_the_cross_validation_table(synth, tmp_path):
    robot = load_robot("planar3")
    log = _friction_log(synth, robot, "tanh", 0.05, noise=0.02, seed=4)
    path = tmp_path / "log.csv"
    write_log(log, path)
    out = tmp_path / "est.json"
    result = CliRunner().invoke(app, ["identify", str(path), "--robot", "planar3", "--model",
                                      "torque", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "model selected by 5-fold cross-validation over contiguous time blocks" in result.output
    assert "* " in result.output and "viscous,coulomb:tanh:0.05,offset +armature" in result.output
    record = json.loads(out.read_text())["diagnostics"]["selection"]
    assert record["candidates"][record["chosen"]]["friction"] == "viscous,coulomb:tanh:0.05,offset"
    result = CliRunner().invoke(app, ["identify", str(path), "--robot", "planar3", "--model",
                                      "torque", "--select", "none", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0 and "cross-validation" not in result.output
    result = CliRunner().invoke(app, ["identify", str(path), "--robot", "planar3", "--model",
                                      "torque", "--select", "cvv", "--out", str(out)])  # fmt: skip
    assert result.exit_code != 0 and "cv" in result.output


def test_the_stribeck_term_is_parsed_named_and_recovered(synth):
    side = JointSide.parse("viscous,coulomb,stribeck:0.08,offset")
    assert side.terms == ("viscous", "coulomb", "stribeck", "offset")
    assert side.stribeck_speed == 0.08 and side.text() == (
        "viscous,coulomb:tanh:0.01,stribeck:0.08,offset"
    )
    assert JointSide.parse("stribeck").stribeck_speed == STRIBECK_SPEED
    robot = load_robot("planar3")
    assert side.names(robot)[:4] == ("fv1", "fc1", "fs1", "fo1")
    for bad in ("stribeck:0", "stribeck:-1", "stribeck:x", "stribeck:1:2", "offset:3"):
        with pytest.raises(InputError, match=r"stribeck|friction terms"):
            JointSide.parse(bad)
    # noise-free data with a Stribeck term: its coefficient comes back exactly
    log = _friction_log(synth, robot, "tanh", 0.01, noise=0.0, stribeck=0.08)
    spec = RowSpec.parse(model="torque", friction="viscous,coulomb,stribeck:0.08,offset",
                         armature=True, filter="butter:4:5")  # fmt: skip
    est = identify([log], robot, method="ols", spec=spec)
    values = dict(zip(est.names, est.values, strict=True))
    rng = np.random.default_rng(7)
    _, fc, _ = rng.uniform(0.2, 0.6, (3, robot.n_joints))  # as _friction_log draws them
    for j in range(robot.n_joints):
        assert values[f"fs{j + 1}"] == pytest.approx(2 * fc[j], rel=1e-6)
        assert values[f"fc{j + 1}"] == pytest.approx(fc[j], rel=1e-6)


def _colored(rng, shape, dt: float, corner_hz: float) -> np.ndarray:
    """White noise low-passed by a first-order filter at ``corner_hz``, unit variance."""
    white = rng.normal(size=shape)
    alpha = 1.0 - np.exp(-2 * np.pi * corner_hz * dt)
    out = np.empty(shape)
    state = np.zeros(shape[1])
    for k in range(shape[0]):
        state = state + alpha * (white[k] - state)
        out[k] = state
    return out / out.std(axis=0)


def _spread_and_std(synth, robot, noise, seeds):
    """Estimates, reported std and textbook std (``select="none"``) of one torque fit over
    logs with fresh noise ``noise(rng, shape)``."""
    spec = RowSpec.parse(model="torque", friction="viscous,offset", armature=False,
                         filter="butter:4:5")  # fmt: skip
    values, stds, books, kinds = [], [], [], set()
    for seed in seeds:
        log = synth.make_log(robot, duration=24.0, seed=0)
        rng = np.random.default_rng(100 + seed)
        log = log.replace(tau=log.tau + noise(rng, log.tau.shape), ddq=None, wrench=None, axes=())
        est = identify([log], robot, method="ols", spec=spec)
        values.append(est.values)
        stds.append(est.std)
        books.append(identify([log], robot, method="ols", spec=spec, select="none").std)
        kinds.add(est.diagnostics["uncertainty"]["method"])
    return np.array(values), np.array(stds), np.array(books), kinds


def test_white_noise_keeps_the_textbook_std_and_correlated_noise_gets_the_jackknife(synth):
    robot = load_robot("planar3")
    spec = RowSpec.parse(model="torque", friction="viscous,offset", armature=False,
                         filter="butter:4:5")  # fmt: skip
    log = synth.make_log(robot, duration=24.0, seed=0)
    rng = np.random.default_rng(5)
    white = log.replace(tau=log.tau + 0.05 * rng.normal(size=log.tau.shape), ddq=None,
                        wrench=None, axes=())  # fmt: skip
    est = identify([white], robot, method="ols", spec=spec)
    found = est.diagnostics["uncertainty"]
    assert found["method"] == "textbook" and not found["residuals_correlated"]
    assert 0.3 < found["variance_ratio_median"] < CORRELATED_RATIO  # measured 0.95
    assert est.diagnostics["selection"]["candidates"][0]["friction"] == "viscous,offset"
    slow = log.replace(tau=log.tau + 0.05 * _colored(rng, log.tau.shape, 1e-3, 0.5), ddq=None,
                       wrench=None, axes=())  # fmt: skip
    est = identify([slow], robot, method="ols", spec=spec)
    found = est.diagnostics["uncertainty"]
    assert found["method"] == "block jackknife"
    assert found["variance_ratio_median"] > CORRELATED_RATIO
    assert "std: block jackknife over 40 time blocks" in summary_text(est)


def test_the_jackknife_std_matches_the_spread_of_estimates_under_correlated_noise(synth):
    """Monte Carlo: the spread of the estimates over fresh correlated noise against the std
    each fit reports; the textbook std of the same fits is far too small."""
    robot = load_robot("planar3")
    values, stds, books, kinds = _spread_and_std(
        synth, robot, lambda rng, shape: 0.05 * _colored(rng, shape, 1e-3, 0.5), range(24)
    )
    assert kinds == {"block jackknife"}
    spread = values.std(axis=0, ddof=1)
    honest = np.median(spread / np.sqrt(np.mean(stds**2, axis=0)))
    textbook = np.median(spread / np.sqrt(np.mean(books**2, axis=0)))
    assert 0.7 < honest < 1.25, honest  # measured 0.94
    assert textbook > 1.5, textbook  # measured 1.83: the textbook std is too small


def test_the_choice_takes_the_simplest_candidate_the_folds_cannot_tell_from_the_best():
    from ident.identification.selection import Candidate, Scored, _choice

    def scored(folds, columns):
        c = Candidate("butter:4:5", None, False)
        return Scored(c, (float(np.mean(folds)),), tuple(folds), columns)

    default = scored([1.0, 1.1, 0.9, 1.0, 1.05], 20)
    simple = scored([0.50, 0.52, 0.47, 0.55, 0.49], 10)
    noisy_best = scored([0.47, 0.54, 0.44, 0.56, 0.48], 12)  # lower mean, within its noise
    assert _choice([default, simple, noisy_best]) == 1
    clearly = scored([0.40, 0.42, 0.37, 0.45, 0.39], 14)  # 0.1 better on every fold
    assert _choice([default, simple, noisy_best, clearly]) == 3
    # nothing beats the default by more than the folds disagree: the default
    close = scored([0.95, 1.12, 0.80, 1.02, 1.10], 5)
    assert _choice([default, close]) == 0
