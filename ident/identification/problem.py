"""The parameterization of one identification: base parameters, known values, extra columns.

Known standard parameters (``m3``) are removed before the base parameters are computed (their
contribution moves to the right-hand side); known *base* parameters (``beta3=...``, the
paper's Eqs. 7-10) are imposed by the estimator.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.baseparams import BaseParameters
from ident.errors import InputError, ParameterError
from ident.identification.basecache import cached_base_parameters
from ident.identification.rowspec import RowSpec
from ident.robot import Robot

Array = NDArray[np.float64]
_BETA = re.compile(r"^beta([1-9][0-9]*)$")
_JOINT_WORDS = {"fv": "viscous friction", "fc": "Coulomb friction",
                "fs": "Stribeck friction", "fo": "torque offset",
                "Ia": "armature (rotor inertia)"}  # fmt: skip


@dataclass(frozen=True)
class Problem:
    """The parameterization of one identification: base parameters, extra columns, names.

    Attributes
    ----------
    robot : Robot
    spec : RowSpec
    base : BaseParameters
        Of ``spec.model`` with the known standard parameters removed.
    n_bias : int
        Sensor-bias columns after the base parameters.
    known_base : dict of int to float
        Known base parameters by 0-based index (imposed by the estimator).
    joint_names : tuple of str
        Joint-side columns after the biases (``fv3``, ``fc3``, ``fo3``, ``Ia3``).
    """

    robot: Robot
    spec: RowSpec
    base: BaseParameters
    n_bias: int
    known_base: dict[int, float]
    joint_names: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """``beta1..betaB``, then ``bias_<axis>``, then the joint-side names."""
        bias = tuple(f"bias_{a}" for a in self.robot.sensor.axes[: self.n_bias])
        beta = tuple(f"beta{j + 1}" for j in range(self.base.n_base))
        return beta + bias + self.joint_names

    @property
    def expressions(self) -> tuple[str, ...]:
        """What each column is: base-parameter expressions, sensor biases, joint side."""
        bias = tuple(f"sensor bias {a}" for a in self.robot.sensor.axes[: self.n_bias])
        return tuple(self.base.names) + bias + tuple(_JOINT_WORDS[n[:2]] + f" of joint {n[2:]}"
                                                     for n in self.joint_names)  # fmt: skip

    @property
    def feature_names(self) -> tuple[str, ...]:
        """Names for the estimators' messages: ``"beta3 (Izz2 + 1*m3)"``.

        A rank error then says which physics is missing.
        """
        return tuple(f"{n} ({e})" for n, e in zip(self.names, self.expressions, strict=True))

    @property
    def n_columns(self) -> int:
        return self.base.n_base + self.n_bias + len(self.joint_names)

    @property
    def reduce(self) -> tuple[Array, Array, Array]:
        """``(columns, known_columns, known_values)`` for :func:`iter_rows`."""
        return (
            np.asarray(self.base.columns, dtype=np.intp),
            np.asarray(self.base.known_columns, dtype=np.intp),
            np.asarray(self.base.known_values, dtype=float),
        )

    def columns(self, rows: Array, target: Array) -> tuple[Array, Array]:
        """Base-parameter (+ bias) columns and the target minus the known contribution."""
        p = self.robot.n_params
        std = rows[..., :p]
        a = self.base.regressor(std)
        y = target - self.base.known_contribution(std)
        if self.n_bias or self.joint_names:
            a = np.concatenate([a, rows[..., p:]], axis=-1)
        return np.ascontiguousarray(a), y

    def true_values(self, params: Array) -> Array:
        """The columns' values for standard parameters ``params`` (10 n,); biases NaN."""
        beta = self.base.values(np.asarray(params, dtype=float))
        extra = self.n_bias + len(self.joint_names)
        return np.concatenate([beta, np.full(extra, np.nan)])


def split_known(
    robot: Robot, known: Mapping[str, float] | None
) -> tuple[dict[str, float], dict[int, float]]:
    """Split user-given known values into standard parameters and base parameters.

    Standard names (``m3``, ``Izz2``) join ``robot.known``; ``betaN`` names (1-based) are base
    parameters, imposed by the estimator (Eqs. 7-10).
    """
    standard = dict(robot.known)
    base: dict[int, float] = {}
    for name, value in (known or {}).items():
        value = float(value)
        if not np.isfinite(value):
            raise InputError(f"known value of {name!r} must be finite, got {value!r}")
        match = _BETA.match(str(name).strip())
        if match:
            base[int(match.group(1)) - 1] = value
        else:
            robot.param_index(str(name).strip())  # raises ParameterError on unknown names
            standard[str(name).strip()] = value
    return standard, base


def make_problem(
    robot: Robot,
    spec: RowSpec,
    known: Mapping[str, float] | None = None,
    gravities: Sequence[ArrayLike] | None = None,
) -> Problem:
    """Base parameters of ``robot`` for ``spec``'s model, with known parameters removed.

    ``gravities``: the gravity vectors (3,) the logs were taken under, m/s² (default the
    robot's own); the base parameters are those the logs together identify.
    """
    standard, base_known = split_known(robot, known)
    bp = cached_base_parameters(robot, spec.model, known=standard, gravities=gravities)
    for j in base_known:
        if j >= bp.n_base:
            raise ParameterError(
                f"known base parameter beta{j + 1} does not exist: the model has {bp.n_base}"
            )
    joint = () if spec.joint_side.empty else spec.joint_side.names(robot)
    return Problem(robot, spec, bp, spec.n_bias(robot), base_known, joint)
