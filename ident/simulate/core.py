"""``simulate``: closed-loop simulation of a robot, a controller and an online estimator."""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident._kernels.jit import canonical
from ident._kernels.kinematics import workspace
from ident._kernels.tree import pack_tree
from ident.baseparams import stacked_regressor
from ident.control import Controller, Parameterization, kernel_spec
from ident.errors import InputError, SimulationError
from ident.robot import Robot
from ident.simulate import _loop
from ident.simulate.estimator import (
    OnlineGradientLaw,
    OnlineLeastSquares,
    no_estimator_spec,
    state_size,
)
from ident.simulate.plant import Plant
from ident.simulate.sensors import SensorModel, sense

Array = NDArray[np.float64]
METHODS = ("rk4", "dop853")
ON_DIVERGENCE = ("raise", "stop")


@dataclass(frozen=True)
class SimulationConfig:
    """How a closed-loop run is integrated, sampled and sensed.

    Parameters
    ----------
    duration : float, optional
        s (default: the trajectory's).
    rate : float
        Output (sensor/log) rate, Hz.
    method : {"rk4", "dop853"}
        Sub-stepped RK4 (fast; steps bounded by the loop's fastest rate) or scipy's DOP853
        with ``rtol``/``atol`` (reference).
    safety : float
        RK4 sub-step ``h <= safety / rate_bound``. RK4 is stable up to ~2.78, but in the
        paper's VI-A the loop has a locally unstable phase (a positive eigenvalue of up to
        ~700 1/s near t = 1.25 s) that amplifies integration error, so accuracy needs
        ``safety <= 0.5`` there (0.1 % of DOP853 at rtol 1e-10; 1.0 gives ~20 % error).
    max_step : float, optional
        Upper bound of the RK4 step, s (default: one output interval).
    rtol, atol : float
        DOP853's tolerances.
    blowup : float
        A state entry beyond this magnitude counts as divergence.
    on_divergence : {"raise", "stop"}
        Raise :class:`SimulationError`, or return the run up to the divergence.
    sensors : SensorModel
        Sensor models of the returned log (default: ideal sensors at ``rate``).

    Raises
    ------
    InputError
        On an unknown method or divergence mode, or a non-positive rate, safety, step or
        duration.
    """

    duration: float | None = None
    rate: float = 1000.0
    method: str = "rk4"
    safety: float = 0.5
    max_step: float | None = None
    rtol: float = 1e-10
    atol: float = 1e-12
    blowup: float = 1e6
    on_divergence: str = "raise"
    sensors: SensorModel = field(default_factory=SensorModel)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.on_divergence not in ON_DIVERGENCE:
            raise InputError(f"on_divergence must be 'raise' or 'stop', got {self.on_divergence!r}")
        if not self.rate > 0 or not self.safety > 0:
            raise InputError(f"rate and safety must be > 0, got {self.rate!r}, {self.safety!r}")
        if self.max_step is not None and not self.max_step > 0:
            raise InputError(f"max_step must be > 0 s, got {self.max_step!r}")
        if self.duration is not None and not self.duration > 0:
            raise InputError(f"duration must be > 0 s, got {self.duration!r}")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """What a closed-loop run produced, sampled at the output rate.

    Attributes
    ----------
    time : ndarray, shape (N,)
        s.
    q, dq, ddq : ndarray, shape (N, n)
        Joint positions (rad), velocities (rad/s), accelerations (rad/s²) of the plant.
    q_d, dq_d, ddq_d : ndarray, shape (N, n)
        The desired trajectory.
    tau : ndarray, shape (N, n)
        Commanded joint torques (what the controller believes it applies), N·m.
    tau_applied : ndarray, shape (N, n)
        Torques that reached the links (torque constant and friction applied), N·m.
    wrench : ndarray, shape (N, 6)
        True wrench the robot exerts on its mount, root frame, N and N·m.
    wrench_sensor : ndarray, shape (N, k)
        The same on the sensor's measured axes, noise-free.
    estimates : ndarray, shape (N, b)
        Parameter estimates theta over time.
    prediction_error : ndarray, shape (N, rows)
        The prediction error driving the adaptation (wrench axes or joints); (N, 0) if none.
    true_values : ndarray, shape (b,)
        The true theta of the plant (base parameters of the true pi).
    parameterization : Parameterization
    rate : ndarray, shape (N,)
        Bound of the closed loop's fastest rate, 1/s (drives the sub-steps).
    robot : Robot
        The simulated robot.
    config : SimulationConfig
        How the run was integrated and sensed.
    substeps : int
        RK4 steps taken (0 for DOP853).
    diverged_at : float or None
        Time at which the state blew up (run stopped there), s.
    info : dict
        Method, rates, wall time, robot name.
    log : Log
        What the sensors of ``config.sensors`` saw (see
        :class:`~ident.simulate.sensors.SensorModel`), made once with the result.
    """

    time: Array
    q: Array
    dq: Array
    ddq: Array
    q_d: Array
    dq_d: Array
    ddq_d: Array
    tau: Array
    tau_applied: Array
    wrench: Array
    wrench_sensor: Array
    estimates: Array
    prediction_error: Array
    true_values: Array
    parameterization: Parameterization
    rate: Array
    robot: Robot
    config: SimulationConfig
    substeps: int = 0
    diverged_at: float | None = None
    info: dict = field(default_factory=dict)
    log: Any = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "log", sense(self, self.robot, self.config.sensors, rate=self.config.rate)
        )

    @property
    def states(self) -> Array:
        """``[q, dq, theta]`` per sample, (N, 2 n + b)."""
        return np.hstack([self.q, self.dq, self.estimates])

    @property
    def inputs(self) -> Array:
        """Commanded torques, (N, n)."""
        return self.tau

    @property
    def tracking_error(self) -> Array:
        """``q - q_d``, (N, n), rad."""
        return self.q - self.q_d

    def relative_errors(self) -> Array:
        """``|theta(t_end) - theta_true| / |theta_true|`` per parameter, (b,)."""
        true = self.true_values
        return np.abs(self.estimates[-1] - true) / np.where(np.abs(true) > 0, np.abs(true), 1.0)

    def at(self, t: float) -> Array:
        """Estimates at the output sample nearest to ``t``, (b,)."""
        return self.estimates[int(np.argmin(np.abs(self.time - t)))]


def as_plant(robot_or_plant: Robot | Plant) -> Plant:
    """A :class:`Plant` as given, or of a bare :class:`Robot` (nominal parameters, ideal)."""
    if isinstance(robot_or_plant, Plant):
        return robot_or_plant
    if isinstance(robot_or_plant, Robot):
        return Plant(robot_or_plant)
    raise InputError(f"expected a Robot or a Plant, got {type(robot_or_plant).__name__}")


def simulate(
    plant: Robot | Plant,
    controller: Controller,
    trajectory,
    param: Parameterization,
    *,
    estimator: OnlineGradientLaw | OnlineLeastSquares | None = None,
    theta0: ArrayLike | None = None,
    q0: ArrayLike | None = None,
    dq0: ArrayLike | None = None,
    config: SimulationConfig | None = None,
) -> SimulationResult:
    """Run the closed loop and sample it at ``config.rate``.

    Parameters
    ----------
    plant : Robot or Plant
        The simulated robot (a bare Robot: nominal parameters, no friction).
    controller : Controller
        From :mod:`ident.control`.
    trajectory : PiecewiseQuintic or FourierTrajectory
        Desired motion (from :mod:`ident.trajectory`).
    param : Parameterization
        What ``theta`` means (e.g. the wrench base parameters); known entries start at their
        true values and stay there.
    estimator : OnlineGradientLaw or OnlineLeastSquares, optional
        Online estimator feeding a non-adaptive controller's feedforward (Section IV-A; with
        computed torque and least squares, Ciliz and Narendra's scheme).
    theta0 : array_like, shape (b,), optional
        Initial estimates of the unknown entries (default 0, as in the paper).
    q0, dq0 : array_like, shape (n,), optional
        Initial state (default: the desired trajectory at t = 0).
    config : SimulationConfig, optional
        Duration, output rate, integrator, divergence handling and sensors (default:
        ``SimulationConfig()``).

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        If the trajectory, parameterization, estimator or initial state does not fit the robot.
    SimulationError
        If the loop diverges and ``config.on_divergence`` is ``"raise"``.
    """
    config = config or SimulationConfig()
    plant = as_plant(plant)
    robot = plant.robot
    duration = _duration(robot, controller, trajectory, estimator, config)
    true_theta = _true_values(plant, param)
    x0 = _initial_state(trajectory, param, true_theta, theta0, q0, dq0)
    loop = _loop_spec(plant, controller, trajectory, param, estimator)
    if state_size(loop.estimator):  # the least-squares law's P joins the state
        x0 = np.concatenate([x0, loop.estimator.gain.ravel()])
    n_out = int(np.floor(duration * config.rate + 1e-9)) + 1
    states = np.zeros((n_out, x0.shape[0]))
    auxs = np.zeros((n_out, loop.aux.size))
    wall = _time.perf_counter()
    done, substeps = _integrate(x0, n_out, config, loop, states, auxs)
    wall = _time.perf_counter() - wall
    dt = 1.0 / config.rate
    diverged_at = None
    if done < n_out:
        diverged_at = float(done * dt)
        if config.on_divergence == "raise":
            raise SimulationError(
                f"the closed loop diverged at t = {diverged_at:.3f} s (|state| > "
                f"{config.blowup:g} or non-finite); check the gains and the sign of the "
                "adaptation law"
            )
    info = {
        "method": config.method,
        "rate_hz": config.rate,
        "safety": config.safety,
        "max_step": config.max_step,
        "wall_s": wall,
        "robot": robot.name,
        "controller": type(controller).__name__,
        "duration_s": duration,
    }
    return SimulationResult(
        **_signals(
            states[:done], auxs[:done], loop, _prediction_rows(controller, estimator, loop), dt
        ),
        true_values=true_theta,
        parameterization=param,
        robot=robot,
        config=config,
        substeps=int(substeps),
        diverged_at=diverged_at,
        info=info,
    )


def _duration(robot: Robot, controller, trajectory, estimator, config: SimulationConfig) -> float:
    """The run's duration, s, once the trajectory and the laws are checked against the robot."""
    if getattr(trajectory, "n_joints", None) != robot.n_joints:
        raise InputError(
            f"trajectory has {getattr(trajectory, 'n_joints', None)} joints, robot "
            f"{robot.name!r} has {robot.n_joints}"
        )
    if controller.adaptive and estimator is not None:
        raise InputError("an adaptive controller adapts its own parameters: pass estimator=None")
    duration = float(trajectory.duration if config.duration is None else config.duration)
    if not duration > 0:
        raise InputError(f"duration must be > 0 s, got {duration!r}")
    return duration


def _initial_state(trajectory, param, true_theta, theta0, q0, dq0) -> Array:
    """``x0 = [q0, dq0, theta0]`` with the known entries of theta at their true values."""
    n, b = trajectory.n_joints, param.n
    theta = np.zeros(b) if theta0 is None else np.asarray(theta0, dtype=float).copy()
    if theta.shape != (b,):
        raise InputError(f"theta0 must have shape ({b},), got {theta.shape!r}")
    theta[param.known] = true_theta[param.known]
    qd0, dqd0, _ = trajectory.evaluate(np.array([0.0]))
    q_init = qd0[0] if q0 is None else np.asarray(q0, dtype=float)
    dq_init = dqd0[0] if dq0 is None else np.asarray(dq0, dtype=float)
    if q_init.shape != (n,) or dq_init.shape != (n,):
        raise InputError(f"q0 and dq0 must have shape ({n},)")
    return np.concatenate([q_init, dq_init, theta])


def _loop_spec(plant: Plant, controller, trajectory, param, estimator) -> _loop.LoopSpec:
    """Everything constant of the run, as the compiled loop takes it: every array a read-only
    C-contiguous view, so that any robot, trajectory and law give the loop the same type."""
    robot = plant.robot
    n = robot.n_joints
    tree = pack_tree(robot)
    spec = _loop.LoopSpec(
        n=n,
        b=param.n,
        tree=tree,
        pi_links=np.ascontiguousarray(np.asarray(plant.pi).reshape(n, 10)),
        plant=plant.kernel_spec(),
        trajectory=trajectory.kernel_spec(),
        control=kernel_spec(controller, robot, param),
        estimator=(
            estimator.kernel_spec(robot, param)
            if estimator is not None
            else no_estimator_spec(robot, param)
        ),
        aux=_loop.aux_layout(n, tree.sensor.shape[0]),
    )
    return canonical(spec)  # one numba type for every run: the loop is compiled once


def _integrate(x0, n_out: int, config: SimulationConfig, loop, states, auxs) -> tuple[int, int]:
    """Fill ``states`` and ``auxs``; returns the rows written and the RK4 steps taken."""
    dt = 1.0 / config.rate
    if config.method == "rk4":
        h_max = dt if config.max_step is None else min(dt, float(config.max_step))
        done, substeps = _loop.integrate(
            x0,
            0.0,
            dt,
            n_out,
            float(config.safety),
            h_max,
            float(config.blowup),
            loop,
            states,
            auxs,
        )
        return int(done), int(substeps)
    return _dop853(x0, dt, n_out, config.rtol, config.atol, config.blowup, loop, states, auxs), 0


def _prediction_rows(controller, estimator, loop) -> int:
    """Rows of the prediction error that drives the adaptation: sensor axes, joints or none."""
    k = loop.aux.k
    if controller.adaptive:
        prediction = getattr(controller, "prediction", None)
        return k if prediction == "wrench" else (loop.n if prediction == "torque" else 0)
    return k if estimator is not None else 0


def _signals(states: Array, auxs: Array, loop, rows: int, dt: float) -> dict[str, Array]:
    """The signals of a run from its states and ``aux`` rows (``_loop.AuxLayout``), every
    ``dt`` s."""
    n, lay = loop.n, loop.aux

    def take(start: int, width: int) -> Array:
        return auxs[:, start : start + width]

    return {
        "time": np.arange(states.shape[0]) * dt,
        "q": states[:, :n],
        "dq": states[:, n : 2 * n],
        "ddq": take(lay.ddq, n),
        "q_d": take(lay.q_d, n),
        "dq_d": take(lay.dq_d, n),
        "ddq_d": take(lay.ddq_d, n),
        "tau": take(lay.tau, n),
        "tau_applied": take(lay.tau_applied, n),
        "wrench": take(lay.wrench, 6),
        "wrench_sensor": take(lay.wrench_sensor, lay.k),
        "estimates": states[:, 2 * n : 2 * n + loop.b],
        "prediction_error": take(lay.eps, rows),
        "rate": auxs[:, lay.rate],
    }


def _true_values(plant: Plant, param: Parameterization) -> Array:
    """Base parameters of the plant's true pi in ``param``: least squares on random regressors."""
    robot = plant.robot
    rng = np.random.default_rng(12345)
    m = 200
    q = rng.uniform(-np.pi, np.pi, size=(m, robot.n_joints))
    lim = robot.position_limits
    finite = np.isfinite(lim).all(axis=1)
    q[:, finite] = rng.uniform(lim[finite, 0], lim[finite, 1], size=(m, int(finite.sum())))
    dq, ddq = rng.normal(size=(2, m, robot.n_joints))
    x = stacked_regressor(robot, param.model, q, dq, ddq)
    lhs = x @ param.matrix
    rhs = x @ (np.asarray(plant.pi) - param.offset)
    theta, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    resid = np.linalg.norm(lhs @ theta - rhs) / max(np.linalg.norm(rhs), 1e-300)
    if resid > 1e-8:
        raise InputError(
            f"the parameterization cannot represent the plant's parameters (relative residual "
            f"{resid:.2e}); build it with base_parameters for this robot and model"
        )
    return theta


def _dop853(x0, dt, n_out, rtol, atol, blowup, loop, states, auxs) -> int:
    from scipy.integrate import solve_ivp

    ws = workspace(loop.n)
    scratch = np.zeros(auxs.shape[1])

    def fun(t, x):
        return _loop.rhs(t, x, loop, ws, scratch)

    def blew(t, x):
        return blowup - np.max(np.abs(x))

    blew.terminal = True
    t_eval = np.arange(n_out) * dt
    sol = solve_ivp(
        fun,
        (0.0, t_eval[-1]),
        x0,
        method="DOP853",
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
        events=blew,
    )
    done = sol.y.shape[1]
    states[:done] = sol.y.T
    dx = np.empty(x0.shape[0])
    for i in range(done):
        _loop.evaluate(t_eval[i], states[i].copy(), loop, ws, dx, auxs[i], True)
    return done
