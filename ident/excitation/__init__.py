"""Excitation design: limit-respecting rest-to-rest Fourier trajectories for identification.

- :mod:`~ident.excitation.series`: the rest-to-rest Fourier family and its linear maps.
- :mod:`~ident.excitation.limits`: joint limits from the robot, scaled, as linear constraints.
- :mod:`~ident.excitation.criterion`: the criterion (column-scaled D-optimality, a smooth
  surrogate of the condition number) and its gradient.
- :mod:`~ident.excitation.optimizer`: the optimization problem and its SLSQP run.
- :mod:`~ident.excitation.design`: :func:`design_excitation`: options, random start, result.
- :mod:`~ident.excitation.samples`: a trajectory sampled for a file or a controller.

Numerics only; files are written and read by :mod:`ident.ingest.trajectory_files`.
"""

from ident.excitation.criterion import CriterionValue, ExcitationCriterion
from ident.excitation.design import DesignOptions, ExcitationDesign, design_excitation
from ident.excitation.limits import JointLimits
from ident.excitation.samples import TrajectorySamples, sample_trajectory
from ident.excitation.series import RestToRestFourier

__all__ = [
    "CriterionValue",
    "DesignOptions",
    "ExcitationCriterion",
    "ExcitationDesign",
    "JointLimits",
    "RestToRestFourier",
    "TrajectorySamples",
    "design_excitation",
    "sample_trajectory",
]
