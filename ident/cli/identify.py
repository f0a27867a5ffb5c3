"""``ident identify``: base parameters (and optionally consistent standard ones) from logs."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from ident.cli import mapping as opts
from ident.cli.app import app, read_text_file
from ident.errors import InputError, ParameterError
from ident.identification.words import (
    ACCEL,
    DAHL_XC,
    DEFAULT_FILTER,
    DEFAULT_MAX_GAP_STEPS,
    DEFAULT_RESAMPLE,
    DEFAULT_STATIC_THRESHOLD,
    RESAMPLE_MEDIAN,
    RESAMPLE_NONE,
    TANH_EPS,
)


def parse_known(items: list[str]) -> dict[str, float]:
    """``NAME=VALUE`` items and JSON/``NAME=VALUE``-per-line files into one mapping."""
    out: dict[str, float] = {}
    for item in items:
        if "=" in item and not Path(item).is_file():
            name, _, value = item.partition("=")
            out[name.strip()] = _number(value, name)
            continue
        path = Path(item)
        if not path.is_file():
            raise InputError(f"--known {item!r}: expected NAME=VALUE or an existing file")
        text = read_text_file(path, "--known file")
        if text.lstrip().startswith("{"):
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise InputError(f"--known file {item}: invalid JSON ({exc})") from None
            for name, value in data.items():
                out[str(name)] = _number(value, name)
        else:
            for line in text.splitlines():
                line = line.split("#", 1)[0].strip()
                if not line:
                    continue
                name, sep, value = line.partition("=")
                if not sep:
                    raise InputError(
                        f"--known file {item}: expected NAME=VALUE lines, got {line!r}"
                    )
                out[name.strip()] = _number(value, name)
    return out


def _number(value, name) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(
            f"known value of {str(name).strip()!r} is not a number: {value!r}"
        ) from None


def _floats(text: str | None) -> list[float] | float | None:
    if text is None:
        return None
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"expected numbers separated by commas, got {text!r}") from None
    return values[0] if len(values) == 1 else values


@app.command()
def identify(
    logs: list[str] = typer.Argument(
        ...,
        help="Log files (.mcap, .csv), rosbag2 folders or their .zip, or URLs (s3://..., "
        "memory://...).",
    ),
    robot: str = typer.Option(
        ..., "--robot", help="planar3, a bundled URDF stem, or a .urdf path."
    ),
    method: str = typer.Option(
        "wls", "--method", help="ols | wls | constrained | gradient | rls | kalman."
    ),
    filter: str = typer.Option(
        DEFAULT_FILTER,
        "--filter",
        help="Row form: a filter (butter:ORDER:HZ, first:LAMBDA) for acceleration-free rows, "
        f"or {ACCEL!r} to use the log's accelerations.",
    ),
    zero_phase: bool = typer.Option(False, "--zero-phase", help="Filter forward and backward."),
    model: str = typer.Option(
        "wrench",
        "--model",
        help="wrench | torque | combined | gravity (the base wrench of static postures).",
    ),
    static_threshold: float = typer.Option(
        DEFAULT_STATIC_THRESHOLD,
        "--static-threshold",
        help="--model gravity: a sample is static when every |dq| is below this, rad/s.",
    ),
    log_gravity: list[str] = typer.Option(
        [],
        "--log-gravity",
        help="Gravity 'gx,gy,gz' m/s² of each log, in the logs' order (repeat once per log): "
        "postures on a base tilted several ways.",
    ),
    bias: bool = typer.Option(False, "--bias", help="Also estimate a constant sensor bias."),
    friction: str | None = typer.Option(
        None,
        "--friction",
        help="Joint friction of the torque rows, any of viscous,coulomb,offset; coulomb is "
        f"tanh(dq/{TANH_EPS:g}) or coulomb:tanh:EPS, coulomb:dahl:XC (Dahl, XC rad, "
        f"{DAHL_XC:g} by default), or none (default: docs/realdata.md, 'Defaults').",
    ),
    armature: bool | None = typer.Option(
        None,
        "--armature/--no-armature",
        help="Estimate each joint's rotor inertia Ia<j> (torque and combined models: on by "
        "default).",
    ),
    resample: str = typer.Option(
        DEFAULT_RESAMPLE,
        "--resample",
        help=f"{DEFAULT_RESAMPLE}: segments with irregular stamps of filtered rows resampled; "
        f"{RESAMPLE_NONE}: the stamps as they are (filtering needs them uniform); "
        f"{RESAMPLE_MEDIAN}: segments with irregular stamps interpolated linearly onto a "
        "uniform grid at the median step (repeated stale rows dropped first).",
    ),
    max_gap: float | None = typer.Option(
        None,
        "--max-gap",
        help="A step longer than this (s) splits the log into segments, each filtered on its "
        f"own; given, it alone decides (default: the log's segments, split at "
        f"{DEFAULT_MAX_GAP_STEPS:g} median steps).",
    ),
    known: list[str] = typer.Option(
        [], "--known", help="NAME=VALUE (m3=1.2, beta6=2.5) or a file of them; repeatable."
    ),
    physical: bool = typer.Option(
        False, "--physical", help="Physically consistent standard parameters (cvxpy)."
    ),
    prior: str = typer.Option("none", "--prior", help="Prior for --physical: urdf | none."),
    validate_log: str | None = typer.Option(None, "--validate", help="Held-out log to predict."),
    out: Path = typer.Option(
        ..., "--out", readable=False, help="Where to write the estimate (JSON)."
    ),
    report: Path | None = typer.Option(
        None, "--report", readable=False, help="Folder for plots and summary."
    ),
    trim: float | None = typer.Option(
        None, "--trim", help="Seconds dropped at each segment start (default: filter transient)."
    ),
    gain: str | None = typer.Option(None, "--gain", help="Gradient law Gamma^-1 (diagonal)."),
    forgetting: float = typer.Option(1.0, "--forgetting", help="RLS forgetting factor."),
    process_noise: float = typer.Option(0.0, "--process-noise", help="Kalman random-walk Q."),
    true_params: str = typer.Option(
        "none", "--true-params", help="'nominal': report errors against the robot's nominal values."
    ),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar or summary."),
    columns: opts.Columns = None,
    joint_topic: opts.JointTopic = None,
    wrench_topic: opts.WrenchTopic = None,
    time_source: opts.TimeSource = "header",
    sensor: opts.SensorFile = None,
    sensor_frame: opts.SensorFrame = None,
    gravity: opts.Gravity = None,
    cluster: str | None = typer.Option(
        None,
        "--cluster",
        help="Run on Dask: tcp://HOST:PORT (a running scheduler) or local[:N] (N worker "
        "processes for this run). Batch methods only; the workers read the logs.",
    ),
) -> None:
    """Identify base parameters from base wrench (and joint) logs; write an estimate JSON.

    The mapping options (--columns, --joint-topic, --wrench-topic, --time-source) say where
    the joints, the wrench and the time are in the files; --sensor, --sensor-frame and
    --gravity say how the robot stands on its sensor.
    """
    from ident.identification import IdentifyConfig, RowSpec, validate
    from ident.identification import identify as run
    from ident.robot import nominal_or_raise

    rob = opts.mounted_robot(robot, sensor, sensor_frame, gravity)
    mapping = opts.log_mapping(columns, joint_topic, wrench_topic, time_source)
    spec = RowSpec.parse(filter, zero_phase=zero_phase, model=model, bias=bias, trim=trim,
                         friction=friction, armature=armature, resample=resample,
                         max_gap=max_gap, static_threshold=static_threshold)  # fmt: skip
    if prior not in ("urdf", "none"):
        raise InputError(f"--prior must be 'urdf' or 'none', got {prior!r}")
    if true_params not in ("nominal", "none"):
        raise InputError(f"--true-params must be 'nominal' or 'none', got {true_params!r}")
    config = IdentifyConfig(
        method=method,
        spec=spec,
        known=parse_known(known),
        physical=physical,
        prior=nominal_or_raise(rob) if prior == "urdf" else None,
        options=_estimator_options(method, gain, forgetting, process_noise),
        robot_spec=robot,
        true_params=nominal_or_raise(rob) if true_params == "nominal" else None,
        log_names=list(logs),
        log_gravity=_log_gravity(log_gravity, len(logs)),
    )
    if cluster is not None:
        estimate, validation = _on_cluster(
            cluster, logs, rob, config, validate_log, report, quiet, mapping
        )
    else:
        loaded = [mapping.read(path, robot=rob) for path in logs]
        total = sum(log.n_samples for log in loaded)
        with _bar("samples", quiet or total < 20_000) as bar:
            task = bar.add_task("identify", total=total)
            estimate = run(
                loaded, rob, config, progress=lambda done, _total: bar.update(task, completed=done)
            )
        validation = None
        if validate_log is not None:
            estimate, validation = validate(
                estimate, rob, mapping.read(validate_log, robot=rob), name=validate_log
            )
    _write_outputs(estimate, validation, out, report, quiet)


def _write_outputs(estimate, validation, out: Path, report: Path | None, quiet: bool) -> None:
    """The estimate JSON, the report folder (``--report``) and the summary (not ``--quiet``)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    estimate.to_json(out)
    summary = None if validation is None else validation.summary
    if report is not None:
        from ident.report.identification import write_report  # matplotlib: only for --report

        shown = None if validation is None else validation.prediction
        write_report(estimate, report, validation=shown, validation_summary=summary)
    if not quiet:
        from ident.report.summary import summary_text

        typer.echo(summary_text(estimate, summary))
        typer.echo(f"estimate written to {out}" + (f", report in {report}" if report else ""))


def _log_gravity(items: list[str], n_logs: int) -> list[list[float]] | None:
    """``--log-gravity`` items: one 'gx,gy,gz' per log, or none."""
    from ident.robot import RobotMount

    if not items:
        return None
    if len(items) != n_logs:
        raise InputError(
            f"--log-gravity is given {len(items)} times for {n_logs} logs: give it once per log, "
            "in the logs' order"
        )
    return [list(RobotMount.parse(gravity=item).gravity) for item in items]


def _bar(unit: str, disable: bool) -> Progress:
    return Progress(
        TextColumn("[bold]identify[/]"),
        BarColumn(),
        TextColumn("{task.completed:,}/{task.total:,} " + unit),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        disable=disable,
        transient=True,
    )


def _on_cluster(address, logs, robot, config, validate_log, report, quiet, mapping):
    """The estimate (and validation) with the logs read and accumulated by Dask workers."""
    from ident.identification.distributed import (
        check_batch,
        connect,
        identify_on_cluster,
        validate_on_cluster,
    )

    check_batch(config)  # before starting or reaching a cluster
    with connect(address) as client:
        with _bar("tasks", quiet) as bar:
            task = bar.add_task("identify", total=2 * len(logs) - 1)  # logs, then merges
            estimate = identify_on_cluster(
                logs, robot, config, client=client, mappings=[mapping] * len(logs),
                progress=lambda done, total: bar.update(task, completed=done, total=total),
            )  # fmt: skip
        if validate_log is None:
            return estimate, None
        return validate_on_cluster(
            estimate, robot, validate_log, client=client, name=validate_log,
            keep_prediction=report is not None, mapping=mapping,
        )  # fmt: skip


def _estimator_options(
    method: str, gain: str | None, forgetting: float, process_noise: float
) -> dict:
    """The estimator options of the command line: ``--gain`` when given, ``--forgetting`` and
    ``--process-noise`` for the methods that take them."""
    from ident.identification import method_named

    takes = method_named(method).options
    options: dict = {}
    if gain is not None:
        options["gain"] = _floats(gain)
    for name, value in (("forgetting", forgetting), ("process_noise", process_noise)):
        if name in takes:
            options[name] = value
    return options
