"""Closed-loop simulation: plant, controller, online estimator and sensors.

>>> from ident.simulate import paper_vi_a
>>> result = paper_vi_a()                                  # doctest: +SKIP
>>> result.relative_errors().max() < 0.06                  # doctest: +SKIP
True
"""

from ident.simulate.core import SimulationResult, simulate
from ident.simulate.estimator import GradientEstimator
from ident.simulate.plant import Plant
from ident.simulate.sensors import SensorModel

__all__ = ["GradientEstimator", "Plant", "SensorModel", "SimulationResult", "simulate"]
