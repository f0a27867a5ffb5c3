"""Joint-side parameters of the torque rows: friction and armature, parsed once.

The joint torques of a real robot carry more than the rigid-body dynamics. Per joint j::

    tau_j = (rigid body)_j + fv_j dq_j + fc_j s_j + fo_j + Ia_j ddq_j

- ``viscous`` (``fv<j>``, N·m·s/rad): ``dq_j``.
- ``coulomb`` (``fc<j>``, N·m): the shape ``s_j`` in [-1, 1]. ``coulomb`` or
  ``coulomb:tanh:EPS`` is the smooth ``tanh(dq_j / EPS)`` (EPS in rad/s, default
  :data:`TANH_EPS`); ``coulomb:dahl:XC`` is Dahl's displacement shape (Dahl 1968, exponent 1),
  ``ds/dq = (sgn(dq) - s) / XC``, integrated exactly per step,
  ``s_k = sg + (s_(k-1) - sg) exp(-|q_k - q_(k-1)| / XC)`` with ``sg = sgn(q_k - q_(k-1))``
  (XC in rad, default :data:`DAHL_XC`): the friction builds up over XC of travel after each
  reversal. It needs only q, carries ``s`` and the last q between chunks, and is the better
  shape on real joints (no velocity threshold, insensitive to stale samples).
- ``stribeck`` (``fs<j>``, N·m): the extra friction at low speed, the shape
  ``tanh(dq_j / EPS) exp(-(dq_j / VS)^2)`` (``stribeck:VS``, VS in rad/s, default
  :data:`STRIBECK_SPEED`; EPS of ``tanh``, :data:`TANH_EPS`): with ``coulomb``, the Stribeck
  curve ``(fc + fs exp(-(dq/VS)^2)) sgn(dq)`` of the breakaway torque ``fc + fs``.
- ``offset`` (``fo<j>``, N·m): 1.
- armature (``Ia<j>``, kg·m²): rotor inertia; ``Ia_j dq_j`` joins the momentum ``P``
  (``Ia_j ddq_j`` in the acceleration form).

The base wrench does not see any of them (they are internal to the joints).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ident._kernels.aot import kernel
from ident.errors import InputError
from ident.identification.words import (
    DAHL_XC,
    FRICTION_TERMS,
    NO_FRICTION,
    STRIBECK_SPEED,
    TANH_EPS,
)
from ident.regressors import joint_torque
from ident.robot import Robot

Array = NDArray[np.float64]
Layout = tuple[tuple[int, str], ...]
"""The joint-side columns as ``(joint index, prefix or key)``, in order."""

_PREFIX = {"viscous": "fv", "coulomb": "fc", "stribeck": "fs", "offset": "fo"}


@dataclass(frozen=True)
class JointSide:
    """Which joint-side columns the torque rows carry.

    Parameters
    ----------
    terms : tuple of str
        Friction terms, a subset of :data:`FRICTION_TERMS` in that order.
    coulomb_shape : {"tanh", "dahl"}
    width : float
        ``eps`` (rad/s) of ``tanh`` or ``xc`` (rad) of ``dahl``.
    armature : bool
    stribeck_speed : float
        ``vs`` of ``stribeck``, rad/s.
    """

    terms: tuple[str, ...] = ()
    coulomb_shape: str = "tanh"
    width: float = TANH_EPS
    armature: bool = False
    stribeck_speed: float = STRIBECK_SPEED

    @classmethod
    def parse(cls, friction: str | None, armature: bool = False) -> JointSide:
        """From the words of ``--friction`` (e.g. ``viscous,coulomb:dahl:0.002,offset``; None or
        ``none``: no friction).

        Raises
        ------
        InputError
            On an unknown term, shape or a width that is not a positive number.
        """
        terms, shape, width, speed = [], "tanh", TANH_EPS, STRIBECK_SPEED
        if friction is not None and friction.strip().lower() == NO_FRICTION:
            friction = None
        for word in (friction or "").split(","):
            word = word.strip().lower()
            if not word:
                continue
            name, *rest = word.split(":")
            if name not in FRICTION_TERMS or (rest and name not in ("coulomb", "stribeck")):
                raise InputError(
                    f"friction terms are {', '.join(FRICTION_TERMS)} (coulomb:tanh:EPS or "
                    f"coulomb:dahl:XC for the shape, stribeck:VS for the speed), got {word!r}"
                )
            if name == "stribeck" and rest:
                speed = _positive_number(rest[0]) if len(rest) == 1 else float("nan")
                if not np.isfinite(speed):
                    raise InputError(f"stribeck speed must be a positive number, got {word!r}")
            elif rest:
                shape = rest[0]
                if shape not in ("tanh", "dahl") or len(rest) > 2:
                    raise InputError(f"coulomb shape must be tanh[:EPS] or dahl[:XC], got {word!r}")
                width = TANH_EPS if shape == "tanh" else DAHL_XC
                if len(rest) == 2:
                    try:
                        width = float(rest[1])
                    except ValueError:
                        width = float("nan")
                    if not width > 0 or not np.isfinite(width):
                        raise InputError(f"coulomb width must be a positive number, got {word!r}")
            if name not in terms:
                terms.append(name)
        ordered = tuple(t for t in FRICTION_TERMS if t in terms)
        return cls(ordered, shape, width, bool(armature), speed)

    @property
    def empty(self) -> bool:
        return not self.terms and not self.armature

    @property
    def per_joint(self) -> tuple[str, ...]:
        """Name prefixes of one joint's columns: ``fv``, ``fc``, ``fo``, ``Ia`` as selected."""
        return tuple(_PREFIX[t] for t in self.terms) + (("Ia",) if self.armature else ())

    def layout(
        self, robot: Robot, armature_joints: tuple[int, ...] | None = None
    ) -> tuple[tuple[int, str], ...]:
        """The columns as ``(joint index, prefix)``, joint by joint.

        An armature column that the rigid-body torque columns already span (``Ia1`` of a
        first joint about its link's z axis adds to that link's ``Izz``) is left out: it
        folds into a rigid-body base parameter. ``armature_joints``: those of
        :func:`identifiable_armature`, when known.
        """
        keep = ()
        if self.armature:
            keep = identifiable_armature(robot) if armature_joints is None else armature_joints
        return tuple((j, p) for j in range(robot.n_joints) for p in self.per_joint
                     if p != "Ia" or j in keep)  # fmt: skip

    def names(self, robot: Robot) -> tuple[str, ...]:
        """Column names, joint by joint: ``fv1, fc1, fo1, Ia1, fv2, ...``."""
        return tuple(f"{p}{j + 1}" for j, p in self.layout(robot))

    def columns(
        self, layout: Layout, q: Array, dq: Array, ddq: Array | None, state: DahlState | None
    ) -> tuple[Array, Array, DahlState | None]:
        """The columns of a chunk in ``layout`` (:meth:`layout`): :func:`joint_side_columns`."""
        return joint_side_columns(self, layout, q, dq, ddq, state)

    def key(self, prefix: str) -> str:
        """The key in :class:`ManySides` of this side's column ``prefix``: ``fc:SHAPE:WIDTH``
        for the Coulomb column, ``fs:VS`` for the Stribeck one, the prefix for the others."""
        if prefix == "fc":
            return f"fc:{self.coulomb_shape}:{self.width:g}"
        if prefix == "fs":
            return f"fs:{self.stribeck_speed:g}"
        return prefix

    def text(self) -> str | None:
        """The friction words back (for the Estimate's options)."""
        if not self.terms:
            return None
        words = {"coulomb": f"coulomb:{self.coulomb_shape}:{self.width:g}",
                 "stribeck": f"stribeck:{self.stribeck_speed:g}"}  # fmt: skip
        return ",".join(words.get(t, t) for t in self.terms)


@dataclass(frozen=True)
class DahlState:
    """Dahl shape state between chunks: the last positions and shapes, each (n,)."""

    q: Array
    s: Array


def dahl_shape(q: Array, dq: Array, xc: float, state: DahlState | None) -> tuple[Array, DahlState]:
    """Dahl Coulomb shape ``s`` (N, n) of a chunk; starts at ``sgn(dq_0)`` without state."""
    n = q.shape[0]
    out = np.empty(q.shape)
    if n == 0:
        return out, state
    if state is None:
        state = DahlState(q[0].copy(), np.sign(dq[0]))
    prev_q, s = state.q, np.array(state.s, dtype=np.float64)
    steps = np.diff(np.concatenate([prev_q[None, :], q]), axis=0)
    kernel("dahl_kernel")(np.ascontiguousarray(steps, dtype=np.float64), float(xc), s, out)
    return out, DahlState(q[-1].copy(), s)


def stribeck_shape(dq: Array, speed: float) -> Array:
    """The Stribeck column's shape ``tanh(dq / TANH_EPS) exp(-(dq / speed)^2)``, (N, n)."""
    return np.tanh(dq / TANH_EPS) * np.exp(-((dq / speed) ** 2))


def _positive_number(text: str) -> float:
    """``text`` as a finite number > 0, else NaN."""
    try:
        value = float(text)
    except ValueError:
        return float("nan")
    return value if value > 0 and np.isfinite(value) else float("nan")


@lru_cache(maxsize=16)
def identifiable_armature(robot: Robot, n_samples: int = 40) -> tuple[int, ...]:
    """Joints whose armature column is not in the span of the rigid-body torque columns.

    Checked on random states (fixed seed): the relative least-squares residual of the column
    ``ddq_j`` on row j against the standard torque regressor must exceed 1e-6. Kept per robot
    (robots are immutable and compared by identity): a run asks once per pass and segment.
    """
    rng = np.random.default_rng(0)
    n = robot.n_joints
    q = rng.uniform(-np.pi, np.pi, (n_samples, n))
    dq, ddq = rng.normal(size=(2, n_samples, n))
    y = joint_torque(robot, q, dq, ddq).reshape(n_samples * n, -1)
    keep = []
    for j in range(n):
        col = np.zeros((n_samples, n))
        col[:, j] = ddq[:, j]
        col = col.reshape(-1)
        coef, *_ = np.linalg.lstsq(y, col, rcond=None)
        if np.linalg.norm(y @ coef - col) > 1e-6 * np.linalg.norm(col):
            keep.append(j)
    return tuple(keep)


def joint_side_columns(
    side: JointSide,
    layout: tuple[tuple[int, str], ...],
    q: Array,
    dq: Array,
    ddq: Array | None,
    state: DahlState | None,
) -> tuple[Array, Array, DahlState | None]:
    """The joint-side columns of a chunk: those of :class:`ManySides` of ``side``'s one
    Coulomb shape and Stribeck speed, in ``side``'s layout.

    Returns
    -------
    p : ndarray, shape (N, n, e)
        Their momentum part (armature: ``dq_j``; with ``ddq`` given, ``ddq_j``: the
        acceleration form's column instead).
    b : ndarray, shape (N, n, e)
        Their other part (friction).
    state : DahlState or None
    """
    shapes = ((side.coulomb_shape, side.width),) if "coulomb" in side.terms else ()
    speeds = (side.stribeck_speed,) if "stribeck" in side.terms else ()
    keyed = tuple((j, side.key(prefix)) for j, prefix in layout)
    dahl = shapes and side.coulomb_shape == "dahl"
    states = {side.width: state} if dahl and state is not None else None
    p, b, states = ManySides(shapes, speeds).columns(keyed, q, dq, ddq, states)
    return p, b, states[side.width] if dahl else state


DahlStates = dict[float, DahlState]
"""Dahl shape states by ``xc`` (:class:`ManySides`)."""


@dataclass(frozen=True)
class ManySides:
    """The joint-side columns of several friction models at once, for model selection.

    Per joint: ``fv`` (viscous), ``fo`` (offset), one Coulomb column per shape of ``shapes``
    (key ``fc:tanh:EPS`` or ``fc:dahl:XC``), one Stribeck column per speed of ``speeds``
    (``fs:VS``) and ``Ia`` (armature, where identifiable). Every :class:`JointSide` whose
    Coulomb shape and Stribeck speed are among these is a subset of the columns
    (:meth:`indices`), so the rows of one pass hold them all.

    Parameters
    ----------
    shapes : tuple of (str, float)
        Coulomb shapes: ``("tanh", eps)`` rad/s or ``("dahl", xc)`` rad.
    speeds : tuple of float
        Stribeck speeds, rad/s.
    """

    shapes: tuple[tuple[str, float], ...]
    speeds: tuple[float, ...] = ()

    empty = False

    def keys(self) -> tuple[str, ...]:
        """One joint's column keys, in order."""
        coulomb = (f"fc:{s}:{w:g}" for s, w in self.shapes)
        return ("fv", "fo", *coulomb, *(f"fs:{v:g}" for v in self.speeds), "Ia")

    def layout(
        self, robot: Robot, armature_joints: tuple[int, ...] | None = None
    ) -> tuple[tuple[int, str], ...]:
        """The columns as ``(joint index, key)``, joint by joint (``Ia`` where identifiable:
        ``armature_joints``, default :func:`identifiable_armature`)."""
        keep = identifiable_armature(robot) if armature_joints is None else armature_joints
        return tuple((j, k) for j in range(robot.n_joints) for k in self.keys()
                     if k != "Ia" or j in keep)  # fmt: skip

    def indices(
        self, robot: Robot, side: JointSide, armature_joints: tuple[int, ...] | None = None
    ) -> tuple[int, ...]:
        """Where the columns of ``side`` (in its own order) are in :meth:`layout`."""
        keep = identifiable_armature(robot) if armature_joints is None else armature_joints
        where = {entry: i for i, entry in enumerate(self.layout(robot, keep))}
        return tuple(where[(j, side.key(p))] for j, p in side.layout(robot, keep))

    def columns(
        self, layout: Layout, q: Array, dq: Array, ddq: Array | None, state: DahlStates | None
    ) -> tuple[Array, Array, DahlStates]:
        """The columns of a chunk in ``layout``; ``state``: the Dahl states by ``xc``."""
        n, nj = q.shape
        p = np.zeros((n, nj, len(layout)))
        b = np.zeros((n, nj, len(layout)))
        state = dict(state or {})
        shape: dict[str, Array] = {}
        for kind, width in self.shapes:
            key = f"fc:{kind}:{width:g}"
            if kind == "dahl":
                shape[key], state[width] = dahl_shape(q, dq, width, state.get(width))
            else:
                shape[key] = np.tanh(dq / width)
        for speed in self.speeds:
            shape[f"fs:{speed:g}"] = stribeck_shape(dq, speed)
        for col, (j, key) in enumerate(layout):
            if key == "fv":
                b[:, j, col] = dq[:, j]
            elif key == "fo":
                b[:, j, col] = 1.0
            elif key == "Ia":
                p[:, j, col] = dq[:, j] if ddq is None else ddq[:, j]
            else:
                b[:, j, col] = shape[key][:, j]
        return p, b, state
