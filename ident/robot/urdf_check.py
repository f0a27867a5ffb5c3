"""A fast check of a URDF before Pinocchio sees it: size, XML nesting, joint count, and the
physics of every ``<inertial>``.

Pinocchio's parser recurses once per joint of a chain: a URDF of about 4000 joints overflows
its stack (the process dies with SIGSEGV) and 3000 take 30 s. This module reads the XML with
the standard library's expat parser (linear, no recursion, no entity expansion: a DTD with an
internal subset is refused) and enforces :class:`~ident.limits.ReadLimits`' ``max_urdf_bytes``,
``max_xml_depth`` and ``max_joints`` before any of it reaches Pinocchio.

It also checks each link's inertial values, which Pinocchio accepts whatever they are (or
silently drops): masses and inertias must be finite numbers and masses non-negative, always;
with ``strict_inertials`` every link must also be physical in the sense of
:func:`ident.robot.inertials.urdf_inertial_problems` (mass > 0, inertia positive semidefinite
within the triangle inequality). The strict check is off by default because many published
URDFs break it (a quarter of example-robot-data's, and the classic PUMA 560 table, which
gives link 1 only ``Izz``); the service applies it to uploads.
"""

from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass
from xml.parsers import expat

from ident.errors import RobotError
from ident.limits import ReadLimits, limits_or_default

_FEED_BYTES = 1 << 16
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass
class UrdfFacts:
    """What the check found in a URDF."""

    name: str = ""
    joints: int = 0
    links: int = 0
    depth: int = 0


class _Scanner:
    def __init__(self, where: str, limits: ReadLimits) -> None:
        self.where = where
        self.limits = limits
        self.facts = UrdfFacts()
        self.path: list[str] = []
        self.link: str | None = None
        self.mass: float | None = None

    def fail(self, what: str) -> RobotError:
        return RobotError(f"URDF file {self.where}: {what}")

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        self.path.append(tag)
        depth = len(self.path)
        if tag.startswith("xacro:"):  # macros Pinocchio's parser would not expand
            raise self.fail(
                f"a xacro file (<{tag[:50]}>), not a URDF: expand it first with `xacro "
                f"{self.where.strip(chr(39))} > robot.urdf` and give robot.urdf"
            )
        if depth > self.limits.max_xml_depth:
            raise self.fail(
                f"elements nested deeper than {self.limits.max_xml_depth} (max_xml_depth)"
            )
        self.facts.depth = max(self.facts.depth, depth)
        if depth == 1:
            if tag != "robot":
                raise self.fail(f"the root element is <{tag[:50]}>, expected <robot>")
            self.facts.name = attrs.get("name", "")[:200]
        elif depth == 2 and tag == "joint":
            self.facts.joints += 1
            if self.facts.joints > self.limits.max_joints:
                raise self.fail(f"more than {self.limits.max_joints} joints (max_joints)")
        elif depth == 2 and tag == "link":
            self.facts.links += 1
            if self.facts.links > 2 * self.limits.max_joints + 2:
                raise self.fail(
                    f"more than {2 * self.limits.max_joints + 2} links (a tree of at most "
                    f"max_joints = {self.limits.max_joints} joints has one link more)"
                )
            self.link = attrs.get("name", "")[:200]
            self.mass = None
        elif self.path[-3:-1] == ["link", "inertial"] and depth == 4:
            if tag == "mass":
                self.mass = self.number(attrs, "value", "mass")
            elif tag == "inertia":
                for key in _INERTIA_KEYS:
                    self.number(attrs, key, "inertia")

    def end(self, tag: str) -> None:
        self.path.pop()
        if tag == "inertial" and self.path == ["robot", "link"]:
            if self.mass is not None and self.mass < 0:
                raise self.fail(f"link {self.link!r} has a negative mass {self.mass!r} kg")

    def number(self, attrs: dict[str, str], key: str, what: str) -> float:
        text = attrs.get(key, "0" if what == "inertia" else "")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise self.fail(
                f"link {self.link!r}: {what} {key}={text[:50]!r} is not a finite number"
            )
        return value


def check_urdf(
    data: bytes, where: str, limits: ReadLimits | None = None, *, strict_inertials: bool = False
) -> UrdfFacts:
    """Check URDF bytes before they are parsed by Pinocchio.

    Parameters
    ----------
    data : bytes
        The file's contents.
    where : str
        How messages name the file.
    limits : ReadLimits, optional
        ``max_urdf_bytes``, ``max_xml_depth``, ``max_joints`` (default
        :data:`~ident.limits.DEFAULT_LIMITS`).
    strict_inertials : bool
        Also refuse non-physical inertials (see the module documentation).

    Returns
    -------
    UrdfFacts
        The robot name, joint and link counts and the nesting depth.

    Raises
    ------
    RobotError
        If the data exceed a limit, are not well-formed XML, declare a DTD with an internal
        subset, have another root than ``<robot>``, hold a non-finite inertial value or a
        negative mass, or (``strict_inertials``) non-physical inertials.
    """
    limits = limits_or_default(limits)
    if len(data) > limits.max_urdf_bytes:
        raise RobotError(
            f"URDF file {where}: {len(data)} bytes, more than the limit of {limits.max_urdf_bytes} "
            "(max_urdf_bytes)"
        )
    scanner = _Scanner(where, limits)
    parser = expat.ParserCreate()
    parser.StartElementHandler = scanner.start
    parser.EndElementHandler = scanner.end

    def doctype(name, system_id, public_id, has_internal_subset):
        if has_internal_subset:
            raise scanner.fail("a DTD with an internal subset (entities) is not accepted")

    def entity(*args):
        raise scanner.fail("entity declarations are not accepted")

    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    try:
        for i in range(0, len(data), _FEED_BYTES):
            parser.Parse(data[i : i + _FEED_BYTES], False)
        parser.Parse(b"", True)
    except expat.ExpatError as exc:
        reason = expat.errors.messages[exc.code]
        raise RobotError(
            f"URDF file {where} does not parse: not well-formed XML ({reason}, line {exc.lineno})"
        ) from None
    if scanner.facts.depth == 0:
        raise RobotError(f"URDF file {where} does not parse: it is empty")
    if strict_inertials:
        from ident.robot.inertials import urdf_inertial_problems  # (ElementTree: checked input)

        problems = urdf_inertial_problems(data)
        if problems:
            more = f" (and {len(problems) - 3} more links)" if len(problems) > 3 else ""
            raise scanner.fail("the inertials are not physical: " + "; ".join(problems[:3]) + more)
    return scanner.facts


def read_urdf_bytes(
    path: str | os.PathLike, limits: ReadLimits | None = None, where: str | None = None
) -> bytes:
    """The bytes of a URDF file: a regular file of at most ``max_urdf_bytes`` (``where``
    names it in messages; default its name)."""
    limits = limits_or_default(limits)
    where = where or repr(os.path.basename(os.fspath(path)))
    try:
        info = os.stat(path)
    except OSError:
        raise RobotError(f"URDF file {where} does not exist") from None
    if not stat.S_ISREG(info.st_mode):
        raise RobotError(f"URDF file {where} is not a regular file")
    if info.st_size > limits.max_urdf_bytes:
        raise RobotError(
            f"URDF file {where}: {info.st_size} bytes, more than the limit of "
            f"{limits.max_urdf_bytes} (max_urdf_bytes)"
        )
    try:
        with open(path, "rb") as fh:
            return fh.read(limits.max_urdf_bytes + 1)
    except OSError as exc:
        raise RobotError(f"URDF file {where} cannot be read ({exc.strerror or exc})") from None
