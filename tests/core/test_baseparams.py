"""Base parameters: the paper's grouping, PUMA 560 counts, and the alpha = T beta relation."""

from __future__ import annotations

import numpy as np
import pytest

from ident.baseparams import base_parameters, deduce, stacked_regressor
from ident.errors import InputError, ParameterError
from ident.robot import planar3
from tests.conftest import bundled_robot, random_states

PAPER_BETA = [0.333, 0.5, 1.333, 1.5, 2.333, 2.5]


def test_planar3_wrench_model_is_the_papers_eq21():
    robot = planar3()
    bp = base_parameters(robot, "wrench")
    assert bp.names == (
        "Izz3",
        "mx3",
        "Izz2 + 1*m3",
        "mx2 + 1*m3",
        "Izz1 + 1*m2 + 1*m3",
        "mx1 + 1*m2 + 1*m3",
    )
    np.testing.assert_allclose(bp.values(robot.nominal), PAPER_BETA, rtol=1e-12)
    assert bp.axes == ("fx", "fy", "tz")


def test_planar3_torque_model_is_eq20_and_alpha_is_T_beta():
    robot = planar3()
    alpha = base_parameters(robot, "torque")
    beta = base_parameters(robot, "wrench")
    np.testing.assert_allclose(alpha.values(robot.nominal), PAPER_BETA[:5], rtol=1e-12)
    t, residual = deduce(alpha, beta)
    np.testing.assert_allclose(t, np.hstack([np.eye(5), np.zeros((5, 1))]), atol=1e-12)
    assert residual < 1e-12
    # the other way round is impossible: beta6 is not seen by the joint torques
    _, back = deduce(beta, alpha)
    assert back > 0.1


def test_base_regressor_reproduces_the_full_model(any_robot):
    """X pi = X_base beta + known part, on fresh random states (not those used to build it)."""
    for model in ("wrench", "torque", "combined"):
        bp = base_parameters(any_robot, model)
        q, dq, ddq = random_states(any_robot, 50, seed=99)
        x = stacked_regressor(any_robot, model, q, dq, ddq)
        pi = any_robot.nominal
        full = x @ pi
        reduced = bp.regressor(x) @ bp.values(pi) + bp.known_contribution(x)
        np.testing.assert_allclose(reduced, full, rtol=1e-12, atol=1e-12 * np.abs(full).max())
        assert np.linalg.matrix_rank(bp.regressor(x)) == bp.n_base


def test_puma560_counts_and_torque_space_inside_wrench_space():
    robot = bundled_robot("puma560")
    alpha = base_parameters(robot, "torque")
    beta = base_parameters(robot, "wrench")
    assert alpha.n_base == 36
    assert beta.n_base == 41
    _, residual = deduce(alpha, beta)
    assert residual < 1e-12  # measured 6.8e-16


def test_known_parameters_move_out():
    robot = planar3()
    bp = base_parameters(robot, "wrench", known={"my1": 0, "my2": 0, "my3": 0, "mx3": 0.5})
    assert bp.n_base == 5
    assert "mx3" not in " ".join(bp.names).split()
    q, dq, ddq = random_states(robot, 30, seed=5)
    x = stacked_regressor(robot, "wrench", q, dq, ddq)
    pi = robot.nominal
    np.testing.assert_allclose(
        bp.regressor(x) @ bp.values(pi) + bp.known_contribution(x), x @ pi, atol=1e-10
    )


def test_without_symmetry_the_first_moments_my_become_identifiable():
    bp = base_parameters(planar3(), "wrench", known={})
    assert bp.n_base == 9
    assert any(name.startswith("my") for name in bp.names)


def test_errors():
    with pytest.raises(InputError, match="model must be one of"):
        base_parameters(planar3(), "energy")
    with pytest.raises(InputError, match="unknown wrench axes"):
        base_parameters(planar3(), axes=["fq"])
    with pytest.raises(ParameterError, match="unknown parameter name"):
        base_parameters(planar3(), known={"mass1": 1.0})
