"""Trajectories: Eq. 22, the paper's maneuver, Fourier excitation within limits."""

from __future__ import annotations

import numpy as np
import pytest

from ident.errors import TrajectoryError
from ident.trajectory import (
    FourierTrajectory,
    PiecewiseQuintic,
    fourier_excitation,
    paper_maneuver,
    quintic,
)


def _finite_difference(traj, t, h=1e-5):
    qp, dqp, _ = traj.evaluate(t + h)
    qm, dqm, _ = traj.evaluate(t - h)
    return (qp - qm) / (2 * h), (dqp - dqm) / (2 * h)


def test_quintic_is_eq22_with_rest_to_rest_boundaries():
    t = np.linspace(0, 3, 301)
    q, dq, ddq = quintic(t, 3.0, [0.0, 1.0], [np.pi / 2, -1.0])
    s = t / 3.0
    expected = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None] * np.array([np.pi / 2, -2.0]) + [0, 1]
    np.testing.assert_allclose(q, expected, atol=1e-14)
    np.testing.assert_allclose(q[[0, -1]], [[0, 1], [np.pi / 2, -1]], atol=1e-14)
    np.testing.assert_allclose(dq[[0, -1]], 0.0, atol=1e-14)
    np.testing.assert_allclose(ddq[[0, -1]], 0.0, atol=1e-12)
    # peak velocity of Eq. 22 is 15/8 * delta / t_f at mid-time
    assert dq[150, 0] == pytest.approx(15 / 8 * (np.pi / 2) / 3.0, rel=1e-12)


def test_paper_maneuver_legs_and_repeats():
    traj = paper_maneuver(3)
    assert traj.duration == 12.0 and traj.legs.shape == (4, 2)
    q, dq, _ = traj.evaluate(np.array([0.0, 3.0, 6.0, 9.0, 12.0, 13.0]))
    np.testing.assert_allclose(q[:, 0], [0, np.pi / 2, 0, np.pi / 2, 0, 0], atol=1e-14)
    np.testing.assert_allclose(dq, 0.0, atol=1e-12)
    assert paper_maneuver(3, repeats=4).duration == 24.0
    # all joints move identically (the reason two beta directions are weakly excited)
    q, _, _ = traj.evaluate(np.linspace(0, 12, 97))
    np.testing.assert_allclose(q - q[:, :1], 0.0)


def test_analytic_derivatives_match_finite_differences():
    t = np.linspace(0.1, 11.9, 57) + 0.0123  # off the way-points, where the jerk jumps
    for traj in (paper_maneuver(3), fourier_excitation(4, seed=3)):
        _, dq, ddq = traj.evaluate(t)
        dq_fd, ddq_fd = _finite_difference(traj, t)
        np.testing.assert_allclose(dq, dq_fd, atol=1e-7)
        np.testing.assert_allclose(ddq, ddq_fd, atol=1e-6)


def test_fourier_starts_at_rest_and_respects_limits():
    limits = np.array([[-2.9, 2.9], [-1.8, 1.8], [-0.5, 2.5], [-3.0, -0.1]])
    vel = np.array([2.1, 2.1, 1.0, 0.5])
    traj = fourier_excitation(
        4,
        period=5.0,
        harmonics=6,
        position_limits=limits,
        velocity_limits=vel,
        seed=7,
        duration=10.0,
    )
    t = np.linspace(0, 10, 20001)
    q, dq, ddq = traj.evaluate(t)
    np.testing.assert_allclose(dq[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(ddq[0], 0.0, atol=1e-12)
    assert np.all(q >= limits[:, 0]) and np.all(q <= limits[:, 1])
    assert np.all(np.abs(dq).max(axis=0) <= vel)
    lo, hi, vmax = traj.bounds()
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
    assert np.all(np.abs(dq) <= vmax + 1e-12)
    # periodic, and different motion per joint
    np.testing.assert_allclose(
        traj.evaluate(np.array([0.0]))[0], traj.evaluate(np.array([5.0]))[0], atol=1e-12
    )
    assert np.corrcoef(q[:, 0], q[:, 1])[0, 1] < 0.99


def test_unlimited_joints_use_amplitude_and_velocity():
    traj = fourier_excitation(3, amplitude=0.7, max_velocity=1.2, margin=0.0, seed=1)
    q, dq, _ = traj.evaluate(np.linspace(0, traj.duration, 5001))
    assert np.all(np.abs(q) <= 0.7 + 1e-12) and np.all(np.abs(dq) <= 1.2 + 1e-12)


@pytest.mark.parametrize(
    "make",
    [
        lambda: quintic([0.0], 0.0, [0.0], [1.0]),
        lambda: PiecewiseQuintic([0.0, 1.0, 1.0], np.zeros((3, 2))),
        lambda: PiecewiseQuintic([0.0, 1.0], np.zeros((3, 2))),
        lambda: paper_maneuver(3, repeats=0),
        lambda: FourierTrajectory(-1.0, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2)),
        lambda: FourierTrajectory(1.0, np.zeros((2, 3)), np.zeros((2, 2)), np.zeros(2)),
        lambda: fourier_excitation(2, harmonics=1),
        lambda: fourier_excitation(2, position_limits=np.zeros((3, 2))),
        lambda: paper_maneuver(2).evaluate(np.array([np.nan])),
    ],
)
def test_bad_specifications_raise_trajectory_error(make):
    with pytest.raises(TrajectoryError):
        make()
