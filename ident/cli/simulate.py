"""``ident simulate`` and ``ident reproduce-paper``: closed-loop runs, logs, the paper's figures."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from ident.cli.app import app
from ident.errors import InputError

console = Console(stderr=True)


def _floats(text: str | None, what: str) -> list[float]:
    if not text:
        return []
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{what} must be comma-separated numbers, got {text!r}") from None


def _noise(text: str | None):
    """``wrench=STD[,STD..];encoder=RES;velocity=differentiated|measured;bias=B[,..]``."""
    from ident.simulate import SensorModel

    if not text:
        return SensorModel()
    opts: dict = {}
    for part in text.split(";"):
        if not part.strip():
            continue
        key, sep, value = part.partition("=")
        key = key.strip()
        if not sep:
            raise InputError(f"--noise item {part!r}: expected KEY=VALUE")
        if key == "wrench":
            vals = _floats(value, "--noise wrench")
            opts["wrench_noise"] = vals[0] if len(vals) == 1 else vals
        elif key == "bias":
            vals = _floats(value, "--noise bias")
            opts["wrench_bias"] = vals[0] if len(vals) == 1 else vals
        elif key == "encoder":
            opts["encoder_resolution"] = _floats(value, "--noise encoder")[0]
        elif key == "velocity":
            opts["velocity"] = value.strip()
        elif key == "seed":
            opts["seed"] = int(value)
        else:
            raise InputError(
                f"--noise key {key!r} unknown; expected wrench, bias, encoder, velocity, seed"
            )
    return SensorModel(**opts)


def _friction(text: str | None) -> dict:
    """``viscous=FV;coulomb=FC;kt=RATIO`` (scalars or per-joint comma lists)."""
    if not text:
        return {}
    out: dict = {}
    names = {"viscous": "viscous", "coulomb": "coulomb", "kt": "torque_constant"}
    for part in text.split(";"):
        if not part.strip():
            continue
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in names:
            raise InputError(f"--friction item {part!r}: expected viscous=, coulomb= or kt=")
        vals = _floats(value, f"--friction {key}")
        out[names[key.strip()]] = vals[0] if len(vals) == 1 else vals
    return out


@app.command("simulate")
def simulate_command(
    robot: str = typer.Option("planar3", help="planar3, a bundled URDF name, or a .urdf path."),
    experiment: str = typer.Option(
        "pdplus-online", help="pdplus-online | composite | excitation | computed-torque-ls"
    ),
    trajectory: Path = typer.Option(
        None,
        readable=False,
        help="Track this trajectory file of ident excite (traj.csv: t, q_, dq_, ddq_ per joint; "
        "or traj.yaml) instead of running --experiment.",
    ),
    controller: str = typer.Option(
        "pdplus",
        help="With --trajectory: pdplus | computed-torque (true model, no adaptation). "
        "computed-torque-ls: computed torque with online least squares on the base wrench "
        "(same as --experiment computed-torque-ls).",
    ),
    out: Path = typer.Option(..., readable=False, help="Log to write: run.csv or run.mcap."),
    duration: float = typer.Option(
        None, help="Seconds (default: 12 s, the paper's maneuver; the trajectory file's length)."
    ),
    rate: float = typer.Option(1000.0, help="Sensor/log rate, Hz."),
    noise: str = typer.Option(
        None, help="e.g. 'wrench=0.05;bias=0.1;encoder=1e-4;velocity=differentiated'."
    ),
    friction: str = typer.Option(None, help="e.g. 'viscous=0.1;coulomb=0.2;kt=0.95'."),
    seed: int = typer.Option(0, help="Seed of the Fourier excitation."),
    joint_rate: float = typer.Option(None, help="Encoder rate, Hz (default --rate)."),
    wrench_rate: float = typer.Option(None, help="Force/torque sensor rate, Hz (default --rate)."),
    postures: int = typer.Option(
        None,
        help="Instead of a run: a log of N static postures (random, inside the limits) for "
        "identify --model gravity.",
    ),
    hold: float = typer.Option(0.2, help="With --postures: seconds each posture is held."),
    move: float = typer.Option(
        0.0,
        help="With --postures: seconds of constant-velocity motion logged between postures "
        "(0: not logged, one segment per posture).",
    ),
    gravity: str = typer.Option(
        None, help="With --postures: gravity 'gx,gy,gz' m/s² in the root frame (a tilted base)."
    ),
) -> None:
    """Simulate a closed-loop run and write what the sensors saw (ideal unless --noise).

    With --trajectory the robot tracks the file's motion (q cubic Hermite with dq between the
    samples, ddq linear) with --controller; the log has the base wrench and joint torques.

    With different joint and wrench rates a .mcap gets one topic per sensor at its own rate;
    a .csv gets the joint stamps with the latest wrench sample held.
    """
    import numpy as np

    from ident.robot import load_robot
    from ident.simulate import Plant
    from ident.simulate.experiments import EXPERIMENTS, run_experiment

    if postures is not None:
        _postures(robot, out, postures, hold, move, rate, noise, seed, gravity)
        return
    if controller == "computed-torque-ls":
        if trajectory is not None:
            raise InputError(
                "--controller computed-torque-ls runs the paper's maneuver (planar3) or an "
                "optimized excitation: drop --trajectory"
            )
        experiment = controller
    elif trajectory is not None:
        _track(
            robot,
            trajectory,
            controller,
            out,
            duration,
            rate,
            noise,
            friction,
            joint_rate,
            wrench_rate,
        )
        return
    if experiment not in EXPERIMENTS:
        raise InputError(f"--experiment must be one of {EXPERIMENTS}, got {experiment!r}")
    if duration is not None and not duration > 0:
        raise InputError(f"--duration must be > 0 s, got {duration}")
    rob = load_robot(robot)
    plant = Plant(rob, **_friction(friction))
    sensors = _sensors(noise, joint_rate, wrench_rate)
    length = duration or 12.0
    with _spinner(f"simulating {experiment} on {rob.name} ({length:g} s)"):
        result = run_experiment(
            experiment, plant, duration=length, seed=seed, rate=rate, sensors=sensors
        )
        _write(result, out)
    true = result.true_values
    scale = float(np.linalg.norm(true)) or 1.0
    start = np.linalg.norm(result.estimates[0] - true) / scale
    end = np.linalg.norm(result.estimates[-1] - true) / scale
    typer.echo(
        f"wrote {out} ({result.log.n_samples} samples, {length:g} s, "
        f"{result.info['wall_s']:.2f} s wall); estimate error |theta - theta*| / |theta*|: "
        f"{100 * start:.3g} % at the start, {100 * end:.3g} % at the end"
    )


def _postures(robot, out, n, hold, move, rate, noise, seed, gravity) -> None:
    """``ident simulate --postures N``: a log of static postures (wrench and joint torques)."""
    from ident.ingest.dispatch import write_log
    from ident.robot import RobotMount, load_robot
    from ident.simulate.postures import PostureConfig, posture_log

    rob = load_robot(robot)
    sensors = _noise(noise)
    config = PostureConfig(n_postures=n, hold=hold, move=move, rate=rate, seed=seed,
                           wrench_noise=sensors.wrench_noise)  # fmt: skip
    g = None if gravity is None else RobotMount.parse(gravity=gravity).gravity
    log = posture_log(rob, config, gravity=g)
    write_log(log, out)
    typer.echo(
        f"wrote {out} ({n} postures of {hold:g} s, {log.n_samples} samples) under gravity "
        f"{log.metadata['gravity']} m/s²"
    )


def _spinner(description: str) -> Progress:
    """A spinner with elapsed time on the console while a simulation runs."""
    bar = Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    )
    bar.add_task(description, total=None)
    return bar


def _sensors(noise: str | None, joint_rate: float | None, wrench_rate: float | None):
    import dataclasses

    sensors = _noise(noise)
    if joint_rate is not None or wrench_rate is not None:
        sensors = dataclasses.replace(sensors, joint_rate=joint_rate, wrench_rate=wrench_rate)
    return sensors


def _track(
    robot: str,
    trajectory: Path,
    controller: str,
    out: Path,
    duration: float | None,
    rate: float,
    noise: str | None,
    friction: str | None,
    joint_rate: float | None,
    wrench_rate: float | None,
) -> None:
    """``ident simulate --trajectory``: track the file's motion and write the log."""
    import numpy as np

    from ident.ingest.trajectory_files import read_trajectory
    from ident.robot import load_robot
    from ident.simulate import Plant
    from ident.simulate.experiments import TRACKING_CONTROLLERS, tracking_run
    from ident.trajectory import SampledTrajectory

    if controller not in TRACKING_CONTROLLERS:
        raise InputError(f"--controller must be one of {TRACKING_CONTROLLERS}, got {controller!r}")
    if duration is not None and not duration > 0:
        raise InputError(f"--duration must be > 0 s, got {duration}")
    samples = read_trajectory(trajectory)  # q, dq, ddq as written (CSV or JointTrajectory YAML)
    rob = load_robot(robot)
    names = list(samples.joint_names)
    if sorted(names) != sorted(rob.joint_names):
        raise InputError(
            f"{trajectory}: joints {names} do not match robot {rob.name!r}'s "
            f"{list(rob.joint_names)}"
        )
    order = [names.index(name) for name in rob.joint_names]
    traj = SampledTrajectory(
        samples.t, samples.q[:, order], samples.dq[:, order], samples.ddq[:, order]
    )
    plant = Plant(rob, **_friction(friction))
    sensors = _sensors(noise, joint_rate, wrench_rate)
    length = duration or traj.duration
    with _spinner(f"tracking {trajectory.name} on {rob.name} ({length:g} s)"):
        result = tracking_run(
            plant, traj, controller=controller, duration=length, rate=rate, sensors=sensors
        )
        _write(result, out)
    err = np.abs(result.tracking_error)
    typer.echo(
        f"wrote {out} ({result.log.n_samples} samples, {length:g} s, "
        f"{result.info['wall_s']:.2f} s wall); {controller} tracking error: max |q - q_d| "
        f"{err.max():.3g}, rms {np.sqrt(np.mean(err**2)):.3g} (rad or m)"
    )


def _write(result, out: Path) -> None:
    """The run's log to ``out``; an .mcap with two sensor rates gets one topic per sensor."""
    from ident.ingest.dispatch import write_log

    sensors, rate = result.config.sensors, result.config.rate
    if (
        out.suffix.lower() == ".mcap"
        and (sensors.joint_rate or sensors.wrench_rate)
        and ((sensors.joint_rate or rate) != (sensors.wrench_rate or rate))
    ):
        from ident.ingest.mcap.write import write_mcap_streams
        from ident.simulate.sensors import sense_streams

        joints, wrench = sense_streams(result, result.robot, sensors, rate=rate)
        write_mcap_streams(out, joints, wrench)
    else:
        write_log(result.log, out)


@app.command("reproduce-paper")
def reproduce_paper(
    out: Path = typer.Option(
        ..., readable=False, help="Folder for fig2.png .. fig6.png and summary.json."
    ),
    excitation: bool = typer.Option(True, help="Also run the Fourier-excitation comparison."),
) -> None:
    """Both experiments of the paper's Section VI with its gains, and computed torque with online
    least squares on the base wrench (its [21]): figures and summary.json."""
    from ident.report.simulation import ctm_ls_figures, estimates_figure, paper_figures
    from ident.simulate.experiments import (
        ctm_least_squares,
        excitation_run,
        paper_vi_a,
        paper_vi_b,
        summary,
    )

    out.mkdir(parents=True, exist_ok=True)
    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task("VI-A: PD+ with online estimation", total=None)
        vi_a = paper_vi_a(safety=0.5)
        bar.update(task, description="VI-B: composite adaptive")
        vi_b = paper_vi_b(safety=0.5)
        bar.update(task, description="computed torque + online least squares")
        ctm = ctm_least_squares(safety=0.5)
        exc = None
        if excitation:
            bar.update(task, description="Fourier excitation with the VI-A gains")
            exc = excitation_run(safety=0.5)
        bar.update(task, description="figures")
        paths = paper_figures(vi_a, vi_b, out)
        paths.extend(ctm_ls_figures(ctm, out))
        if exc is not None:
            paths.append(
                estimates_figure(
                    exc,
                    out / "excitation_estimates.png",
                    "Fourier excitation (PD+ online): estimates vs actual",
                )
            )
    data = summary(vi_a, vi_b, exc, ctm)
    (out / "summary.json").write_text(json.dumps(data, indent=1, default=float))
    a = data["VI_A_pdplus_online"]
    b = data["VI_B_composite"]
    typer.echo(
        f"VI-A max relative error at 12 s: {100 * max(a['relative_error']):.2f} %; "
        f"weakest directions eigenvalues {a['gramian_eigenvalues'][0]:.3g}, "
        f"{a['gramian_eigenvalues'][1]:.3g}"
    )
    typer.echo(f"VI-B max relative error at 12 s: {100 * max(b['relative_error']):.4f} %")
    c = data["computed_torque_online_ls"]
    legs = c["tracking_rms_rad_per_leg"]
    typer.echo(
        f"computed torque + online LS max relative error at 12 s: "
        f"{100 * max(c['relative_error']):.3f} %; tracking RMS {max(legs[0]):.3g} rad in the "
        f"first 3 s, {max(legs[-1]):.3g} rad in the last"
    )
    typer.echo(f"wrote {', '.join(p.name for p in paths)} and summary.json to {out}")
