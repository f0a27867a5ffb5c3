"""The exception hierarchy of ``ident``.

Every error that bad input can cause is an :class:`IdentError`; the CLI turns it into a
message and a non-zero exit, the service into a 4xx response. Messages say what was expected
and what arrived.
"""

from __future__ import annotations


class IdentError(Exception):
    """Base class of every error ``ident`` raises on bad input or unusable data."""


class InputError(IdentError, ValueError):
    """An array or argument has the wrong shape, type, or non-finite values."""


class RobotError(IdentError):
    """A robot description is invalid, does not parse, or does not match the data."""


class UnknownJointError(RobotError):
    """A joint name in the data or the arguments is not a joint of the robot."""


class ParameterError(IdentError, KeyError):
    """An inertial parameter name is unknown or a parameter value is invalid."""

    def __str__(self) -> str:  # KeyError quotes its message; show it plainly
        return str(self.args[0]) if self.args else ""


class LogError(IdentError):
    """A log file is malformed, lacks the required streams, or holds invalid samples."""


class NotExcitedError(IdentError):
    """The data do not excite the parameters: the regressor is rank deficient.

    Attributes
    ----------
    rank : int
        Numerical rank of the accumulated regressor.
    n_params : int
        Number of parameters that were to be identified.
    unidentifiable : tuple of str
        Names of the parameters (or parameter directions) that the data do not determine.
    """

    def __init__(
        self, message: str, *, rank: int = -1, n_params: int = -1, unidentifiable=()
    ) -> None:
        super().__init__(message)
        self.rank = rank
        self.n_params = n_params
        self.unidentifiable = tuple(unidentifiable)


class NotFittedError(IdentError, ValueError, AttributeError):
    """An estimator was used before it was fitted.

    A :class:`ValueError` and an :class:`AttributeError` like scikit-learn's: ``hasattr(est,
    "coef_")`` is False before fitting.
    """


class EstimationError(IdentError):
    """An estimation problem is ill-posed or could not be solved."""


class SolverError(EstimationError):
    """A convex solver failed or returned a non-optimal status."""


class ClusterError(IdentError):
    """A cluster could not run the tasks of an identification (workers lost, scheduler gone)."""


class SimulationError(IdentError):
    """A simulation was configured wrongly or diverged."""


class TrajectoryError(InputError):
    """A trajectory specification is invalid (shape, limits, duration)."""


class FeedforwardError(IdentError):
    """A feedforward table cannot be computed from the given estimate."""


class KernelBuildError(IdentError):
    """The compiled kernels could not be built ahead of time (no C compiler, cache off, ...)."""


class PoorExcitationWarning(UserWarning):
    """The data excite some parameter directions only weakly (identifiable but poorly)."""


class DataWarning(UserWarning):
    """A log or an estimate looks wrong (units, limits, a poorly determined parameter); see
    :mod:`ident.identification.sanity`."""
