"""The paper's Section VI reproduced, against an independent reference simulation.

``tests/data/reference/paper_reference.json`` comes from a separate implementation of the same
setup (RK4 at 0.1 ms, checked against DOP853 at rtol 1e-11 to ~0.01 %). Two accurate
integrations of the same ODE may differ only by integration error, so the tolerances below
are integration tolerances, not fits:

- VI-B is benign (every rate below ~3500 1/s, no unstable phase): the reference agrees to
  1.5e-8 relative, the bound is 2e-7.
- VI-A has a locally *unstable* phase near t = 1.2-1.25 s (a positive eigenvalue of the loop's
  Jacobian of up to ~700 1/s: theta -> tau -> ddq feeds back into the regressor), which
  amplifies any integration error by e^5 or more; our own RK4 and DOP853 agree to ~3e-5 there
  and the reference to ~2e-5, so the bars are 3e-4 and 2e-4 (the issue's step-independence
  tolerance of 0.1 % is met with room).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident.simulate.experiments import (
    convergence_time,
    excitation_run,
    leg_rms,
    paper_vi_a,
    paper_vi_b,
    weak_directions,
)
from tests.conftest import DATA


@pytest.fixture(scope="module")
def reference():
    return json.loads((DATA / "reference" / "paper_reference.json").read_text())


@pytest.fixture(scope="module")
def vi_a():
    return paper_vi_a()


@pytest.fixture(scope="module")
def vi_b():
    return paper_vi_b()


def test_true_parameters_are_eq21(vi_a, reference):
    np.testing.assert_allclose(vi_a.true_values, reference["true_beta"], atol=1e-12)


def test_vi_a_matches_the_reference_and_the_issue_bounds(vi_a, reference):
    ref = reference["VI_A_pdplus_online"]
    for t in (3, 6, 12):
        np.testing.assert_allclose(vi_a.at(t), ref["estimates"][f"t={t}"], rtol=2e-4)
    rel = vi_a.relative_errors()
    assert np.all(rel < 0.06), rel  # every beta within 6 % at 12 s
    assert np.all(rel[[1, 3, 5]] < 0.02), rel  # first moments within 2 %
    legs = leg_rms(vi_a, vi_a.tracking_error)
    assert legs.shape == (4, 3)
    # the bound holds for the joint-combined RMS (5 %); joint 2 alone, which the identical
    # motion of all joints barely loads, ends at 21 % of its small first-leg error (the
    # reference: 0.0072 / 0.035 = 21 % as well)
    assert np.linalg.norm(legs[-1]) <= 0.2 * np.linalg.norm(legs[0]), legs
    assert legs[-1, 0] <= 0.2 * legs[0, 0] and legs[-1, 2] <= 0.2 * legs[0, 2]
    np.testing.assert_allclose(legs[0], ref["tracking_rms_rad"]["leg1_0-3s"], rtol=0.02)
    np.testing.assert_allclose(legs[-1], ref["tracking_rms_rad"]["leg4_9-12s"], rtol=0.05)


def test_vi_a_reports_two_weakly_excited_directions(vi_a):
    vals, dirs = weak_directions(vi_a)
    # two eigenvalues of int W^T W dt are far below the rest
    assert vals[1] < 0.05 * vals[2] or vals[0] < 0.01 * vals[3]
    assert vals[0] < 1e-2 * vals[-1] and vals[1] < 1e-2 * vals[-1]
    # and they live (mostly) in I3, I2 + m3 l2^2, I1 + (m2+m3) l1^2 (beta 1, 3, 5)
    for d in dirs:
        assert np.linalg.norm(d[[0, 2, 4]]) > 0.9 * np.linalg.norm(d)
        assert np.isclose(np.linalg.norm(d), 1.0)


def test_vi_b_converges_and_matches_the_reference(vi_b, reference):
    ref = reference["VI_B_composite"]
    for t in (3, 6, 12):
        np.testing.assert_allclose(vi_b.at(t)[:5], ref["estimates"][f"t={t}"], rtol=2e-7)
    assert np.all(vi_b.estimates[:, 5] == vi_b.estimates[0, 5])  # known beta6 never adapted
    assert vi_b.estimates[0, 5] == pytest.approx(reference["true_beta"][5], abs=1e-12)
    assert np.all(vi_b.relative_errors() < 1e-3)  # every alpha within 0.1 % at 12 s
    pred = leg_rms(vi_b, vi_b.prediction_error)
    assert np.all(pred[-1] <= 0.01 * pred[0]), pred
    np.testing.assert_allclose(pred[0], ref["wrench_prediction_rms"]["leg1"], rtol=0.02)
    np.testing.assert_allclose(pred[-1], ref["wrench_prediction_rms"]["leg4"], rtol=0.05)
    legs = leg_rms(vi_b, vi_b.tracking_error)
    np.testing.assert_allclose(legs[0], ref["tracking_rms_rad"]["leg1_0-3s"], rtol=0.02)


def test_eq19_as_printed_diverges_within_the_first_second():
    res = paper_vi_b(sign="printed", on_divergence="stop", duration=2.0)
    assert res.diverged_at is not None and res.diverged_at < 1.0, res.diverged_at
    # the reference saw it leave by 0.18 s
    assert 0.1 < res.diverged_at < 0.3


def test_composite_with_r_zero_is_slotine_li_in_closed_loop():
    from ident.baseparams import base_parameters
    from ident.control import CompositeAdaptive, Parameterization, SlotineLi
    from ident.robot import planar3
    from ident.simulate import simulate
    from ident.trajectory import paper_maneuver

    robot = planar3()
    param = Parameterization.from_base(base_parameters(robot), known=[5])
    p = [5.0, 5.0, 20.0, 5.0, 20.0]
    traj = paper_maneuver(3, repeats=1)
    a = simulate(robot, CompositeAdaptive(kd=10, lam=5, p=p, r=0.0), traj, param)
    b = simulate(robot, SlotineLi(kd=10, lam=5, p=p), traj, param)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.tau, b.tau)
    c = simulate(robot, CompositeAdaptive(kd=10, lam=5, p=p, r=1.0), traj, param)
    assert np.abs(c.estimates - a.estimates).max() > 0.1  # R really matters


@pytest.mark.slow
def test_vi_a_does_not_depend_on_the_step(vi_a):
    ref_a = paper_vi_a(method="dop853", rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(vi_a.at(12), ref_a.at(12), rtol=3e-4)  # measured 2.8e-5
    half = paper_vi_a(safety=0.25)
    np.testing.assert_allclose(half.at(12), ref_a.at(12), rtol=3e-4)  # measured 1.1e-5
    # a fixed 1 ms RK4 step (no sub-steps) does not: several % off in the weak directions
    fixed = paper_vi_a(safety=1e12)
    assert fixed.substeps == 12000
    assert np.abs(fixed.at(12) / ref_a.at(12) - 1).max() > 0.02


@pytest.mark.slow
def test_vi_b_does_not_depend_on_the_step(vi_b):
    ref_b = paper_vi_b(method="dop853", rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(vi_b.at(12), ref_b.at(12), rtol=1e-10)  # measured 9.3e-12


def test_the_stiffness_bound_tracks_the_fast_estimator(vi_a):
    # the estimator's rate reaches about 4000 1/s early in VI-A, and sub-steps follow it
    assert vi_a.rate.max() > 4000
    assert vi_a.substeps > 12000


@pytest.mark.slow
def test_fourier_excitation_converges_all_six():
    res = excitation_run()
    rel = res.relative_errors()
    assert np.all(rel < 0.01), rel
    times = convergence_time(res, 0.01)
    assert np.all(np.isfinite(times)) and np.all(times < 12.0), times
    vals, _ = weak_directions(res)
    a, _ = weak_directions(paper_vi_a())
    assert vals[0] > 10 * a[0]  # the weakest direction is excited an order of magnitude more


@pytest.mark.parametrize("actuator", [False, True], ids=["ideal", "actuator"])
def test_torque_constant_error_and_friction_bias_the_torque_not_the_wrench_estimates(actuator):
    """The paper's motivation (Section I): joint torques inferred from the motor command miss
    friction and torque-constant errors; the base wrench sees the true rigid-body motion."""
    from ident.baseparams import base_parameters
    from ident.control import CompositeAdaptive, Parameterization, PDPlus
    from ident.robot import planar3
    from ident.simulate import OnlineGradientLaw, Plant, simulate
    from ident.simulate.experiments import VI_A_GAINS, optimized_excitation

    robot = planar3()
    traj, _ = optimized_excitation(robot, gain=VI_A_GAINS["gamma_inv"])
    wrench_p = Parameterization.from_base(base_parameters(robot))
    torque_p = Parameterization.from_base(base_parameters(robot, "torque"))
    p = [5.0, 5.0, 20.0, 5.0, 20.0]
    if actuator:
        plant = Plant(robot, torque_constant=0.9, viscous=0.3, coulomb=0.1)
    else:
        plant = Plant(robot)
    online = simulate(
        plant,
        PDPlus(kp=10.0, kd=5.0),
        traj,
        wrench_p,
        estimator=OnlineGradientLaw(gain=VI_A_GAINS["gamma_inv"]),
    )
    torque = simulate(
        plant, CompositeAdaptive(kd=10, lam=5, p=p, r=1.0, prediction="torque"), traj, torque_p
    )
    wrench_error, torque_error = online.relative_errors().max(), torque.relative_errors().max()
    assert wrench_error < 0.01  # measured 0.0043 (ideal); the base-wrench estimator does not notice
    if actuator:
        assert torque_error > 0.3  # the joint-torque composite law is far off
    else:
        assert torque_error < 4e-5  # measured 3.8e-6
