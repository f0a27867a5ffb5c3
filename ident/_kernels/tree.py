"""The arrays the compiled kernels take: a robot's kinematic tree and a thread's workspace.

Both are named tuples, which numba passes and indexes in nopython mode like plain tuples (the
field names cost nothing at run time). :func:`pack_tree` is the one place that turns a
:class:`~ident.robot.Robot` into kernel arrays. No numba here (the compiled
:func:`~ident._kernels.kinematics.workspace` makes a :class:`Workspace`), so that packing a
tree for the ahead-of-time kernels (:mod:`ident._kernels.aot`) does not import it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from ident.robot import Robot


class KinematicTree(NamedTuple):
    """A robot as contiguous arrays, for ``n`` joints and ``k`` measured sensor axes.

    Attributes
    ----------
    parents : ndarray of int64, shape (n,)
        Parent joint of each joint, -1 for the root.
    prismatic : ndarray of bool, shape (n,)
    rot0 : ndarray, shape (n, 3, 3)
        Joint frame orientation in the parent link frame at ``q = 0``.
    trans0 : ndarray, shape (n, 3)
        Joint frame origin in the parent link frame, m.
    axes : ndarray, shape (n, 3)
        Unit joint axes in the joint frames.
    ancestors : ndarray of bool, shape (n, n)
        ``ancestors[j, i]``: joint j moves link i.
    a_root : ndarray, shape (6,)
        ``[-g; 0]``: the root's spatial acceleration that puts gravity on every link, m/s².
    sensor : ndarray, shape (k, 6)
        Root-frame wrench to the sensor reading (:attr:`Sensor.matrix`).
    """

    parents: NDArray[np.int64]
    prismatic: NDArray[np.bool_]
    rot0: NDArray[np.float64]
    trans0: NDArray[np.float64]
    axes: NDArray[np.float64]
    ancestors: NDArray[np.bool_]
    a_root: NDArray[np.float64]
    sensor: NDArray[np.float64]


def root_acceleration(gravity: ArrayLike) -> NDArray[np.float64]:
    """``[-g; 0]`` (6,) for a gravity vector ``g`` (3,), m/s²."""
    a_root = np.zeros(6)
    a_root[:3] = -np.asarray(gravity, dtype=np.float64)
    return a_root


def pack_tree(robot: Robot) -> KinematicTree:
    """The kernel arrays of ``robot``: C-contiguous, the dtypes the kernels were compiled for."""
    rot0, trans0, axes = robot.placements
    return KinematicTree(
        parents=np.ascontiguousarray(robot.parents, dtype=np.int64),
        prismatic=np.ascontiguousarray(robot.is_prismatic, dtype=np.bool_),
        rot0=np.ascontiguousarray(rot0, dtype=np.float64),
        trans0=np.ascontiguousarray(trans0, dtype=np.float64),
        axes=np.ascontiguousarray(axes, dtype=np.float64),
        ancestors=np.ascontiguousarray(robot.ancestors, dtype=np.bool_),
        a_root=root_acceleration(robot.gravity),
        sensor=np.ascontiguousarray(robot.sensor.matrix, dtype=np.float64),
    )


class Workspace(NamedTuple):
    """Scratch arrays of one thread for the per-sample kernels, ``n`` links.

    Attributes
    ----------
    rot_link, pos_link : ndarray, shape (n, 3, 3), (n, 3)
        Link orientations and origins in the root frame.
    rot_rel, trans_rel : ndarray, shape (n, 3, 3), (n, 3)
        Link orientations and origins in their parents' frames.
    v, v_r, a_r : ndarray, shape (n, 6)
        Link velocity, reference velocity and reference acceleration, link coordinates.
    blocks : ndarray, shape (n, 6, 10)
        Per-link wrench blocks (link frame, then root frame).
    scratch : ndarray, shape (6, 10)
        One scratch block.
    wrench : ndarray, shape (n, 6)
        Link wrenches of the RNEA.
    motion : ndarray, shape (n, 6)
        Joint motion subspaces in the root frame about its origin.
    """

    rot_link: NDArray[np.float64]
    pos_link: NDArray[np.float64]
    rot_rel: NDArray[np.float64]
    trans_rel: NDArray[np.float64]
    v: NDArray[np.float64]
    v_r: NDArray[np.float64]
    a_r: NDArray[np.float64]
    blocks: NDArray[np.float64]
    scratch: NDArray[np.float64]
    wrench: NDArray[np.float64]
    motion: NDArray[np.float64]
