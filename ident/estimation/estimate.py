"""The result of an identification: :class:`Estimate`, and its JSON form.

An estimate holds what a user needs to trust and to use the numbers: the robot and model they
belong to, every estimated quantity by name (``beta1``) and by expression (``Izz2 + 1*m3``),
values, standard deviations and covariance, the diagnostics of the fit (rank, condition number,
residual RMS per axis, solver status), the method and options that produced it, a summary of
the data, and the standard parameters per link when the fit produced them (``--physical``).

``Estimate.from_json(e.to_json())`` gives back an equal estimate (arrays to float64 exactly:
JSON numbers are written with 17 significant digits).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.estimation.document import check_document
from ident.params import LINK_PARAM_NAMES, PARAMS_PER_LINK

FORMAT = "ident.estimate/1"
Array = NDArray[np.float64]


def _ro(value: ArrayLike | None, shape: tuple[int, ...] | None = None) -> Array | None:
    if value is None:
        return None
    arr = np.array(value, dtype=float)
    if shape is not None and arr.shape != shape:
        raise InputError(f"expected shape {shape!r}, got {arr.shape!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Estimate:
    """Identified parameters with their uncertainty and provenance.

    Parameters
    ----------
    robot : str
        How the robot was specified (``"planar3"``, a bundled URDF stem or a path).
    robot_name : str
    joint_names : tuple of str
    axes : tuple of str
        Measured wrench axes used (empty for the torque model).
    model : {"wrench", "torque", "combined"}
    names : tuple of str
        Short names of the estimated quantities: ``beta1..beta_b`` then ``bias_<axis>``.
    expressions : tuple of str
        Each quantity as an expression of standard parameters (``Izz2 + 1*m3``) or
        ``"sensor bias <axis>"``.
    values : ndarray, shape (q,)
    std : ndarray, shape (q,)
        Standard deviations (NaN when not available, e.g. the gradient law).
    covariance : ndarray, shape (q, q) or None
    method : str
        ``ols``, ``wls``, ``constrained``, ``gradient``, ``rls`` or ``kalman``.
    options : dict
        Everything else that shaped the result (filter, known parameters, physical, prior).
    diagnostics : dict
    data : dict
        Summary of the data: logs, samples, duration, sample spacing.
    known : dict of str to float
        Known standard parameters (moved to the right-hand side).
    columns : tuple of str
        The standard parameter kept for each base parameter.
    base_matrix : ndarray, shape (b, 10 n)
        ``beta = base_matrix @ pi``.
    standard : ndarray, shape (10 n,) or None
        Standard parameters, when the fit produced them (physically consistent fits).
    true_values : ndarray, shape (q,) or None
        Reference values when known (simulated data), for reports.
    path : dict or None
        Recursive estimates over time: ``{"t": [...], "values": [[...], ...]}``.
    warnings : tuple of dict
        What the sanity checks found (:mod:`ident.identification.sanity`), each
        ``{"code": ..., "message": ...}`` (empty in estimates written before them). Given as
        such dicts or ``(code, message)`` pairs.
    provenance : dict
        What using the estimate needs to know of how it was made (empty in estimates written
        before it existed): ``robot`` (``spec``, ``name``, ``fingerprint``: the kinematics
        and parameter layout, :func:`ident.robot.parsed.layout_fingerprint`), ``sensor``
        (``xyz``, ``rpy``, ``rotation``, ``sign``, ``axes``), ``gravity``, ``rows`` (the
        :meth:`~ident.identification.rowspec.RowSpec.parse` words: form, filter, model, bias,
        trim, friction, armature, resample, max_gap, static_threshold, and the ``trim_s``
        used), and, from the command line or the service, ``mapping`` (columns, topics, time
        source) and ``mount`` (the sensor and gravity words as given). Read and applied by
        :mod:`ident.identification.provenance`.
    """

    robot: str
    robot_name: str
    joint_names: tuple[str, ...]
    axes: tuple[str, ...]
    model: str
    names: tuple[str, ...]
    expressions: tuple[str, ...]
    values: Array
    std: Array
    covariance: Array | None
    method: str
    options: dict[str, Any] = field(default_factory=dict)
    diagnostics: dict[str, Any] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)
    known: dict[str, float] = field(default_factory=dict)
    columns: tuple[str, ...] = ()
    base_matrix: Array | None = None
    standard: Array | None = None
    true_values: Array | None = None
    path: dict[str, Any] | None = None
    warnings: tuple[dict[str, str], ...] = ()
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        q = len(self.names)
        if len(self.expressions) != q:
            raise InputError(f"{q} names but {len(self.expressions)} expressions")
        for attr in ("joint_names", "axes", "names", "expressions", "columns"):
            object.__setattr__(self, attr, tuple(str(v) for v in getattr(self, attr)))
        object.__setattr__(self, "values", _ro(self.values, (q,)))
        object.__setattr__(self, "std", _ro(self.std, (q,)))
        object.__setattr__(self, "covariance", _ro(self.covariance, (q, q)))
        object.__setattr__(self, "true_values", _ro(self.true_values, (q,)))
        object.__setattr__(self, "base_matrix", _ro(self.base_matrix))
        if self.standard is not None:
            std_params = _ro(self.standard)
            if std_params.ndim != 1 or std_params.size % PARAMS_PER_LINK:
                raise InputError(f"standard must have shape (10 n,), got {std_params.shape!r}")
            object.__setattr__(self, "standard", std_params)
        object.__setattr__(self, "known", {str(k): float(v) for k, v in self.known.items()})
        object.__setattr__(self, "warnings", _warnings(self.warnings))
        object.__setattr__(self, "provenance", dict(self.provenance or {}))

    # -- views -----------------------------------------------------------------------------------
    @property
    def n_base(self) -> int:
        """Number of base parameters b (the rest are sensor biases)."""
        return sum(1 for n in self.names if n.startswith("beta"))

    @property
    def base_values(self) -> Array:
        """The base-parameter estimates, shape (b,)."""
        return self.values[: self.n_base]

    @property
    def bias(self) -> dict[str, float]:
        """Identified sensor biases by axis (empty when not estimated)."""
        return {
            n.removeprefix("bias_"): float(v)
            for n, v in zip(self.names, self.values, strict=True)
            if n.startswith("bias_")
        }

    @property
    def relative_std(self) -> Array:
        """``100 * std / |value|`` in % (0 where std is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.std == 0, 0.0, 100.0 * self.std / np.abs(self.values))

    def standard_by_link(self) -> dict[str, dict[str, float]] | None:
        """Standard parameters per link: ``{"link1": {"m": ..., "mx": ..., ...}}``."""
        if self.standard is None:
            return None
        links = self.standard.reshape(-1, PARAMS_PER_LINK)
        return {
            f"link{i + 1}": dict(zip(LINK_PARAM_NAMES, map(float, row), strict=True))
            for i, row in enumerate(links)
        }

    def table(self) -> list[dict[str, Any]]:
        """One row per estimated quantity: name, expression, value, std, relative std (%)."""
        rel = self.relative_std
        rows = []
        for i, name in enumerate(self.names):
            row = {
                "name": name,
                "expression": self.expressions[i],
                "value": float(self.values[i]),
                "std": float(self.std[i]),
                "relative_std_percent": float(rel[i]),
            }
            if self.true_values is not None:
                row["true"] = float(self.true_values[i])
            rows.append(row)
        return rows

    def to_frame(self) -> Any:
        """:meth:`table` as a :class:`pandas.DataFrame`, indexed by name."""
        import pandas as pd  # only for this view: pandas is slow to import

        frame = pd.DataFrame(self.table())
        return frame.set_index("name") if len(frame) else frame

    # -- JSON --------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (NaN and inf become null / strings)."""
        out: dict[str, Any] = {"format": FORMAT}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = _plain(value)
        out["standard_by_link"] = _plain(self.standard_by_link())
        return out

    def to_json(self, path: str | os.PathLike | None = None, *, indent: int | None = 1) -> str:
        """The estimate as JSON text; written to ``path`` too when given."""
        text = json.dumps(self.to_dict(), indent=indent, allow_nan=False)
        if path is not None:
            Path(path).write_text(text + "\n")
        return text

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Estimate:
        """The inverse of :meth:`to_dict`; every field checked first
        (:func:`~ident.estimation.document.check_document`: an :class:`InputError` names the
        first one of the wrong type or shape)."""
        if not isinstance(data, Mapping):
            raise InputError(f"not an ident estimate: a JSON object, got {type(data).__name__}")
        if data.get("format") != FORMAT:
            raise InputError(
                f"not an ident estimate: expected format {FORMAT!r}, got {data.get('format')!r}"
            )
        check_document(data)
        kwargs = {}
        for f in fields(cls):
            if f.name in data:
                kwargs[f.name] = _unplain(data[f.name])
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise InputError(f"estimate JSON is incomplete: {exc}") from None

    @classmethod
    def from_json(cls, text_or_path: str | os.PathLike) -> Estimate:
        """Read an estimate from JSON text or a file path."""
        text = str(text_or_path)
        if not text.lstrip().startswith("{"):
            path = Path(text_or_path)
            if not path.is_file():
                raise InputError(f"estimate file not found: {path}")
            text = path.read_text()
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"estimate is not valid JSON: {exc}") from None
        return cls.from_dict(data)


def _warnings(items: Any) -> tuple[dict[str, str], ...]:
    out = []
    for item in items or ():
        if isinstance(item, Mapping):
            code, message = item.get("code", ""), item.get("message", "")
        else:
            try:
                code, message = item
            except (TypeError, ValueError):
                raise InputError(
                    f"estimate warnings must be {{code, message}} dicts, got {item!r}"
                ) from None
        out.append({"code": str(code), "message": str(message)})
    return tuple(out)


def _plain(value: Any) -> Any:
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, Sequence):
        return [_plain(v) for v in value]
    return str(value)


_SPECIAL = {"nan": float("nan"), "inf": float("inf"), "-inf": float("-inf")}


def _unplain(value: Any) -> Any:
    if isinstance(value, str):
        return _SPECIAL.get(value, value)
    if isinstance(value, list):
        return [_unplain(v) for v in value]
    if isinstance(value, dict):
        return {k: _unplain(v) for k, v in value.items()}
    return value
