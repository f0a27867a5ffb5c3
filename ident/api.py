"""The functions of ``import ident``: what a notebook needs, with the command line's words.

``ident.identify(logs, robot, filter="butter:4:10", friction="viscous,coulomb")`` takes the
options of ``ident identify`` as keyword arguments, in snake_case (``--zero-phase`` is
``zero_phase=True``); the logs may be paths or :class:`~ident.ingest.Log` objects, the robot a
name, a URDF path or a :class:`~ident.robot.Robot`. The argument order is the same everywhere:
what is analysed first (the estimate, the logs), then the robot, then the rest:

- :func:`identify` ``(logs, robot, **words) -> Estimate``;
- :func:`predict` ``(estimate, robot, log) -> PredictedMeasurements`` (what the model says the
  log measured, at its stamps; ``ident predict``);
- :func:`feedforward` ``(estimate, robot, trajectory) -> FeedforwardTable`` (``ident
  feedforward``);
- :func:`export_urdf` ``(estimate, robot) -> UrdfExport`` (``ident export-urdf``).

``robot=None`` in the last three means the estimate's robot (``estimate.robot``, loaded again).

Examples
--------
>>> import ident                                                        # doctest: +SKIP
>>> logs = ident.datasets_dir() / "logs"                                # doctest: +SKIP
>>> est = ident.identify(logs / "planar3_excitation.mcap", "planar3", filter="butter:4:10")
...                                                                     # doctest: +SKIP
>>> est.to_frame()                                                      # doctest: +SKIP
"""

from __future__ import annotations

import difflib
import inspect
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ident._coerce import as_estimate, as_robot, estimate_robot
from ident.errors import InputError, ParameterError, RobotError

#: ``identify`` keywords that go to :class:`~ident.ingest.LogMapping` (where the roles are)
MAPPING_WORDS = ("columns", "joint_topic", "wrench_topic", "time_source")
#: ``identify`` keywords that go to :class:`~ident.robot.RobotMount` (how the robot stands)
MOUNT_WORDS = ("sensor", "sensor_frame", "gravity")
#: estimator options with a keyword of their own (the CLI's ``--gain`` and the others)
ESTIMATOR_WORDS = ("gain", "forgetting", "process_noise")


def _logs(logs: Any) -> list[Any]:
    if isinstance(logs, str | os.PathLike) or hasattr(logs, "joint_names"):
        return [logs]
    if isinstance(logs, tuple) and len(logs) == 2 and all(isinstance(p, str) for p in logs):
        if all(Path(p).suffix.lower() == ".csv" for p in logs):
            return [logs]  # a (joints.csv, wrench.csv) pair is one log
    return list(logs)


def _read(source: Any, robot: Any, mapping: Any) -> Any:
    if hasattr(source, "joint_names"):  # a Log already
        return source
    return mapping.read(source, robot=robot)


def _name(source: Any, i: int) -> str:
    if isinstance(source, str | os.PathLike):
        return str(source)
    if isinstance(source, tuple):
        return "+".join(str(p) for p in source)
    meta = getattr(source, "metadata", None) or {}
    return str(meta.get("source") or f"log{i + 1}")


def _known(known: Any) -> dict[str, float] | None:
    """``{name: value}``, ``"m3=1.2,beta6=2.5"`` or a list of ``NAME=VALUE`` items."""
    if known is None:
        return None
    if isinstance(known, Mapping):
        return {str(k): float(v) for k, v in known.items()}
    items = known.split(",") if isinstance(known, str) else list(known)
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = str(item).partition("=")
        if not sep:
            raise ParameterError(f"known: expected NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ParameterError(
                f"known value of {name.strip()!r} is not a number: {value!r}"
            ) from None
    return out


def _values(value: Any, robot: Any, what: str) -> Any:
    """The prior's (or the true) values: ``"nominal"``/``"urdf"``, ``"none"``/None, an array."""
    from ident.robot import nominal_or_raise

    if value is None or (isinstance(value, str) and value.lower() == "none"):
        return None
    if isinstance(value, str):
        if value.lower() in ("nominal", "urdf"):
            return nominal_or_raise(robot)
        raise InputError(f"{what} must be 'nominal', 'none' or the values, got {value!r}")
    return value


def _gain(value: Any) -> Any:
    if isinstance(value, str):
        parts = [p for p in value.replace(",", " ").split() if p]
        try:
            numbers = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"gain: expected numbers separated by commas, got {value!r}") from None
        return numbers[0] if len(numbers) == 1 else numbers
    return value


def _keywords(target: Callable[..., Any]) -> list[str]:
    return [
        n
        for n, p in inspect.signature(target).parameters.items()
        if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD) and n not in ("self", "cls")
    ]


def _unknown(word: str, known: Sequence[str]) -> InputError:
    close = difflib.get_close_matches(word, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return InputError(
        f"identify has no option {word!r}{hint} (options: {', '.join(sorted(known))})"
    )


def identify(logs: Any, robot: Any, *, method: str | None = None, **words: Any) -> Any:
    """Identify the base parameters of ``robot`` from ``logs``, with ``ident identify``'s words.

    Parameters
    ----------
    logs : path, Log, or a sequence of them
        Log files (``.mcap``, ``.csv``, rosbag2 folders or their ``.zip``, URLs) or logs
        already read; a ``(joints.csv, wrench.csv)`` pair is one log.
    robot : str, path or Robot
        ``"planar3"``, a bundled URDF stem (``"panda"``), a ``.urdf`` path, or a robot.
    method : str, optional
        ``ols``, ``wls`` (the default, as on the command line), ``constrained``, ``gradient``,
        ``rls``, ``kalman``.
    **words
        The other options of ``ident identify`` in snake_case:

        - the rows (:meth:`~ident.identification.RowSpec.parse`): ``filter``
          (``"butter:4:10"``, ``"first:30"``, ``"accel"``), ``zero_phase``, ``model``,
          ``bias``, ``trim``, ``friction`` (``"viscous,coulomb"``), ``armature``,
          ``resample``, ``max_gap``, ``static_threshold``, ``form``;
        - the fit (:class:`~ident.identification.IdentifyConfig`): ``known`` (a mapping,
          ``"m3=1.2,beta6=2.5"`` or a list of such items), ``physical``, ``prior``
          (``"nominal"``, ``"none"`` or values), ``true_params`` (likewise),
          ``log_gravity``, ``progress``, ``options`` (estimator options), and ``gain``,
          ``forgetting``, ``process_noise`` (for the methods that take them);
        - where the roles are in the files (:class:`~ident.ingest.LogMapping`): ``columns``,
          ``joint_topic``, ``wrench_topic``, ``time_source``;
        - how the robot stands (:class:`~ident.robot.RobotMount`): ``sensor`` (a mapping or
          a YAML/JSON file), ``sensor_frame``, ``gravity``.

    Returns
    -------
    Estimate
        With ``estimate.warnings``, what the sanity checks found (also issued as
        :class:`~ident.errors.DataWarning`).

    Raises
    ------
    InputError
        On an unknown word (with the likely one), or a value the parsers refuse.
    NotExcitedError, LogError, RobotError
        As :func:`ident.identification.identify`.
    """
    from ident.identification import IdentifyConfig, RowSpec, method_named
    from ident.identification import identify as run
    from ident.identification.words import DEFAULT_METHOD
    from ident.ingest import LogMapping

    row_words, config_words = _keywords(RowSpec.parse), _keywords(IdentifyConfig)
    allowed = {*row_words, *config_words, *MAPPING_WORDS, *MOUNT_WORDS, *ESTIMATOR_WORDS}
    allowed.discard("method")
    for word in words:
        if word not in allowed:
            raise _unknown(word, sorted({*allowed, "method"}))  # methodx: 'method' is likely
    method = method or DEFAULT_METHOD
    rob = as_robot(robot, {k: words.pop(k) for k in MOUNT_WORDS if k in words})
    mapping = LogMapping.parse(
        words.pop("columns", None), **{k: words.pop(k) for k in MAPPING_WORDS[1:] if k in words}
    )
    sources = _logs(logs)
    loaded = [_read(source, rob, mapping) for source in sources]
    rows = {k: words.pop(k) for k in row_words if k in words}
    rows = {k: v for k, v in rows.items() if v is not None}  # None: the parser's default
    options = dict(words.pop("options", None) or {})
    takes = method_named(method).options
    for word in ESTIMATOR_WORDS:
        value = words.pop(word, None)
        if value is not None and (word == "gain" or word in takes):
            options[word] = _gain(value) if word == "gain" else value
    config = {k: v for k, v in words.items() if v is not None}
    config.setdefault("spec", RowSpec.parse(**rows))
    config.setdefault("robot_spec", robot if isinstance(robot, str) else None)
    config.setdefault("log_names", [_name(s, i) for i, s in enumerate(sources)])
    config["known"] = _known(config.get("known"))
    for word in ("prior", "true_params"):
        config[word] = _values(config.get(word), rob, word)
    return run(loaded, rob, IdentifyConfig(method=method, options=options or None, **config))


def predict(
    estimate: Any,
    robot: Any,
    log: Any,
    *,
    derivative_window: float | None = None,
    filter: str | None = None,
    columns: str | None = None,
) -> Any:
    """What the model of ``estimate`` says ``log`` measured, at its stamps (``ident predict``).

    Parameters
    ----------
    estimate : Estimate, its JSON or a path to it
    robot : str, path, Robot or None
        None: the estimate's robot.
    log : path or Log
        Joint motion (``q``, ``dq``, and ``ddq`` when logged).
    derivative_window : float, optional
        Seconds spanned by each fit differentiating ``dq`` when the log has no ``ddq``.
    filter : str, optional
        ``butter:ORDER:HZ``: the prediction low-passed by it forward and backward.
    columns : str, optional
        Which CSV column holds which role (as for :func:`identify`).

    Returns
    -------
    PredictedMeasurements
        ``.t``, ``.names``, ``.values``; ``.table()`` for a CSV.
    """
    from ident.identification import predict_measurements
    from ident.ingest import LogMapping

    estimate = as_estimate(estimate)
    rob = estimate_robot(estimate, robot)
    loaded = _read(log, rob, LogMapping.parse(columns))
    kwargs: dict[str, Any] = {"filter": filter}
    if derivative_window is not None:
        kwargs["derivative_window"] = derivative_window
    return predict_measurements(estimate, rob, loaded, **kwargs)


def feedforward(
    estimate: Any, robot: Any = None, trajectory: Any = "paper", *, rate: float | None = None
) -> Any:
    """The PD+ feedforward table of ``estimate`` along ``trajectory`` (``ident feedforward``):
    :func:`ident.feedforward.of_estimate.feedforward`."""
    from ident.feedforward.of_estimate import feedforward as table

    return table(estimate, robot, trajectory, rate=rate)


def export_urdf(
    estimate: Any,
    robot: Any = None,
    *,
    out: str | os.PathLike | None = None,
    payload: bool | None = None,
    payload_link: str = "payload",
    payload_parent: str | None = None,
    **options: Any,
) -> Any:
    """The robot's URDF with the identified standard parameters (``ident export-urdf``).

    Parameters
    ----------
    estimate : Estimate, its JSON or a path to it
        Physically consistent (``identify(..., physical=True)``).
    robot : str or path, optional
        A bundled URDF stem or a ``.urdf`` path (default: the estimate's robot).
    out : path, optional
        Where to write the new URDF (besides returning it).
    payload, payload_link, payload_parent
        As ``--payload``, ``--payload-link``, ``--payload-parent``.
    **options
        Further keywords of :func:`ident.report.urdf.export_urdf`.

    Returns
    -------
    UrdfExport
        ``.text`` (the URDF), ``.summary_lines()``.
    """
    from ident.report.urdf import PayloadOptions
    from ident.report.urdf import export_urdf as export
    from ident.robot import bundled_urdfs

    estimate = as_estimate(estimate)
    spec = str(estimate.robot if robot is None else robot)
    path = Path(spec)
    if path.suffix.lower() != ".urdf":
        bundled = bundled_urdfs()
        if spec not in bundled:
            raise RobotError(
                f"export_urdf needs a URDF: {spec!r} is neither a .urdf path nor a bundled URDF "
                f"({', '.join(bundled) or 'none'})"
            )
        path = bundled[spec]
    result = export(
        estimate,
        path,
        payload=PayloadOptions(enabled=payload, link=payload_link, parent=payload_parent),
        **options,
    )
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(result.text)
    return result
