"""The estimation tests' synthetic data (exact ``W pi`` on analytic trajectories) here too."""

from tests.estimation.conftest import synth  # noqa: F401  (the fixture)
