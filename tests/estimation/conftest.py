"""Synthetic data for the estimation tests: exact ``W pi`` on analytic excitation trajectories.

The trajectory is a finite Fourier series per joint (positions, velocities and accelerations
exact, starting at rest is not required); the wrench is the lead's independent inverse
dynamics (:func:`ident.dynamics.base_wrench_value`) mapped onto the sensor's axes, not the
regressor under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from ident.dynamics import base_wrench_value, inverse_dynamics
from ident.ingest.log import Log
from ident.regressors import sensor_wrench


def excitation(n, t, *, seed=0, harmonics=4, f0=0.2, amp=0.8):
    """Fourier-series joint motion ``(q, dq, ddq)``, each (N, n)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(harmonics, n)) * amp / harmonics
    b = rng.normal(size=(harmonics, n)) * amp / harmonics
    w = (2 * np.pi * f0 * np.arange(1, harmonics + 1))[:, None]
    tt = np.asarray(t)[:, None, None]
    q = (a / w * np.sin(w * tt) - b / w * np.cos(w * tt)).sum(1)
    dq = (a * np.cos(w * tt) + b * np.sin(w * tt)).sum(1)
    ddq = (-a * w * np.sin(w * tt) + b * w * np.cos(w * tt)).sum(1)
    return q, dq, ddq


def make_log(
    robot,
    pi=None,
    *,
    duration=20.0,
    dt=1e-3,
    seed=0,
    wrench_noise=None,
    encoder=0.0,
    tau_extra=None,
    **kw,
):
    """A noise-free (or noisy) log of ``robot`` with parameters ``pi`` (default nominal).

    ``wrench_noise`` (k,) adds white noise; ``encoder`` quantizes q (rad); ``tau_extra(dq)``
    is added to the logged joint torques (friction, torque-constant errors).
    """
    pi = robot.nominal if pi is None else pi
    t = np.arange(0.0, duration, dt)
    q, dq, ddq = excitation(robot.n_joints, t, seed=seed, **kw)
    wrench = sensor_wrench(robot, base_wrench_value(robot, pi, q, dq, ddq))
    tau = inverse_dynamics(robot, pi, q, dq, ddq)
    if tau_extra is not None:
        tau = tau + tau_extra(dq, tau)
    rng = np.random.default_rng(seed + 1000)
    if wrench_noise is not None:
        wrench = wrench + rng.normal(size=wrench.shape) * np.asarray(wrench_noise)
    if encoder > 0:
        q = np.round(q / encoder) * encoder
    return Log(
        t=t, q=q, dq=dq, ddq=ddq, tau=tau, wrench=wrench,
        joint_names=robot.joint_names, axes=robot.sensor.axes,
    )  # fmt: skip


@pytest.fixture
def synth():
    """The data helpers as a namespace: ``synth.make_log(robot, ...)``."""

    class _Synth:
        pass

    s = _Synth()
    s.make_log = make_log
    s.excitation = excitation
    return s
