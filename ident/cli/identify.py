"""``ident identify``: base parameters (and optionally consistent standard ones) from logs."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from ident.cli import mapping as opts
from ident.cli.app import app, read_text_file
from ident.cli.options import table_argument, table_option
from ident.errors import InputError, ParameterError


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
    logs: list[str] = table_argument("logs"),
    robot: str = table_option("robot"),
    method: str = table_option("method"),
    filter: str | None = table_option("filter"),
    zero_phase: bool = table_option("zero_phase"),
    model: str = table_option("model"),
    static_threshold: float = table_option("static_threshold"),
    log_gravity: list[str] = table_option("log_gravity"),
    bias: bool = table_option("bias"),
    friction: str | None = table_option("friction"),
    armature: bool | None = table_option("armature"),
    resample: str = table_option("resample"),
    select: str = table_option("select"),
    max_gap: float | None = table_option("max_gap"),
    known: list[str] = table_option("known"),
    physical: bool = table_option("physical"),
    prior: str = table_option("prior", aliases={"urdf": "nominal"}),
    validate_log: str | None = table_option("validate"),
    out: Path = table_option("out", readable=False),
    report: Path | None = table_option("report", readable=False),
    trim: float | None = table_option("trim"),
    gain: str | None = table_option("gain"),
    forgetting: float = table_option("forgetting"),
    process_noise: float = table_option("process_noise"),
    true_params: str = table_option("true_params"),
    quiet: bool = table_option("quiet"),
    columns: opts.Columns = None,
    joint_topic: opts.JointTopic = None,
    wrench_topic: opts.WrenchTopic = None,
    time_source: opts.TimeSource = "header",
    sensor: opts.SensorFile = None,
    sensor_frame: opts.SensorFrame = None,
    gravity: opts.Gravity = None,
    cluster: str | None = table_option("cluster"),
    wrench: list[str] = typer.Option(
        [],
        "--wrench",
        help="The wrench CSV of each joints CSV in LOGS, in their order (the two-file layout: "
        "joints and wrench with their own stamps; the wrench interpolated onto the joints'); "
        "once per log.",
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
    sources = _sources(logs, wrench, cluster)
    config = IdentifyConfig(
        method=method,
        spec=spec,
        known=parse_known(known),
        physical=physical,
        prior=nominal_or_raise(rob) if prior == "nominal" else None,
        options=_estimator_options(method, gain, forgetting, process_noise),
        robot_spec=robot,
        true_params=nominal_or_raise(rob) if true_params == "nominal" else None,
        log_names=[_shown(source) for source in sources],
        log_gravity=_log_gravity(log_gravity, len(logs)),
        select=select,
    )
    if cluster is not None:
        estimate, validation = _on_cluster(
            cluster, logs, rob, config, validate_log, report, quiet, mapping
        )
    else:
        loaded = [mapping.read(path, robot=rob) for path in sources]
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
    from ident.identification.provenance import record_inputs

    mount = _mount_words(sensor, sensor_frame, gravity)
    estimate = record_inputs(estimate, mapping=mapping.words, mount=mount)
    first = (lambda: loaded[0]) if cluster is None else (lambda: mapping.read(logs[0], robot=rob))
    _write_outputs(estimate, validation, out, report, quiet, rob, first)


def _sources(logs: list[str], wrench: list[str], cluster: str | None) -> list:
    """The logs to read: the paths, or (joints, wrench) pairs with ``--wrench``."""
    if not wrench:
        return list(logs)
    if len(wrench) != len(logs):
        raise InputError(
            f"--wrench is given {len(wrench)} times for {len(logs)} logs: give the wrench CSV of "
            "every joints CSV, in the logs' order"
        )
    if cluster is not None:
        raise InputError("--wrench (two-file logs) is not available with --cluster")
    return list(zip(logs, wrench, strict=True))


def _shown(source) -> str:
    """A log's name in the estimate: its path, or ``joints.csv+wrench.csv``."""
    return source if isinstance(source, str) else "+".join(source)


def _mount_words(sensor, sensor_frame, gravity) -> dict:
    """The mount options as given (the estimate records them next to the sensor used)."""
    from ident.robot import RobotMount, read_sensor_file

    words = None if sensor is None else read_sensor_file(sensor)
    return RobotMount.parse(sensor=words, sensor_frame=sensor_frame, gravity=gravity).words


def _write_outputs(
    estimate, validation, out: Path, report: Path | None, quiet: bool, robot, first_log
) -> None:
    """The estimate JSON (``--out -``: on stdout, the summary then on stderr), the report
    folder (``--report``; ``first_log()``: the fit's first log, shown without ``--validate``)
    and the summary (not ``--quiet``)."""
    to_stdout = str(out) == "-"
    if to_stdout:
        typer.echo(estimate.to_json())
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        estimate.to_json(out)
    if report is not None:
        from ident.report.identification import identification_report  # matplotlib: --report

        shown = validation is not None and validation.prediction is not None
        identification_report(estimate, robot, report, validation=validation,
                              fit_log=None if shown else first_log())  # fmt: skip
    if not quiet:
        from ident.report.summary import summary_text

        where = "standard output" if to_stdout else out
        typer.echo(summary_text(estimate, None if validation is None else validation.summary),
                   err=to_stdout)  # fmt: skip
        typer.echo(f"estimate written to {where}" + (f", report in {report}" if report else ""),
                   err=to_stdout)  # fmt: skip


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
