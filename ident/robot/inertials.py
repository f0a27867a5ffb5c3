"""Physical checks of the inertials written in a URDF, link by link, before any parser merges them.

Pinocchio's URDF parser drops an ``<inertial>`` it cannot read (``mass value="nan"``) and sums
the links of fixed joints, so a non-physical link can vanish from the model it builds. These
checks read the file's own numbers: every mass finite and > 0, every inertia finite, positive
semidefinite and within the triangle inequality (:func:`ident.params.inertial_problems`).

Examples
--------
>>> text = '<robot name="r"><link name="a"><inertial><mass value="-2"/>'
>>> text += '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>'
>>> urdf_inertial_problems(text)
['link a: mass must be > 0 kg, got -2']
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from ident.errors import RobotError
from ident.params import from_mass_com_inertia, inertial_problems

_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _number(text: str | None, what: str) -> float:
    try:
        value = float(text) if text is not None else 0.0
    except ValueError:
        raise ValueError(f"{what} must be a number, got {str(text)[:40]!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number, got {text!r}")
    return value


def _link_problem(link: ET.Element) -> str | None:
    inertial = link.find("inertial")
    if inertial is None:
        return None  # a massless link
    try:
        mass_element = inertial.find("mass")  # (an Element without children is falsy)
        mass = _number(mass_element.get("value") if mass_element is not None else None, "mass")
        inertia = inertial.find("inertia")
        i = {k: _number(inertia.get(k) if inertia is not None else None, k) for k in _INERTIA_KEYS}
        origin = inertial.find("origin")
        xyz = (origin.get("xyz") if origin is not None else None) or "0 0 0"
        com = [_number(v, "inertial origin") for v in xyz.split()]
    except ValueError as exc:
        return str(exc)
    if len(com) != 3:
        return "inertial origin xyz must have 3 numbers"
    # the inertia is given in the inertial frame; its rotation does not change the moments
    tensor = np.array(
        [
            [i["ixx"], i["ixy"], i["ixz"]],
            [i["ixy"], i["iyy"], i["iyz"]],
            [i["ixz"], i["iyz"], i["izz"]],
        ]
    )
    if mass == 0.0 and not np.any(tensor):
        return None
    problems = inertial_problems(from_mass_com_inertia(mass, [0.0, 0.0, 0.0], tensor))
    return problems[0].split(": ", 1)[1] if problems else None


def urdf_inertial_problems(text: str | bytes) -> list[str]:
    """What is not physical in a URDF's ``<inertial>`` elements, one message per bad link.

    Raises
    ------
    RobotError
        If the text is not XML, or declares entities.
    """
    root = _parse_without_entities(text)
    problems = []
    for link in root.iter("link"):
        problem = _link_problem(link)
        if problem:
            problems.append(f"link {link.get('name', '?')[:64]}: {problem}")
    return problems


def _parse_without_entities(text: str | bytes) -> ET.Element:
    """The XML tree of ``text``, after a first pass of expat that refuses any entity
    declaration as it meets it (before an entity is ever expanded), in whatever encoding the
    document is (UTF-16 too).

    Raises
    ------
    RobotError
        If the text declares an entity or is not well-formed XML.
    """
    from xml.parsers import expat

    def refuse(*_args) -> None:
        raise RobotError("the URDF declares XML entities; a robot description needs none")

    scan = expat.ParserCreate()
    scan.EntityDeclHandler = refuse  # called at each <!ENTITY ...>, expanded or not
    try:
        scan.Parse(text, True)
        return ET.fromstring(text)
    except (expat.ExpatError, ET.ParseError) as exc:
        raise RobotError(f"the URDF does not parse (not well-formed XML): {exc}") from None
