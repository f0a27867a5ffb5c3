"""Closed-loop simulation: plant, controller, online estimator and sensors.

- :func:`simulate` runs any :class:`~ident.robot.Robot` (or :class:`Plant` with friction and
  a torque-constant error) under a controller of :mod:`ident.control`, optionally with the
  online gradient law :class:`OnlineGradientLaw`, as a :class:`SimulationConfig` says
  (duration, rate, integrator, sensors), and returns a :class:`SimulationResult` with a
  ``log`` of what the :class:`SensorModel` saw.
- :func:`paper_vi_a`, :func:`paper_vi_b`, :func:`excitation_run` set up the paper's
  experiments (Section VI) and a Fourier-excitation run; :func:`run_experiment` runs them
  by name.

>>> from ident.simulate import paper_vi_a
>>> result = paper_vi_a()                                  # doctest: +SKIP
>>> bool(result.relative_errors().max() < 0.06)            # doctest: +SKIP
True
"""

from ident.simulate.core import SimulationConfig, SimulationResult, simulate
from ident.simulate.estimator import OnlineGradientLaw, OnlineLeastSquares
from ident.simulate.experiments import (
    excitation_run,
    paper_vi_a,
    paper_vi_b,
    run_experiment,
    tracking_run,
)
from ident.simulate.plant import Plant
from ident.simulate.sensors import SensorModel

__all__ = [
    "OnlineGradientLaw",
    "OnlineLeastSquares",
    "Plant",
    "SensorModel",
    "SimulationConfig",
    "SimulationResult",
    "excitation_run",
    "paper_vi_a",
    "paper_vi_b",
    "run_experiment",
    "simulate",
    "tracking_run",
]
