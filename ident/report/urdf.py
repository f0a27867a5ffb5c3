"""Identified standard parameters written back into a copy of the robot's URDF.

The standard parameters of moving link ``i`` are those of the body Pinocchio builds for joint
``i``: about the joint frame's origin, in its axes. In a URDF the joint frame is the frame of
the joint's child link, so the link's ``<inertial>`` gets the body's mass, its centre of mass
(``<origin xyz>``, ``rpy="0 0 0"``) and its inertia about the centre of mass in link axes.

Links attached to that child link by fixed joints are merged by Pinocchio into the same body
(their inertias summed about the joint frame), and the data identify only the sum: a
rewritten body goes whole into the child link, and the ``<inertial>`` of every merged link is
removed (the export states which). Links whose parameters the estimate leaves as they are in
the URDF (known parameters) are not touched.

A *payload estimate* (links ``1..n-1`` known as in the URDF, link ``n`` identified: see the
payload workflow) is written as a new link ``payload`` fixed to the link of the last joint
(or to a link merged into it), carrying the difference between the identified last body and
the URDF's; the robot's own links stay as they were.

The data fix only the identifiable combinations of the standard parameters (the base
parameters ``beta = A pi``); in the directions of the null space of ``A`` the solver's values are
arbitrary. By default (``prior="urdf"``) they are taken from the URDF: the exported ``pi`` is
the URDF's projected onto the solutions with the identified base parameters,
``pi = pi_s + N z`` with ``z`` the (unit-weighted) least-squares fit of ``pi_urdf - pi_s``
(``N`` a basis of the null space of ``A`` over the parameters not known), so ``A pi = A pi_s``
to rounding and every prediction of the estimate is unchanged. When that point is not
physically consistent, the consistent point of the null space nearest it is taken (a small
semidefinite program), and the export says so (:class:`~ident.report.prior_fill.PriorFill`;
:mod:`ident.report.prior_fill`). ``prior="none"`` keeps the solver's values.

Everything else in the file (kinematics, limits, meshes, comments, other tags) is kept.
Before returning, the written text is loaded with Pinocchio and its bodies are compared with
the parameters meant to be written.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ident.errors import InputError, ParameterError, RobotError
from ident.estimation.estimate import Estimate
from ident.params import PARAMS_PER_LINK, inertia_matrix, param_index, param_names
from ident.report.prior_fill import PriorFill, fill_from_prior, is_consistent

Array = NDArray[np.float64]

_SAME_TOL = 1e-12  # relative: parameters this close to the URDF's are "unchanged"
_CHECK_TOL = 1e-10  # relative: Pinocchio's reading of the written file vs what was meant
PRIORS: tuple[str, ...] = ("urdf", "none")
"""Where the unidentifiable directions come from: the URDF, or the solver (``none``)."""


@dataclass(frozen=True)
class LinkExport:
    """What happened to one moving body.

    Attributes
    ----------
    joint : str
        The moving joint.
    link : str
        The URDF link that carries it (the joint's child).
    merged : tuple of str
        Links fixed to it, which Pinocchio merges into the same body.
    action : {"unchanged", "rewritten", "payload"}
        ``rewritten``: the body went into ``link`` and the inertials of ``merged`` were removed;
        ``payload``: the difference went into the payload link.
    """

    joint: str
    link: str
    merged: tuple[str, ...]
    action: str


@dataclass(frozen=True)
class PayloadExport:
    """The payload link written for a payload estimate.

    Attributes
    ----------
    link, joint, parent : str
        The new link, its fixed joint, and the link it is fixed to.
    mass : float
        kg.
    com : ndarray, shape (3,)
        Centre of mass in the payload (= parent) frame, m.
    consistent : bool
        Whether the payload alone is physically consistent (positive semidefinite
        pseudo-inertia); the identified body as a whole always is.
    """

    link: str
    joint: str
    parent: str
    mass: float
    com: Array
    consistent: bool


@dataclass(frozen=True)
class UrdfExport:
    """A URDF text with identified inertials, and what was done to produce it.

    Attributes
    ----------
    text : str
        The new URDF.
    standard : ndarray, shape (10 n,)
        The standard parameters written (Pinocchio reproduces them from ``text``): the
        estimate's, with its known parameters at their known values exactly.
    links : tuple of LinkExport
        One per moving joint.
    payload : PayloadExport or None
    prior : PriorFill or None
        How the unidentifiable directions were filled (None: ``prior="none"``, the solver's).
    urdf_standard : ndarray, shape (10 n,) or None
        The URDF's own standard parameters (the bodies Pinocchio builds from it).
    """

    text: str
    standard: Array
    links: tuple[LinkExport, ...]
    payload: PayloadExport | None
    prior: PriorFill | None = None
    urdf_standard: Array | None = None

    def _mass(self, i: int) -> str:
        if self.urdf_standard is None:
            return ""
        k = PARAMS_PER_LINK * i
        written, urdf = float(self.standard[k]), float(self.urdf_standard[k])
        return f"; mass {written:.3f} kg (URDF {urdf:.3f} kg)"

    def summary_lines(self) -> list[str]:
        """Human-readable lines: which links were rewritten, merged, left, and the payload."""
        lines = [] if self.prior is None else [self.prior.summary_line()]
        for i, item in enumerate(self.links):
            if item.action == "rewritten":
                text = f"{item.link} ({item.joint}): identified body written{self._mass(i)}"
                if item.merged:
                    text += f"; merged links {', '.join(item.merged)}: inertials removed"
            elif item.action == "payload":
                text = f"{item.link} ({item.joint}): unchanged; the identified rest is the payload"
            else:
                text = f"{item.link} ({item.joint}): unchanged (as in the URDF)"
            lines.append(text)
        if self.payload is not None:
            p = self.payload
            com = ", ".join(f"{v:.4g}" for v in p.com)
            lines.append(
                f"payload: link {p.link!r} fixed to {p.parent!r} by {p.joint!r}, "
                f"{p.mass:.6g} kg at ({com}) m"
                + ("" if p.consistent else " (not physically consistent on its own)")
            )
        return lines


def _check_standard(estimate: Estimate, model: pin.Model) -> Array:
    if estimate.standard is None:
        raise InputError(
            "the estimate has no standard parameters: export-urdf needs a physically consistent "
            "estimate (identify with --physical)"
        )
    names = tuple(model.names[1:])
    if tuple(estimate.joint_names) != names:
        raise RobotError(
            f"the estimate is for joints {list(estimate.joint_names)}, the URDF has {list(names)}"
        )
    if estimate.standard.size != PARAMS_PER_LINK * len(names):
        raise InputError(
            f"the estimate has {estimate.standard.size} standard parameters, "
            f"expected {PARAMS_PER_LINK * len(names)}"
        )
    standard = np.array(estimate.standard, dtype=float)
    for name, value in estimate.known.items():
        try:
            standard[param_index(name, len(names))] = value
        except ParameterError:  # a known base parameter (betaN), not a standard one
            continue
    return standard


def _same(a: Array, b: Array) -> bool:
    return bool(np.all(np.abs(a - b) <= _SAME_TOL * max(np.abs(b).max(), 1e-300)))


def _mass_com_inertia(pi_link: Array, what: str) -> tuple[float, Array, Array]:
    """Mass, centre of mass and inertia about it (link axes) of one link's 10 parameters."""
    mass = float(pi_link[0])
    inertia = inertia_matrix(pi_link)
    if mass < 0:
        raise InputError(f"{what} has a negative mass {mass!r} kg")
    if mass == 0:
        if np.any(pi_link[1:4] != 0):
            raise InputError(f"{what} has no mass but a non-zero first moment")
        return 0.0, np.zeros(3), inertia
    com = pi_link[1:4] / mass
    return mass, com, inertia - mass * (com @ com * np.eye(3) - np.outer(com, com))


def _inertial_element(pi_link: Array, what: str, level: int) -> ET.Element:
    mass, com, inertia = _mass_com_inertia(pi_link, what)
    elem = ET.Element("inertial")
    ET.SubElement(elem, "origin", xyz=" ".join(repr(float(v)) for v in com), rpy="0 0 0")
    ET.SubElement(elem, "mass", value=repr(mass))
    keys = {
        "ixx": (0, 0),
        "ixy": (0, 1),
        "ixz": (0, 2),
        "iyy": (1, 1),
        "iyz": (1, 2),
        "izz": (2, 2),
    }
    ET.SubElement(elem, "inertia", {k: repr(float(inertia[ij])) for k, ij in keys.items()})
    ET.indent(elem, space="  ", level=level)
    return elem


def _set_inertial(link: ET.Element, new: ET.Element | None) -> None:
    """Replace (or, with ``None``, remove) a link's ``<inertial>``, in place."""
    old = link.find("inertial")
    if old is None:
        if new is not None:
            new.tail = link.text if len(link) else "\n  "
            link.text = "\n    "
            link.insert(0, new)
        return
    index = list(link).index(old)
    link.remove(old)
    if new is not None:
        new.tail = old.tail
        link.insert(index, new)
    elif len(link) == 0:
        link.text = None


def _bodies(model: pin.Model) -> list[list[str]]:
    """For each moving joint, the URDF links of its body: the child link, then merged ones."""
    out = []
    for jid in range(1, model.njoints):
        out.append(
            [f.name for f in model.frames if f.parentJoint == jid and f.type == pin.FrameType.BODY]
        )
    return out


def _payload_frame(model: pin.Model, jid: int, parent: str) -> pin.SE3:
    """Placement of link ``parent`` in the frame of joint ``jid`` (it must be fixed to it)."""
    for frame in model.frames:
        if frame.name == parent and frame.type == pin.FrameType.BODY:
            if frame.parentJoint != jid:
                raise RobotError(
                    f"payload parent {parent!r} is not fixed to the last moving joint "
                    f"{model.names[jid]!r}"
                )
            return frame.placement
    raise RobotError(f"the URDF has no link {parent!r}")


def _payload_in_frame(pi_link: Array, placement: pin.SE3) -> Array:
    """10 parameters about the joint frame re-expressed about a frame placed at ``placement``."""
    inertia = pin.Inertia.FromDynamicParameters(np.asarray(pi_link, dtype=float))
    return np.array(placement.actInv(inertia).toDynamicParameters())


@dataclass(frozen=True)
class PayloadOptions:
    """How a payload estimate is written.

    Parameters
    ----------
    enabled : bool or None
        ``None``: when the estimate is a payload estimate (every parameter of links
        ``1..n-1`` known, none of link ``n``); True: require it; False: never.
    link : str
        Name of the new link (its joint is ``<link>_joint``).
    parent : str, optional
        The link it is fixed to: the last joint's child link (default) or a link fixed to it.
    """

    enabled: bool | None = None
    link: str = "payload"
    parent: str | None = None


def _is_payload_estimate(estimate: Estimate, n: int) -> bool:
    """Every parameter of links 1..n-1 known, none of link n."""
    known = set(estimate.known)
    names = param_names(n)
    robot_known = all(name in known for name in names[: PARAMS_PER_LINK * (n - 1)])
    last_free = not any(name in known for name in names[PARAMS_PER_LINK * (n - 1) :])
    return n > 1 and robot_known and last_free


def export_urdf(
    estimate: Estimate,
    urdf: str | os.PathLike,
    *,
    payload: PayloadOptions | None = None,
    prior: str = "urdf",
) -> UrdfExport:
    """The URDF ``urdf`` with the estimate's standard parameters in its inertials.

    Parameters
    ----------
    estimate : Estimate
        A physically consistent estimate (made with ``--physical``: ``estimate.standard``).
    urdf : path-like
        The robot's URDF (the one the estimate's robot was loaded from).
    payload : PayloadOptions, optional
    prior : {"urdf", "none"}
        Fill the directions the data leave free from the URDF (see the module notes), or keep
        the solver's values.

    Returns
    -------
    UrdfExport

    Raises
    ------
    InputError
        If the estimate has no standard parameters, or they are not physically consistent.
    RobotError
        If the URDF does not parse or its joints are not the estimate's.
    """
    payload = payload or PayloadOptions()
    if prior not in PRIORS:
        raise InputError(f"prior must be one of {PRIORS}, got {prior!r}")
    path = Path(urdf)
    try:
        model = pin.buildModelFromUrdf(str(path))
        tree = ET.parse(path, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    except (OSError, ET.ParseError, RuntimeError, ValueError) as exc:
        raise RobotError(f"URDF file {str(path)!r} cannot be read: {exc}") from None
    standard = _check_standard(estimate, model)
    if not is_consistent(standard):
        raise InputError(
            "the estimate's standard parameters are not physically consistent (a pseudo-inertia "
            "is not positive semidefinite); identify with --physical"
        )
    n = model.njoints - 1
    nominal = np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, n + 1)])
    fill = None
    if prior == "urdf":
        standard, fill = fill_from_prior(estimate, standard, nominal)
    detected = _is_payload_estimate(estimate, n)
    if payload.enabled and not detected:
        raise InputError(
            "not a payload estimate: it needs every parameter of links 1..n-1 known (--known) "
            "and none of the last link's"
        )
    as_payload = detected if payload.enabled is None else payload.enabled
    root = tree.getroot()
    links_xml = {link.get("name"): link for link in root.findall("link")}
    report, bodies = [], _bodies(model)
    for i, names in enumerate(bodies):
        block = slice(PARAMS_PER_LINK * i, PARAMS_PER_LINK * (i + 1))
        joint, link = model.names[i + 1], names[0]
        if as_payload and i == n - 1:
            action = "payload"
        elif _same(standard[block], nominal[block]):
            action = "unchanged"
        else:
            action = "rewritten"
            _set_inertial(links_xml[link], _inertial_element(standard[block], f"link {link}", 2))
            for merged in names[1:]:
                _set_inertial(links_xml[merged], None)
        report.append(LinkExport(joint, link, tuple(names[1:]), action))
    payload_out = None
    if as_payload:
        payload_out = _add_payload(root, model, standard, nominal, payload, bodies[-1][0])
    _state_changes(root, report, payload_out)
    text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    _verify(text, standard)
    return UrdfExport(text, standard, tuple(report), payload_out, fill, nominal)


def _add_payload(
    root: ET.Element,
    model: pin.Model,
    standard: Array,
    nominal: Array,
    options: PayloadOptions,
    last_link: str,
) -> PayloadExport:
    names = {e.get("name") for e in root.iter() if e.tag in ("link", "joint")}
    joint_name = f"{options.link}_joint"
    for taken in (options.link, joint_name):
        if taken in names:
            raise RobotError(f"the URDF already has a link or joint {taken!r}; choose another name")
    parent = options.parent or last_link
    placement = _payload_frame(model, model.njoints - 1, parent)
    difference = standard[-PARAMS_PER_LINK:] - nominal[-PARAMS_PER_LINK:]
    if not difference[0] > 0:
        raise InputError(
            f"the identified last body is not heavier than the URDF's ({difference[0]:+.6g} kg): "
            "no payload to write; export without --payload"
        )
    local = _payload_in_frame(difference, placement)
    tail = root[-1].tail if len(root) else "\n"
    link = ET.Element("link", name=options.link)
    link.append(_inertial_element(local, "the payload", 2))
    link.text = "\n    "
    link[-1].tail = "\n  "
    joint = ET.Element("joint", name=joint_name, type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=options.link)
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.indent(joint, space="  ", level=1)
    if len(root):
        root[-1].tail = "\n  "
    link.tail = "\n  "
    joint.tail = tail
    root.append(link)
    root.append(joint)
    return PayloadExport(
        link=options.link,
        joint=joint_name,
        parent=parent,
        mass=float(local[0]),
        com=local[1:4] / local[0],
        consistent=is_consistent(local),
    )


def _state_changes(root: ET.Element, report: list[LinkExport], payload: PayloadExport | None):
    """A comment at the top of the robot element saying what the export changed."""
    parts = []
    for item in report:
        if item.action == "rewritten":
            merged = f" (merged: {', '.join(item.merged)}; their inertials removed)"
            parts.append(item.link + (merged if item.merged else ""))
    text = " Inertials identified by ident (export-urdf): "
    text += ("rewritten: " + "; ".join(parts) + ". ") if parts else "no robot link changed. "
    if payload is not None:
        text += f"Payload: link {payload.link} fixed to {payload.parent}. "
    comment = ET.Comment(text)
    comment.tail = root.text
    root.insert(0, comment)


def _verify(text: str, standard: Array) -> None:
    """Pinocchio must read back the bodies meant to be written (guards the whole mapping)."""
    model = pin.buildModelFromXML(text)
    got = np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])
    scale = np.maximum(np.abs(standard.reshape(-1, PARAMS_PER_LINK)).max(axis=1), 1e-300)
    err = np.abs(got - standard).reshape(-1, PARAMS_PER_LINK).max(axis=1) / scale
    if np.any(err > _CHECK_TOL):  # pragma: no cover - a bug in this module, not bad input
        raise RobotError(
            f"the exported URDF does not reproduce the parameters (error {err.max():.2e})"
        )
