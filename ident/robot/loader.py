"""Robots by name: the built-in arms, the bundled URDFs, or a URDF path; sensor files.

The one module of :mod:`ident.robot` that looks at files; it sits above the description
(:mod:`ident.robot.description`) and the URDF reader (:mod:`ident.robot.urdf`), which do not
import it. A URDF's parse is kept in the user's cache (:mod:`ident.diskcache`), keyed by the
file's bytes: Pinocchio is imported only to parse a file not seen before.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ident import diskcache
from ident.errors import IdentError, InputError, RobotError
from ident.robot.description import Robot, Sensor, planar3
from ident.robot.parsed import ParsedUrdf, robot_from_parsed
from ident.suggest import did_you_mean

BUILTIN_ROBOTS: dict[str, Callable[[], Robot]] = {"planar3": planar3}


def datasets_dir() -> Path:
    """The folder of bundled data (``robots/``, ``logs/``): ``$IDENT_DATASETS`` if set, else the
    data package ``ident.datasets`` as installed (the top-level ``datasets/`` folder of a source
    checkout, ``site-packages/ident/datasets`` of a wheel), found with :mod:`importlib.resources`.
    """
    env = os.environ.get("IDENT_DATASETS")
    if env:
        return Path(env)
    from importlib.resources import files

    return Path(str(files("ident.datasets")))  # a folder: ident is never installed zipped


def bundled_urdfs() -> dict[str, Path]:
    """The URDFs in ``datasets/robots/``, by file stem."""
    folder = datasets_dir() / "robots"
    return {p.stem: p for p in sorted(folder.glob("*.urdf"))} if folder.is_dir() else {}


def load_robot(spec: str | os.PathLike, *, sensor: Sensor | None = None) -> Robot:
    """A robot from a built-in name (``planar3``), a bundled URDF stem, or a URDF path.

    Parameters
    ----------
    spec : str or path-like
        ``"planar3"``, the stem of a file in ``datasets/robots/`` (e.g. ``"panda"``), or the
        path of a ``.urdf`` file.
    sensor : Sensor, optional
        The base sensor (default: the built-in's, or at the URDF root with all six axes).

    Raises
    ------
    RobotError
        If ``spec`` is none of these, or the URDF does not parse.
    """
    text = str(spec)
    if text in BUILTIN_ROBOTS:
        robot = BUILTIN_ROBOTS[text]()
        return robot if sensor is None else robot.replace(sensor=sensor)
    path = Path(text)
    if path.suffix.lower() != ".urdf" and text in bundled_urdfs():
        path = bundled_urdfs()[text]
    if is_xacro(path):
        raise RobotError(
            f"{text} is a xacro file, not a URDF: expand it first with `xacro {text} > "
            "robot.urdf` and give robot.urdf"
        )
    if not path.is_file():
        hint = did_you_mean(text, [*BUILTIN_ROBOTS, *bundled_urdfs()])
        raise RobotError(
            f"unknown robot {text!r}: expected a built-in ({', '.join(BUILTIN_ROBOTS)}), a "
            f"bundled URDF ({', '.join(bundled_urdfs()) or 'none'}) or a path to a .urdf file"
            + (f"; {hint}" if hint else "")
        )
    return _read_urdf(path, sensor)


def is_xacro(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a xacro file (``.xacro``, ``.urdf.xacro``), which the URDF reader
    does not expand."""
    return str(path).lower().endswith(".xacro")


def _read_urdf(path: Path, sensor: Sensor | None) -> Robot:
    """The robot of a URDF file, from the cache when its bytes were parsed before."""
    from ident.robot.urdf_check import read_urdf_bytes  # a regular file within max_urdf_bytes

    entry = diskcache.key("urdf", read_urdf_bytes(path))
    cached = diskcache.load("urdf", entry)
    if cached is not None:
        try:
            return robot_from_parsed(cached, sensor=sensor)
        except (IdentError, KeyError, TypeError, ValueError):  # a damaged entry: parse again
            pass
    parsed = _parse(path)
    diskcache.store("urdf", entry, parsed)
    return robot_from_parsed(parsed, sensor=sensor)


def _parse(path: Path) -> ParsedUrdf:
    # Pinocchio (~0.3 s to import) is loaded only when a URDF is parsed; no cycle: the URDF
    # reader imports the description, never this module
    from ident.robot.urdf import parse_urdf

    return parse_urdf(path)


def read_sensor_file(path: str | os.PathLike) -> dict[str, Any]:
    """A sensor description from a YAML or JSON file (see :mod:`ident.robot.mount`).

    Raises
    ------
    InputError
        If the file cannot be read, does not parse, or does not hold a mapping.
    """
    import yaml

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        reason = exc.strerror or exc
        raise InputError(f"sensor file {str(path)!r}: cannot read ({reason})") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"sensor file {str(path)!r} does not parse: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(
            f"sensor file {str(path)!r} must hold a mapping (xyz, rpy, frame, sign, axes), got "
            f"{type(data).__name__}"
        )
    return data
