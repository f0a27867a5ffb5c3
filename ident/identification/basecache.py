"""Base parameters kept between processes: :func:`cached_base_parameters`.

:func:`ident.baseparams.base_parameters` stacks a few hundred regressor evaluations and runs a
QR and a least squares (20-50 ms for a 7-DOF arm, and its first call loads two compiled
kernels); each identification of the same robot with the same options finds the same result.
The result is kept in the user's cache (:mod:`ident.diskcache`), keyed by the robot's
description (:func:`ident.robot.parsed.fingerprint`), the options and the versions of ident,
numpy and scipy, and read back exactly (JSON floats round-trip). Within a process, each robot
object keeps its results, like ``base_parameters`` does.
"""

from __future__ import annotations

import json
import weakref
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from ident import diskcache
from ident.baseparams import BaseParameters, base_parameters, gravity_vectors
from ident.robot import Robot
from ident.robot.parsed import fingerprint

_KIND = "baseparams"
_SEEN: weakref.WeakKeyDictionary[Robot, dict[str, BaseParameters]] = weakref.WeakKeyDictionary()


def cached_base_parameters(
    robot: Robot,
    model: str,
    *,
    known: Mapping[str, float],
    gravities: Sequence[Any] | None = None,
) -> BaseParameters:
    """``base_parameters(robot, model, known=known, gravities=gravities)``, from the cache when
    computed before (``gravities``: vectors (3,) in m/s², default the robot's own)."""
    vectors = [[float(x) for x in g] for g in gravity_vectors(robot, gravities)]
    words: list[Any] = [model, sorted((str(k), float(v)) for k, v in known.items())]
    if gravities is not None and vectors != [[float(x) for x in robot.gravity]]:
        words.append(vectors)  # the key of the robot's own gravity is the one it always was
    options = json.dumps(words)
    seen = _SEEN.setdefault(robot, {})
    if options in seen:
        return seen[options]
    entry = diskcache.key(_KIND, fingerprint(robot), options, np.__version__, _scipy_version())
    bp = _from_record(diskcache.load(_KIND, entry), robot)
    if bp is None:
        bp = base_parameters(robot, model, known=known, gravities=gravities)
        diskcache.store(_KIND, entry, _record(bp))
    seen[options] = bp
    return bp


def _scipy_version() -> str:
    """scipy's version from its metadata: the key without importing scipy (~0.1 s)."""
    from importlib.metadata import version

    return version("scipy")


def _record(bp: BaseParameters) -> dict[str, Any]:
    return {
        "model": bp.model,
        "axes": list(bp.axes),
        "columns": [int(c) for c in bp.columns],
        "matrix": bp.matrix.tolist(),
        "names": list(bp.names),
        "known": [[int(c), float(v)] for c, v in bp.known.items()],
        "unidentifiable": list(bp.unidentifiable),
        "standard_names": list(bp.standard_names),
    }


def _from_record(record: Any, robot: Robot) -> BaseParameters | None:
    """The base parameters of a cache entry, None when it is missing or does not fit."""
    try:
        columns = np.array(record["columns"], dtype=np.intp)
        matrix = np.array(record["matrix"], dtype=np.float64).reshape(len(columns), -1)
        names = tuple(str(n) for n in record["names"])
        standard = tuple(str(n) for n in record["standard_names"])
        known = {int(c): float(v) for c, v in record["known"]}
        if standard != robot.param_names or matrix.shape[1] != robot.n_params:
            return None
        if len(names) != len(columns):
            return None
        out = BaseParameters(
            robot_name=robot.name,
            model=str(record["model"]),
            axes=tuple(str(a) for a in record["axes"]),
            columns=columns,
            matrix=matrix,
            names=names,
            known=MappingProxyType(known),
            unidentifiable=tuple(str(n) for n in record["unidentifiable"]),
            standard_names=standard,
        )
    except (KeyError, TypeError, ValueError, IndexError):  # missing (None) or damaged
        return None
    matrix.setflags(write=False)
    columns.setflags(write=False)
    return out
