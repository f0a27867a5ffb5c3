"""Sensor models: what a run's encoders and base force/torque sensor report.

The closed loop itself runs on the true signals (the paper's setting: ideal measurements of
position, velocity, acceleration and base wrench); these models shape the :class:`Log` a run
returns, which is what identification sees:

- base wrench on the sensor's measured axes in the sensor frame, plus a constant bias and
  white Gaussian noise, sampled at ``wrench_rate``;
- encoders quantized to ``encoder_resolution``, sampled at ``joint_rate``;
- joint velocity measured (plus noise) or differentiated from the quantized positions
  (backward difference);
- the commanded torque (what the controller believes it applies) and the true acceleration.

The log has one time base, the joint stamps; the wrench is the latest wrench sample at each
joint stamp (sample-and-hold), and both rates go into the metadata.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ident.arrays import per_entry
from ident.errors import InputError

VELOCITY_MODES = ("measured", "differentiated")


@dataclass(frozen=True)
class SensorModel:
    """Sensor non-idealities (all default to ideal).

    Parameters
    ----------
    joint_rate, wrench_rate : float, optional
        Sample rates, Hz (default: the simulation's output rate); each must divide it.
    wrench_noise : float or array_like, shape (k,)
        Standard deviation of the wrench noise per measured axis, N or N·m.
    wrench_bias : float or array_like, shape (k,)
        Constant offset added to the reading, N or N·m.
    encoder_resolution : float
        Position quantum, rad (0: no quantization).
    velocity : {"measured", "differentiated"}
    velocity_noise : float
        Standard deviation of measured-velocity noise, rad/s.
    seed : int
        Seed of the noise.
    """

    joint_rate: float | None = None
    wrench_rate: float | None = None
    wrench_noise: ArrayLike | float = 0.0
    wrench_bias: ArrayLike | float = 0.0
    encoder_resolution: float = 0.0
    velocity: str = "measured"
    velocity_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.velocity not in VELOCITY_MODES:
            raise InputError(f"velocity must be one of {VELOCITY_MODES}, got {self.velocity!r}")
        if self.encoder_resolution < 0 or self.velocity_noise < 0:
            raise InputError("encoder_resolution and velocity_noise must be >= 0")
        if np.any(np.asarray(self.wrench_noise, dtype=float) < 0):
            raise InputError(f"wrench_noise must be >= 0, got {self.wrench_noise!r}")

    @property
    def ideal(self) -> bool:
        return (
            not np.any(self.wrench_noise)
            and not np.any(self.wrench_bias)
            and self.encoder_resolution == 0
            and self.velocity == "measured"
            and self.velocity_noise == 0
        )


def _decimation(rate: float, sub: float | None, what: str) -> int:
    if sub is None:
        return 1
    ratio = rate / float(sub)
    m = round(ratio)
    if m < 1 or abs(ratio - m) > 1e-9 * ratio:
        raise InputError(
            f"{what} {sub!r} Hz must divide the simulation rate {rate!r} Hz (an integer ratio)"
        )
    return m


def _sampled(result, robot, model: SensorModel, rate: float):
    """Joint samples at the joint rate and wrench samples at the wrench rate, with noise."""
    rng = np.random.default_rng(model.seed)
    mj = _decimation(rate, model.joint_rate, "joint_rate")
    mw = _decimation(rate, model.wrench_rate, "wrench_rate")
    n_all = result.time.shape[0]
    k = result.wrench_sensor.shape[1]
    w_idx = np.arange(0, n_all, mw)
    wrench = result.wrench_sensor[w_idx] + per_entry(model.wrench_bias, k, "wrench_bias")
    noise = per_entry(model.wrench_noise, k, "wrench_noise")
    if np.any(noise):
        wrench = wrench + rng.normal(size=wrench.shape) * noise
    j_idx = np.arange(0, n_all, mj)
    t = result.time[j_idx]
    q = result.q[j_idx].copy()
    if model.encoder_resolution > 0:
        q = np.round(q / model.encoder_resolution) * model.encoder_resolution
    if model.velocity == "measured":
        dq = result.dq[j_idx].copy()
        if model.velocity_noise > 0:
            dq += rng.normal(size=dq.shape) * model.velocity_noise
    else:
        dq = np.zeros_like(q)
        if q.shape[0] > 1:
            dq[1:] = np.diff(q, axis=0) / np.diff(t)[:, None]
            dq[0] = result.dq[0]
    return mj, mw, j_idx, w_idx, t, q, dq, wrench, noise


def sense_streams(result, robot, model: SensorModel, *, rate: float):
    """The joint and wrench streams at their own rates (for two-stream MCAP or CSV pairs).

    Returns
    -------
    joints : ident.ingest.align.JointStream
    wrench : ident.ingest.align.WrenchStream
    """
    from ident.ingest.align import JointStream, WrenchStream

    _, _, j_idx, w_idx, t, q, dq, wrench, _ = _sampled(result, robot, model, rate)
    joints = JointStream(
        t=t,
        q=q,
        dq=dq,
        ddq=result.ddq[j_idx].copy(),
        tau=result.tau[j_idx].copy(),
        names=robot.joint_names,
        source="ident.simulate:joints",
    )
    return joints, WrenchStream(
        t=result.time[w_idx].copy(),
        values=wrench,
        axes=robot.sensor.axes,
        source="ident.simulate:wrench",
    )


def sense(result, robot, model: SensorModel, *, rate: float):
    """The :class:`~ident.ingest.log.Log` the sensors of ``model`` record from ``result``."""
    from ident.ingest.log import Log

    mj, mw, j_idx, w_idx, t, q, dq, wrench, noise = _sampled(result, robot, model, rate)
    k = wrench.shape[1]
    n_all = result.time.shape[0]
    held = wrench[np.minimum(np.arange(n_all) // mw, len(w_idx) - 1)]
    meta = {
        "source": "ident.simulate",
        "robot": robot.name,
        "controller": result.info.get("controller"),
        "simulation_rate_hz": rate,
        "joint_rate_hz": rate / mj,
        "wrench_rate_hz": rate / mw,
        "wrench_noise": noise.tolist(),
        "wrench_bias": per_entry(model.wrench_bias, k, "wrench_bias").tolist(),
        "encoder_resolution": model.encoder_resolution,
        "velocity": model.velocity,
        "ideal_sensors": model.ideal,
    }
    return Log(
        t=t,
        q=q,
        dq=dq,
        wrench=held[j_idx],
        joint_names=robot.joint_names,
        axes=robot.sensor.axes,
        ddq=result.ddq[j_idx].copy(),
        tau=result.tau[j_idx].copy(),
        metadata=meta,
    )
