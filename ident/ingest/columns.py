"""Column maps: which column of a file holds which role, parsed once from the user's words.

A :class:`ColumnMap` names, for each role, the column (or field) that holds it:

- ``t``: the time column (default ``t``, ``time`` or ``timestamp``), in seconds times
  ``time_scale`` (``time_scale=1e-9`` for nanoseconds);
- ``q``, ``dq``, ``ddq``, ``tau``: a *pattern* per joint quantity, with ``{joint}`` for the
  joint name (``q={joint}_pos`` matches ``panda_joint1_pos``, ..., and the joints are named
  after the columns), or ``{i}`` / ``{j}`` for the 0- / 1-based joint index
  (``dq=actual_qd_{i}``; the joints are then the robot's, in its order);
- ``q_<joint>`` or ``q<k>`` (any quantity): one joint's column by name;
- ``name``: a per-joint pattern of columns holding the joint *names* in the first data row
  (``name=field.name{i}``, as ``rostopic echo -p`` writes them);
- ``fx`` .. ``tz``: the column of a wrench axis (``fx=force.x``; ``mx`` .. ``mz``, the
  moments, are other words for ``tx`` .. ``tz``: :data:`AXIS_ALIASES`); axes not named are
  looked for under their own names (then their aliases: a column ``Mz`` is ``tz``), and
  missing ones are not measured.

Quantities the map does not name are found under the default names: ``q_<joint>`` or
``q1 .. qn`` (and ``dq_``, ``ddq_``, ``tau_``). Names are matched without regard to case.

The map knows column *names* only, not how a file is parsed: :meth:`ColumnMap.resolve` takes
the header (and, for ``name``, the first data row) and returns :class:`ColumnRoles`, the
column indices of every role, which a reader then parses (:mod:`ident.ingest.csv`).

Examples
--------
>>> cmap = ColumnMap.parse("q={joint}_pos,dq={joint}_vel,tau={joint}_effort")
>>> roles = cmap.resolve(["t", "a_pos", "b_pos", "a_vel", "b_vel", "a_effort", "b_effort"])
>>> roles.names, roles.joint_columns("tau")
(('a', 'b'), [5, 6])
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from ident.errors import InputError, LogError, UnknownJointError
from ident.ingest.files import quote_list
from ident.ingest.log import WRENCH_AXES

JOINT_KINDS: tuple[str, ...] = ("q", "dq", "ddq", "tau")
"""Joint quantities: positions, velocities, accelerations, torques."""
TIME_NAMES: tuple[str, ...] = ("t", "time", "timestamp")
"""Default names of the time column."""
ROLES: tuple[str, ...] = ("t", "time_scale", "name", *JOINT_KINDS, *WRENCH_AXES)
"""The keys of a column map (besides the per-joint ``q_<joint>`` / ``q<k>`` keys)."""
PLACEHOLDERS: tuple[str, ...] = ("{joint}", "{i}", "{j}")
AXIS_ALIASES: Mapping[str, str] = MappingProxyType({"mx": "tx", "my": "ty", "mz": "tz"})
"""Other words for the wrench axes, as keys of a map and as column names (without regard to
case, as every name): the moments ``Mx``, ``My``, ``Mz`` of F/T sensor exports."""

COLUMN_MAPS: dict[str, str] = {
    "ur_rtde": "t=timestamp,q=actual_q_{i},dq=actual_qd_{i},ddq=target_qdd_{i}",
    "rostopic": (
        "t=%time,time_scale=1e-9,name=field.name{i},q=field.position{i},dq=field.velocity{i},"
        "tau=field.effort{i},fx=field.wrench.force.x,fy=field.wrench.force.y,"
        "fz=field.wrench.force.z,tx=field.wrench.torque.x,ty=field.wrench.torque.y,"
        "tz=field.wrench.torque.z"
    ),
}
"""Presets: UR RTDE recorder exports and ``rostopic echo -p`` style (ROS 1 / ROS 2) exports."""

_NUMBERED = re.compile(r"^(q|dq|ddq|tau)(\d+)$", re.IGNORECASE)
_NAMED = re.compile(r"^(q|dq|ddq|tau)_(.+)$", re.IGNORECASE)
_MAX_JOINTS = 10_000


def _words(text: str) -> dict[str, str]:
    """``"q={joint}_pos, fx=force.x"`` (or a JSON object) as ``{key: value}``."""
    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            data = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise InputError(f"columns: invalid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise InputError("columns: a JSON column map must be an object")
        return {str(k): str(v) for k, v in data.items()}
    if stripped in COLUMN_MAPS:
        return _words(COLUMN_MAPS[stripped])
    out: dict[str, str] = {}
    for item in stripped.split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise InputError(
                f"columns: expected ROLE=COLUMN items separated by commas (e.g. "
                f"'q={{joint}}_pos,dq={{joint}}_vel,fx=force.x') or a preset "
                f"({', '.join(COLUMN_MAPS)}), got {item.strip()!r}"
            )
        if key.strip() in out:
            raise InputError(f"columns: {key.strip()!r} is given twice")
        out[key.strip()] = value.strip()
    return out


def _placeholder(pattern: str) -> str | None:
    found = [p for p in PLACEHOLDERS if p in pattern]
    return found[0] if len(found) == 1 else None


def _regex(pattern: str) -> re.Pattern[str]:
    """The pattern as a whole-name regular expression; ``{joint}`` captures the joint name."""
    head, _, tail = pattern.partition("{joint}")
    return re.compile(f"^{re.escape(head)}(.+?){re.escape(tail)}$", re.IGNORECASE)


@dataclass(frozen=True)
class ColumnMap:
    """Which column holds which role; see the module documentation for the words.

    Parameters
    ----------
    time : str, optional
        Name of the time column (default: the first of :data:`TIME_NAMES` present).
    time_scale : float
        Seconds per unit of the time column.
    joints : mapping of str to str
        Quantity (``q``, ``dq``, ``ddq``, ``tau``) -> pattern with one of ``{joint}``,
        ``{i}``, ``{j}``.
    single : mapping of str to str
        ``q_<joint>`` / ``q<k>`` keys -> the column of that joint.
    names : str, optional
        Per-joint pattern of the columns that hold joint names in the first data row.
    axes : mapping of str to str
        Wrench axis -> column.
    strict : bool
        A column the map names must be in the file (False for the presets, which name where
        columns are when a file has them).
    """

    time: str | None = None
    time_scale: float = 1.0
    joints: Mapping[str, str] = field(default_factory=dict)
    single: Mapping[str, str] = field(default_factory=dict)
    names: str | None = None
    axes: Mapping[str, str] = field(default_factory=dict)
    strict: bool = True

    def __post_init__(self) -> None:
        if not (self.time_scale > 0 and self.time_scale < float("inf")):
            raise InputError(
                f"columns: time_scale must be a positive number, got {self.time_scale!r}"
            )
        for kind, pattern in self.joints.items():
            if kind not in JOINT_KINDS:
                raise InputError(
                    f"columns: unknown joint quantity {kind!r}; expected {JOINT_KINDS}"
                )
            self._check_pattern(kind, pattern)
        if self.names is not None:
            self._check_pattern("name", self.names, allow_joint=False)
        for axis in self.axes:
            if axis not in WRENCH_AXES:
                raise InputError(f"columns: unknown wrench axis {axis!r}; expected {WRENCH_AXES}")
        for name, value in (("joints", self.joints), ("single", self.single), ("axes", self.axes)):
            object.__setattr__(self, name, MappingProxyType(dict(value)))

    @staticmethod
    def _check_pattern(kind: str, pattern: str, allow_joint: bool = True) -> None:
        place = _placeholder(pattern)
        allowed = PLACEHOLDERS if allow_joint else ("{i}", "{j}")
        if place not in allowed:
            raise InputError(
                f"columns: the {kind} pattern {pattern!r} needs exactly one of "
                f"{', '.join(allowed)} (e.g. {kind}={{joint}}_{kind})"
            )
        if place == "{joint}" and pattern == "{joint}":
            raise InputError(
                f"columns: the {kind} pattern needs text besides {{joint}} (e.g. '{{joint}}_pos')"
            )

    @classmethod
    def parse(cls, value: str | Mapping[str, Any] | ColumnMap | None) -> ColumnMap:
        """The map from the user's words.

        Parameters
        ----------
        value : str, mapping, ColumnMap or None
            ``"q={joint}_pos,dq={joint}_vel,tau={joint}_effort,fx=force.x,t=time"``, a preset
            name (:data:`COLUMN_MAPS`), a JSON object or a mapping of the same keys, or None
            (the default names only).

        Raises
        ------
        InputError
            On an unknown key, a pattern without its placeholder, or a bad ``time_scale``.
        """
        if value is None:
            return cls()
        if isinstance(value, ColumnMap):
            return value
        strict = not (isinstance(value, str) and value.strip() in COLUMN_MAPS)
        if isinstance(value, str):
            words = _words(value)
        elif isinstance(value, Mapping):
            words = {str(k): str(v) for k, v in value.items()}
        else:
            raise InputError(f"columns must be text or a mapping, got {type(value).__name__}")
        joints, single, axes = {}, {}, {}
        time, scale, names = None, 1.0, None
        for key, text in words.items():
            if key == "t":
                time = text
            elif key == "time_scale":
                try:
                    scale = float(text)
                except ValueError:
                    raise InputError(
                        f"columns: time_scale must be a number, got {text!r}"
                    ) from None
            elif key == "name":
                names = text
            elif key in JOINT_KINDS:
                joints[key] = text
            elif key.lower() in WRENCH_AXES or key.lower() in AXIS_ALIASES:
                axis = AXIS_ALIASES.get(key.lower(), key.lower())
                if axis in axes:
                    raise InputError(f"columns: the {axis} axis is given twice ({key!r})")
                axes[axis] = text
            elif _NUMBERED.match(key) or _NAMED.match(key):
                single[key] = text
            else:
                raise InputError(
                    f"columns: unknown role {key!r}; expected one of {list(ROLES)} or "
                    "q_<joint> / q<k> for one joint's column"
                )
        return cls(time=time, time_scale=scale, joints=joints, single=single, names=names,
                   axes=axes, strict=strict)  # fmt: skip

    def without_wrench(self) -> ColumnMap:
        """The map of a file of joints only (the joints file of a pair)."""
        return dataclasses.replace(self, axes={})

    def without_joints(self) -> ColumnMap:
        """The map of a file of the wrench only (the wrench file of a pair)."""
        return dataclasses.replace(self, joints={}, single={}, names=None)

    @property
    def words(self) -> dict[str, str]:
        """The map as ``{role: column}`` words (what :meth:`parse` takes back)."""
        out: dict[str, str] = {}
        if self.time is not None:
            out["t"] = self.time
        if self.time_scale != 1.0:
            out["time_scale"] = repr(self.time_scale)
        if self.names is not None:
            out["name"] = self.names
        return {**out, **self.joints, **self.single, **self.axes}

    def __str__(self) -> str:
        return ",".join(f"{k}={v}" for k, v in self.words.items())

    def resolve(
        self,
        columns: Sequence[str],
        first_row: Callable[[], Sequence[str]] | None = None,
        *,
        joint_names: Sequence[str] | None = None,
    ) -> ColumnRoles:
        """Where each role is among ``columns`` (a file's header).

        Parameters
        ----------
        columns : sequence of str
            Column names in file order.
        first_row : callable, optional
            Returns the first data row as text (for the ``name`` pattern).
        joint_names : sequence of str, optional
            The robot's joints: named columns of other joints (a gripper's fingers) are left
            out. Without it every joint the columns name is taken.

        Raises
        ------
        LogError
            When a column the map names is not in ``columns``, or a named pattern matches none.
        """
        return _Resolver(self, list(columns), first_row, joint_names).roles()


@dataclass(frozen=True)
class ColumnRoles:
    """The column indices of every role in one file's header (see :meth:`ColumnMap.resolve`).

    Attributes
    ----------
    columns : tuple of str
        The header.
    time : int or None
        Index of the time column.
    time_scale : float
    joints : mapping of str to list of (str, int)
        Quantity -> ``(joint key, column)`` in file order; the key is the joint name, or a
        1-based number for numbered columns.
    axes : tuple of (str, int)
        ``(axis, column)`` in :data:`~ident.ingest.log.WRENCH_AXES` order.
    names_from_file : tuple of str, optional
        Joint names read from the first data row (the ``name`` pattern).
    """

    columns: tuple[str, ...]
    time: int | None
    time_scale: float
    joints: Mapping[str, tuple[tuple[str, int], ...]]
    axes: tuple[tuple[str, int], ...]
    names_from_file: tuple[str, ...] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names (numbered joints as ``"1" .. "n"``) in the order of the q columns."""
        q = self.joints.get("q", ())
        keys = [k for k, _ in q]
        if keys and all(k.isdigit() for k in keys):
            keys = sorted(keys, key=int)
        return tuple(keys)

    @property
    def numbered(self) -> bool:
        """Whether the joints are numbered (``q1``, ``actual_q_{i}``) rather than named."""
        names = self.names
        return bool(names) and all(k.isdigit() for k in names)

    def joint_columns(self, kind: str) -> list[int] | None:
        """Columns of quantity ``kind`` in the order of :attr:`names` (None if absent)."""
        cols = self.joints.get(kind)
        if not cols:
            return None
        by_key = dict(cols)
        return [by_key[k] for k in self.names]

    def describe(self) -> dict[str, Any]:
        """Role -> column names, for ``ident inspect``: ``{"t": "time", "q": [...], "fx": ...}``."""
        out: dict[str, Any] = {"t": None if self.time is None else self.columns[self.time]}
        for kind in JOINT_KINDS:
            cols = self.joint_columns(kind)
            if cols is not None:
                out[kind] = [self.columns[c] for c in cols]
        for axis, c in self.axes:
            out[axis] = self.columns[c]
        return out


class _Resolver:
    """One resolution of a map on a header (the steps of :meth:`ColumnMap.resolve`)."""

    def __init__(self, cmap: ColumnMap, columns: list[str], first_row, joint_names) -> None:
        self.cmap, self.columns, self.first_row = cmap, columns, first_row
        self.index = {c.lower(): i for i, c in enumerate(columns)}
        self.wanted = None if joint_names is None else {str(j).lower(): str(j) for j in joint_names}

    def find(self, name: str) -> int | None:
        return self.index.get(name.lower())

    def missing(self, what: str) -> LogError:
        return LogError(f"the column map names {what}, the file has {quote_list(self.columns)}")

    def roles(self) -> ColumnRoles:
        cmap = self.cmap
        time = self.find(cmap.time) if cmap.time else self._default_time()
        if cmap.time and time is None:
            raise self.missing(f"the time column {cmap.time!r}")
        joints: dict[str, list[tuple[str, int]]] = {}
        for kind, pattern in cmap.joints.items():
            found = self._pattern(pattern)
            if not found and cmap.strict:
                raise self.missing(f"{kind}={pattern}, which matches no column")
            if found:
                joints[kind] = found
        taken = {c for cols in joints.values() for _, c in cols}
        for c, name in enumerate(self.columns):
            m = _NUMBERED.match(name) or _NAMED.match(name)
            if m and m.group(1).lower() not in cmap.joints and c not in taken:
                key = str(int(m.group(2))) if _NUMBERED.match(name) else m.group(2)
                joints.setdefault(m.group(1).lower(), []).append((key, c))
        for key, column in cmap.single.items():
            c = self.find(column)
            if c is None:
                raise self.missing(f"{key}={column}, no such column")
            m = _NUMBERED.match(key) or _NAMED.match(key)
            joints.setdefault(m.group(1).lower(), []).append((m.group(2), c))
        axes = []
        for axis in WRENCH_AXES:
            c = self.find(cmap.axes.get(axis, axis))
            if c is None and axis not in cmap.axes:  # a column named by an alias (Mz for tz)
                c = next((self.find(a) for a, to in AXIS_ALIASES.items() if to == axis), None)
            if c is None and axis in cmap.axes and cmap.strict:
                raise self.missing(f"{axis}={cmap.axes[axis]}, no such column")
            if c is not None:
                axes.append((axis, c))
        names = self._names_from_file()
        if self.wanted is not None:
            joints = self._robot_joints(joints)
        self._check_same_joints(joints)
        return ColumnRoles(
            columns=tuple(self.columns),
            time=time,
            time_scale=cmap.time_scale,
            joints=MappingProxyType({k: tuple(v) for k, v in joints.items()}),
            axes=tuple(axes),
            names_from_file=names,
        )

    def _robot_joints(self, joints):
        """Named joints restricted to the robot's, spelled as the robot spells them (numbered
        ones are the robot's already)."""
        out = {}
        for kind, cols in joints.items():
            kept = [(k if k.isdigit() else self.wanted[k.lower()], c) for k, c in cols
                    if k.isdigit() or k.lower() in self.wanted]  # fmt: skip
            if kept:
                out[kind] = kept
            elif kind in self.cmap.joints or kind == "q":
                how = f"{kind}={self.cmap.joints[kind]}" if kind in self.cmap.joints else "the file"
                raise UnknownJointError(
                    f"{how} names the joints {[k for k, _ in cols]}, none of the robot's "
                    f"{sorted(self.wanted.values())}"
                )
        return out

    def _default_time(self) -> int | None:
        return next((self.find(n) for n in TIME_NAMES if self.find(n) is not None), None)

    def _pattern(self, pattern: str) -> list[tuple[str, int]]:
        place = _placeholder(pattern)
        if place == "{joint}":
            regex = _regex(pattern)
            return [(m.group(1), c) for c, name in enumerate(self.columns)
                    if (m := regex.match(name))]  # fmt: skip
        found = []
        for i in range(_MAX_JOINTS):
            c = self.find(pattern.format(i=i, j=i + 1))
            if c is None:
                break
            found.append((str(i + 1), c))
        return found

    def _names_from_file(self) -> tuple[str, ...] | None:
        if self.cmap.names is None:
            return None
        cols = [c for _, c in self._pattern(self.cmap.names)]
        row = list(self.first_row()) if self.first_row is not None else []
        return tuple(row[c].strip() for c in cols if c < len(row))

    def _check_same_joints(self, joints: dict[str, list[tuple[str, int]]]) -> None:
        q = joints.get("q")
        if not q:
            return
        keys = sorted(k for k, _ in q)
        for kind, cols in joints.items():
            if sorted(k for k, _ in cols) != keys:
                raise LogError(
                    f"the {kind} columns {quote_list([self.columns[c] for _, c in cols])} do "
                    f"not match the q columns {quote_list([self.columns[c] for _, c in q])} "
                    "(one per joint, same joints)"
                )
        if all(k.isdigit() for k in keys):
            order = sorted(keys, key=int)
            if order != [str(i + 1) for i in range(len(order))]:
                raise LogError(
                    f"numbered joint columns must be q1..q{len(order)}, got "
                    f"{quote_list([self.columns[c] for _, c in q])}"
                )
