"""The one table of the options of an identification: names, types, defaults, help.

``ident identify`` (its typer options), ``POST /estimates`` (the fields of
``EstimateRequest``), the websocket's first message (``StreamConfig``) and the Python API
(:class:`~ident.identification.IdentifyConfig`, :meth:`~ident.identification.RowSpec.parse`,
:class:`~ident.identification.StreamIdentifier`, the mapping and mount parsers) take their
defaults and help text from :data:`OPTIONS`; ``tests/test_contract.py`` checks every front
end against it, both ways (no option of a front end missing from the table). The defaults
themselves live in :mod:`ident.identification.words`.

This module imports nothing heavy: the CLI's ``--help`` and the service's schemas read it.

Examples
--------
>>> OPTION["method"].default
'wls'
>>> OPTION["method"].cli, OPTION["method"].http_field, OPTION["method"].ws_field
('--method', 'method', 'method')
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from ident.identification.words import (
    ACCEL,
    DAHL_XC,
    DEFAULT_ARMATURE,
    DEFAULT_FILTER,
    DEFAULT_FRICTION,
    DEFAULT_MAX_GAP_STEPS,
    DEFAULT_METHOD,
    DEFAULT_MODEL,
    DEFAULT_RESAMPLE,
    DEFAULT_SELECT,
    DEFAULT_STATIC_THRESHOLD,
    FILTERED,
    FORMS,
    METHOD_NAMES,
    MODEL_NAMES,
    RESAMPLE_MEDIAN,
    RESAMPLE_NONE,
    RESAMPLINGS,
    SELECT_NONE,
    SELECTIONS,
    STREAM_METHODS,
    TANH_EPS,
)
from ident.suggest import unknown_word


class _Required:
    """The default of an option every call must give (a log, a robot)."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""The default of a required option."""
FRONT_ENDS: tuple[str, ...] = ("cli", "http", "ws", "python")
"""``ident identify``, ``POST /estimates``, the websocket's first message, the Python API."""


@dataclass(frozen=True)
class Option:
    """One option of an identification, as every front end names and reads it.

    Attributes
    ----------
    name : str
        The Python keyword (snake_case); the field name of the HTTP API and the websocket
        unless ``http``/``ws`` name another.
    type : str
        What it holds: ``str``, ``bool``, ``float``, ``int``, ``path``, ``mapping``, ``list``.
    default : object
        The value when not given (:data:`REQUIRED`: must be given); from
        :mod:`ident.identification.words`. ``None`` for a mapping or list means empty.
    help : str
        One or two sentences, the same in ``--help``, the OpenAPI document and the docs.
    cli : str or None
        The flag of ``ident identify`` (``--method``), ``LOGS`` for the argument; None: not there.
    http : bool or str
        A field of ``POST /estimates`` (True: named ``name``; a string: named so).
    ws : bool or str
        A field of the websocket's first message (True: named ``name``).
    python : str or None
        Where the Python API takes it as a keyword named ``name``: ``IdentifyConfig``,
        ``RowSpec.parse``, ``LogMapping.parse``, ``RobotMount.parse``, ``identify`` (an
        argument), or None (the Python API takes something else, e.g. the prior's values).
    choices : tuple of str
        The words it takes, when it is one of a few (a usage error otherwise).
    stream_choices : tuple of str
        The websocket's words when fewer (the methods without ``constrained``).
    repeats : bool
        The CLI flag is given once per item (``--known m3=1 --known m2=2``): a list there.
    within : str or None
        ``options``: the HTTP API and the websocket take it as a key of their ``options``.
    defaults : mapping
        A front end whose default is another value, by front end: only where the value means
        something else there (``why`` says what), never for a copy of the default.
    why : str
        Why a front end differs (``defaults``, a missing front end).
    """

    name: str
    type: str
    default: Any
    help: str
    cli: str | None = None
    http: bool | str = False
    ws: bool | str = False
    python: str | None = None
    choices: tuple[str, ...] = ()
    stream_choices: tuple[str, ...] = ()
    repeats: bool = False
    within: str | None = None
    defaults: Mapping[str, Any] = field(default_factory=dict)
    why: str = ""

    @property
    def http_field(self) -> str | None:
        """The field name of ``POST /estimates``, None when the HTTP API has none."""
        return _field(self.http, self.name)

    @property
    def ws_field(self) -> str | None:
        """The field name of the websocket's first message, None when it has none."""
        return _field(self.ws, self.name)

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def default_in(self, front: str) -> Any:
        """The default of this option in ``front`` (one of :data:`FRONT_ENDS`)."""
        return self.defaults.get(front, self.default)

    def cli_default(self) -> Any:
        """The typer default: ``...`` when required, ``[]`` for a repeated flag not given."""
        value = self.default_in("cli")
        if value is REQUIRED:
            return ...
        if value is None and self.repeats:
            return []
        return value

    def http_description(self) -> str:
        """The help with the CLI flag it corresponds to, for the OpenAPI document."""
        return f"{self.help} (as `ident identify {self.cli}`)." if self.cli else self.help

    def choice(self, value: str, *, stream: bool = False) -> str:
        """``value`` if it is one of the choices, else a :class:`ValueError` with the likely
        one (``stream``: the websocket's choices)."""
        choices = self.stream_choices if stream and self.stream_choices else self.choices
        if not choices or value in choices:
            return value
        raise ValueError(unknown_word(self.cli or self.name, value, choices))


def _field(spec: bool | str, name: str) -> str | None:
    if spec is True:
        return name
    return spec or None


_ESTIMATOR_OPTION = (
    "in `options` for the HTTP API and the websocket, as every estimator option (the CLI has "
    "flags for these three)"
)
_TABLE: tuple[Option, ...] = (
    # -- what is identified, from what ----------------------------------------------------------
    Option("logs", "list", REQUIRED, "Log files (.mcap, .csv), rosbag2 folders or their .zip, "
           "or URLs (s3://..., memory://...).", cli="LOGS", http="log_ids", python="identify",
           why="the HTTP API takes the ids of uploaded logs (POST /logs); a stream sends "
           "samples"),
    Option("robot", "str", REQUIRED, "planar3, a bundled URDF stem, or a .urdf path (the HTTP "
           "API and the websocket: a robot id of GET /robots).", cli="--robot", http=True,
           ws=True, python="identify"),
    # -- the method -----------------------------------------------------------------------------
    Option("method", "str", DEFAULT_METHOD, f"Estimation method: {' | '.join(METHOD_NAMES)} "
           f"(default {DEFAULT_METHOD}: each row group weighted by its own noise).",
           cli="--method", http=True, ws=True, python="IdentifyConfig", choices=METHOD_NAMES,
           stream_choices=STREAM_METHODS),
    Option("options", "mapping", None, "Estimator options, e.g. forgetting, noise_var, gain, "
           "prior_weight (the method's keyword arguments).", http=True, ws=True,
           python="IdentifyConfig", why="the CLI has --gain, --forgetting, --process-noise"),
    Option("gain", "str", None, "Gradient law Gamma^-1 (diagonal): one number or one per "
           "column.", cli="--gain", within="options", why=_ESTIMATOR_OPTION),
    Option("forgetting", "float", 1.0, "RLS forgetting factor (1: none).", cli="--forgetting",
           within="options", why=_ESTIMATOR_OPTION),
    Option("process_noise", "float", 0.0, "Kalman random-walk variance Q per step.",
           cli="--process-noise", within="options", why=_ESTIMATOR_OPTION),
    Option("known", "mapping", None, "Known standard parameters (m3=1.2) or base parameters "
           "(beta6=2.5), on top of the robot's; the CLI also takes files of NAME=VALUE.",
           cli="--known", http=True, ws=True, python="IdentifyConfig", repeats=True),
    Option("physical", "bool", False, "Physically consistent standard parameters (cvxpy).",
           cli="--physical", http=True, python="IdentifyConfig",
           why="a stream solves no cvxpy problem per report"),
    Option("prior", "str", "none", "Prior of the physical fit: nominal (the robot's URDF "
           "values) or none.", cli="--prior", http=True, python="IdentifyConfig",
           choices=("nominal", "none"), defaults={"python": None},
           why="the Python API takes the prior's values (IdentifyConfig.prior, e.g. "
           "robot.nominal; None: none)"),
    # -- the rows -------------------------------------------------------------------------------
    Option("filter", "str", None, "Row form: a filter (butter:ORDER:HZ, first:LAMBDA) for "
           f"acceleration-free rows, or {ACCEL!r} (or 'none') to use the log's accelerations. "
           f"Default: {DEFAULT_FILTER} (its corner chosen among 3, 5 and 10 Hz by --select cv "
           "for the torque and combined models).", cli="--filter", http=True, ws=True,
           python="RowSpec.parse"),
    Option("zero_phase", "bool", False, "Filter forward and backward (no phase lag, one "
           "segment in memory at a time).", cli="--zero-phase", http=True,
           python="RowSpec.parse", why="a stream filters causally"),
    Option("form", "str", FILTERED, f"Row form by name: {', '.join(FORMS)} (an accelerations "
           "word in filter, or zero_phase, wins over it).", http=True, python="RowSpec.parse",
           choices=FORMS, why="the CLI says --filter accel and --zero-phase"),
    Option("model", "str", DEFAULT_MODEL, "Rows: wrench (base wrench), torque (joint torques), "
           "combined (both) or gravity (the base wrench of static postures).", cli="--model",
           http=True, ws=True, python="RowSpec.parse", choices=MODEL_NAMES),
    Option("static_threshold", "float", DEFAULT_STATIC_THRESHOLD, "Model gravity: a sample is "
           "static when every |dq| is below this, rad/s.", cli="--static-threshold", http=True,
           ws=True, python="RowSpec.parse"),
    Option("bias", "bool", False, "Also estimate a constant sensor bias per measured axis.",
           cli="--bias", http=True, ws=True, python="RowSpec.parse"),
    Option("friction", "str", None, "Joint friction of the torque rows, any of "
           f"viscous,coulomb,offset, or none; coulomb is tanh(dq/{TANH_EPS:g}) or "
           f"coulomb:tanh:EPS, coulomb:dahl:XC (Dahl, XC rad, {DAHL_XC:g} by default). Default: "
           f"{DEFAULT_FRICTION} for the torque and combined models (docs/realdata.md, "
           "'Defaults'), none for the others.", cli="--friction", http=True, ws=True,
           python="RowSpec.parse"),
    Option("armature", "bool", None, "Estimate each joint's rotor inertia Ia<j> (torque and "
           f"combined models; default {'on' if DEFAULT_ARMATURE else 'off'} for them, "
           "--no-armature: off).", cli="--armature/--no-armature", http=True, ws=True,
           python="RowSpec.parse"),
    Option("select", "str", DEFAULT_SELECT, "Model selection of the torque and combined models: "
           f"{DEFAULT_SELECT}, the options left at their defaults (friction shape and offset, "
           "armature, the default filter's corner) chosen by 5-fold cross-validation over "
           "contiguous time blocks of the logs (the choice and every candidate's held-out "
           f"error in the estimate); {SELECT_NONE}: the options as they are.", cli="--select",
           http=True, python="IdentifyConfig", choices=SELECTIONS,
           why="a stream fits the samples as they come: it has no training data to select on "
           "before its first estimate"),
    Option("resample", "str", DEFAULT_RESAMPLE, f"{DEFAULT_RESAMPLE}: segments with irregular "
           "stamps of filtered rows interpolated linearly onto a uniform grid at the median "
           "step (repeated stale rows dropped first; the summary counts them); "
           f"{RESAMPLE_MEDIAN}: the same for every row form; {RESAMPLE_NONE}: the stamps as "
           "they are (filtering refuses irregular ones); a stream takes its stamps as they "
           "come.", cli="--resample", http=True, ws=True, python="RowSpec.parse",
           choices=RESAMPLINGS),
    Option("max_gap", "float", None, "A step longer than this (s) splits the log into "
           "segments, each filtered on its own; given, it alone decides (default: the log's "
           f"segments, split at {DEFAULT_MAX_GAP_STEPS:g} median steps; when resampling, "
           "steps up to a tenth of the filter's corner period, 20 ms at 5 Hz, are "
           "interpolated over).", cli="--max-gap", http=True, ws=True, python="RowSpec.parse"),
    Option("trim", "float", None, "Seconds dropped at the start of each segment (default: the "
           "filter's start-up transient, 1.7 s at 5 Hz; the summary counts the samples "
           "dropped).", cli="--trim", http=True, ws=True, python="RowSpec.parse"),
    Option("log_gravity", "list", None, "Gravity gx,gy,gz m/s² of each log, in the logs' order "
           "(once per log): postures on a base tilted several ways.", cli="--log-gravity",
           http=True, python="IdentifyConfig", repeats=True,
           why="a stream is one log (its gravity: gravity)"),
    Option("wrench", "list", None, "The wrench CSV of each joints CSV in LOGS, in their order "
           "(the two-file layout: joints and wrench with their own stamps; the wrench "
           "interpolated onto the joints'); once per log.", cli="--wrench", repeats=True,
           why="the HTTP API: POST /logs takes a two-file log's joints and wrench files; the "
           "Python API reads a (joints, wrench) pair of paths"),
    # -- where the roles are in the files (the mapping) -----------------------------------------
    Option("columns", "str", None, "Which CSV column holds which role: "
           "'q={joint}_pos,dq={joint}_vel,tau={joint}_effort' ({joint}: the URDF joint name; "
           "{i}/{j}: its 0/1-based index), plain names for the time and wrench axes "
           "('t=time,fx=force.x'), or a preset (ur_rtde, rostopic).", cli="--columns",
           http=True, python="LogMapping.parse", why="a stream's rows have a fixed layout"),
    Option("joint_topic", "str", None, "MCAP topic of the sensor_msgs/msg/JointState messages "
           "(default: the only one).", cli="--joint-topic", http=True, python="LogMapping.parse",
           why="a stream's rows have a fixed layout"),
    Option("wrench_topic", "str", None, "MCAP topic of the geometry_msgs/msg/WrenchStamped "
           "messages (default: the only one; none: joint data only).", cli="--wrench-topic",
           http=True, python="LogMapping.parse", why="a stream's rows have a fixed layout"),
    Option("time_source", "str", "header", "MCAP stamps: header (header.stamp) or log (log "
           "time).", cli="--time-source", http=True, python="LogMapping.parse",
           choices=("header", "log"), defaults={"http": None},
           why="HTTP None: the log's own mapping, given at upload (header unless it says log)"),
    # -- how the robot stands on its sensor (the mount) -----------------------------------------
    Option("sensor", "mapping", None, "Sensor description: xyz, rpy (pose in the root frame, "
           "m and URDF roll-pitch-yaw rad), frame (a URDF link fixed to the root instead), "
           "sign, axes; the CLI reads it from a YAML or JSON file.", cli="--sensor", http=True,
           ws=True, python="RobotMount.parse"),
    Option("sensor_frame", "str", None, "URDF link whose frame is the sensor frame (as a "
           "WrenchStamped frame_id names it); it must be fixed to the robot's root.",
           cli="--sensor-frame", http=True, ws=True, python="RobotMount.parse"),
    Option("gravity", "list", None, "Gravity in the root frame, gx,gy,gz m/s² (tilted "
           "mounts).", cli="--gravity", http=True, ws=True, python="RobotMount.parse"),
    # -- what comes out -------------------------------------------------------------------------
    Option("validate", "str", None, "Held-out log to predict; its prediction error joins the "
           "estimate and the report.", cli="--validate", http="validate_log_id",
           why="the HTTP API takes the id of an uploaded log"),
    Option("report", "path", None, "Folder for the report: estimates.png, validation.png and "
           "residuals.png (measured vs predicted on the held-out log, else on the first log), "
           "recursive.png (recursive methods), summary.txt.", cli="--report", http=True,
           defaults={"http": True},
           why="HTTP: a bool, the job's figures (GET /estimates/{id}/figures) made or not"),
    Option("out", "path", REQUIRED, "Where to write the estimate JSON ('-': standard output, "
           "the summary then on standard error).", cli="--out",
           why="the HTTP API and the websocket answer with the estimate"),
    Option("true_params", "str", "none", "'nominal': report errors against the robot's nominal "
           "values.", cli="--true-params", python="IdentifyConfig", choices=("nominal", "none"),
           defaults={"python": None}, why="simulated data only; the Python API takes the "
           "values (IdentifyConfig.true_params; None: none)"),
    Option("quiet", "bool", False, "No progress bar or summary.", cli="--quiet",
           why="the CLI's terminal only"),
    Option("cluster", "str", None, "Run on Dask: tcp://HOST:PORT (a running scheduler) or "
           "local[:N] (N worker processes for this run). Batch methods only; the workers read "
           "the logs.", cli="--cluster", why="the service's cluster is its setting "
           "(IDENT_CLUSTER); the Python API is identify_on_cluster"),
    # -- the Python API's own -------------------------------------------------------------------
    Option("spec", "RowSpec", None, "The rows' options above, parsed (RowSpec.parse; default: "
           "every row option's default).", python="IdentifyConfig",
           why="the other front ends give the row options one by one"),
    Option("robot_spec", "str", None, "How the robot was given, stored in the estimate "
           "(default: its name).", python="IdentifyConfig", why="the front ends set it"),
    Option("log_names", "list", None, "Names of the logs for the estimate's data summary.",
           python="IdentifyConfig", why="the front ends set it"),
    Option("progress", "callable", None, "progress(samples_done, samples_total) after every "
           "chunk.", python="IdentifyConfig", why="the CLI's progress bar is made of it"),
    # -- the websocket's own --------------------------------------------------------------------
    Option("type", "str", "config", "The first message's type.", ws=True,
           why="the stream's messages only"),
    Option("report_every", "int", 100, "Samples between estimate messages.", ws=True,
           why="the stream's messages only"),
    Option("dt", "float", None, "Sample spacing, s (default: the median step of the first "
           "batch).", ws=True, why="a log has its stamps"),
)  # fmt: skip

OPTIONS: tuple[Option, ...] = _TABLE
"""Every option of an identification, in the order of ``ident identify --help``."""
OPTION: Mapping[str, Option] = MappingProxyType({o.name: o for o in _TABLE})
"""The options by name."""


def in_front(front: str) -> tuple[Option, ...]:
    """The options one front end has (``cli``, ``http``, ``ws``, ``python``)."""
    if front not in FRONT_ENDS:
        raise ValueError(unknown_word("front end", front, FRONT_ENDS))
    attribute = {"cli": "cli", "http": "http_field", "ws": "ws_field", "python": "python"}[front]
    return tuple(o for o in _TABLE if getattr(o, attribute))
