"""Standard inertial parameters: their order, names and physical consistency.

Each moving link has 10 standard parameters, in Pinocchio's order, about the link frame's
origin and in link coordinates::

    [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]

with ``(mx, my, mz) = m * c`` (kg·m) the first moments and ``I`` (kg·m²) the inertia tensor
about the link origin. Names are 1-based like the paper: ``m2``, ``mx3``, ``Izz1``.
"""

from __future__ import annotations

import re

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError, ParameterError

PARAMS_PER_LINK = 10
LINK_PARAM_NAMES: tuple[str, ...] = (
    "m",
    "mx",
    "my",
    "mz",
    "Ixx",
    "Ixy",
    "Iyy",
    "Ixz",
    "Iyz",
    "Izz",
)
_NAME_RE = re.compile(r"^(m|mx|my|mz|Ixx|Ixy|Iyy|Ixz|Iyz|Izz)([1-9][0-9]*)$")


def param_names(n_links: int) -> tuple[str, ...]:
    """Names of the ``10 * n_links`` standard parameters in their order.

    Examples
    --------
    >>> param_names(1)[:3]
    ('m1', 'mx1', 'my1')
    """
    return tuple(f"{name}{i + 1}" for i in range(n_links) for name in LINK_PARAM_NAMES)


def param_index(name: str, n_links: int) -> int:
    """Column index of the standard parameter ``name`` (e.g. ``"Izz2"``).

    Raises
    ------
    ParameterError
        If the name is not of the form ``<kind><link>`` or the link does not exist.
    """
    match = _NAME_RE.match(name.strip())
    if match is None:
        raise ParameterError(
            f"unknown parameter name {name!r}: expected one of {', '.join(LINK_PARAM_NAMES)} "
            "followed by a 1-based link number, e.g. 'Izz2'"
        )
    kind, link = match.group(1), int(match.group(2))
    if link > n_links:
        raise ParameterError(f"parameter {name!r} names link {link}, the robot has {n_links} links")
    return (link - 1) * PARAMS_PER_LINK + LINK_PARAM_NAMES.index(kind)


def from_mass_com_inertia(
    mass: float, com: ArrayLike, inertia_com: ArrayLike
) -> NDArray[np.float64]:
    """Standard parameters of one link from its mass, centre of mass and central inertia.

    Parameters
    ----------
    mass : float
        Mass in kg.
    com : array_like, shape (3,)
        Centre of mass in the link frame, m.
    inertia_com : array_like, shape (3, 3)
        Inertia tensor about the centre of mass, in link axes, kg·m².

    Returns
    -------
    ndarray, shape (10,)
        ``[m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` about the link origin.
    """
    c = np.asarray(com, dtype=float)
    ic = np.asarray(inertia_com, dtype=float)
    if c.shape != (3,):
        raise InputError(f"com must have shape (3,), got {c.shape!r}")
    if ic.shape != (3, 3):
        raise InputError(f"inertia_com must have shape (3, 3), got {ic.shape!r}")
    i_o = ic + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array(
        [mass, *(mass * c), i_o[0, 0], i_o[0, 1], i_o[1, 1], i_o[0, 2], i_o[1, 2], i_o[2, 2]]
    )


def inertia_matrix(pi_link: ArrayLike) -> NDArray[np.float64]:
    """The 3x3 inertia tensor about the link origin from one link's 10 parameters."""
    p = np.asarray(pi_link, dtype=float)
    return np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])


def pseudo_inertia(pi_link: ArrayLike) -> NDArray[np.float64]:
    """The 4x4 pseudo-inertia matrix of one link (Wensing et al. 2017).

    ``J = [[tr(I)/2 * 1 - I, h], [h^T, m]]``; the link's parameters are physically consistent
    (realizable by a non-negative mass density) if and only if ``J`` is positive semidefinite.

    Parameters
    ----------
    pi_link : array_like, shape (10,)
        One link's standard parameters.

    Returns
    -------
    ndarray, shape (4, 4)
    """
    p = np.asarray(pi_link, dtype=float)
    if p.shape != (PARAMS_PER_LINK,):
        raise InputError(f"pi_link must have shape (10,), got {p.shape!r}")
    inertia = inertia_matrix(p)
    j = np.empty((4, 4))
    j[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    j[:3, 3] = j[3, :3] = p[1:4]
    j[3, 3] = p[0]
    return j


def from_pseudo_inertia(j: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`pseudo_inertia`: the 10 parameters from a 4x4 pseudo-inertia."""
    j = np.asarray(j, dtype=float)
    if j.shape != (4, 4):
        raise InputError(f"pseudo-inertia must have shape (4, 4), got {j.shape!r}")
    sigma = j[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array(
        [
            j[3, 3],
            *j[:3, 3],
            inertia[0, 0],
            inertia[0, 1],
            inertia[1, 1],
            inertia[0, 2],
            inertia[1, 2],
            inertia[2, 2],
        ]
    )


def min_pseudo_inertia_eigenvalues(pi: ArrayLike) -> NDArray[np.float64]:
    """Smallest eigenvalue of each link's pseudo-inertia (negative: inconsistent link).

    Parameters
    ----------
    pi : array_like, shape (10 * n_links,)

    Returns
    -------
    ndarray, shape (n_links,)
    """
    p = np.asarray(pi, dtype=float)
    if p.ndim != 1 or p.size % PARAMS_PER_LINK:
        raise InputError(f"pi must have shape (10 * n_links,), got {p.shape!r}")
    links = p.reshape(-1, PARAMS_PER_LINK)
    return np.array([np.linalg.eigvalsh(pseudo_inertia(link))[0] for link in links])


def is_physically_consistent(pi: ArrayLike, tol: float = 1e-12) -> bool:
    """Whether every link's pseudo-inertia is positive semidefinite (to ``-tol``)."""
    return bool(np.all(min_pseudo_inertia_eigenvalues(pi) >= -tol))


def inertial_problems(
    pi: ArrayLike, link_names: tuple[str, ...] | None = None, rtol: float = 1e-9
) -> list[str]:
    """What is not physical in each link's inertial parameters, one message per bad link.

    A link is physical when its parameters are finite, its mass is > 0 and its inertia about the
    centre of mass has principal moments ``J1, J2, J3 >= 0`` that satisfy the triangle
    inequality ``Ji <= Jj + Jk`` (a non-negative mass density realizes them). A link with all ten
    parameters zero (a massless link, e.g. no ``<inertial>`` in a URDF) is allowed. ``rtol``
    scales the tolerance with the largest moment, so round-off in a file's decimals passes.

    Parameters
    ----------
    pi : array_like, shape (10 * n_links,)
    link_names : tuple of str, optional
        Names used in the messages (default ``link 1``, ``link 2``, ...).

    Examples
    --------
    >>> inertial_problems(from_mass_com_inertia(1.0, [0, 0, 0.1], np.diag([1.0, 1.0, 1.5])))
    []
    >>> inertial_problems(from_mass_com_inertia(-1.0, [0, 0, 0], np.eye(3)), ("arm",))
    ['arm: mass must be > 0 kg, got -1']
    """
    p = np.asarray(pi, dtype=float)
    if p.ndim != 1 or p.size % PARAMS_PER_LINK:
        raise InputError(f"pi must have shape (10 * n_links,), got {p.shape!r}")
    links = p.reshape(-1, PARAMS_PER_LINK)
    names = link_names or tuple(f"link {i + 1}" for i in range(len(links)))
    problems = []
    for name, link in zip(names, links, strict=True):
        problem = _link_problem(link, rtol)
        if problem:
            problems.append(f"{name}: {problem}")
    return problems


def _link_problem(link: NDArray[np.float64], rtol: float) -> str | None:
    if not np.all(np.isfinite(link)):
        return "inertial parameters must be finite numbers (NaN or infinity found)"
    if not np.any(link):
        return None
    mass = link[0]
    if not mass > 0:
        return f"mass must be > 0 kg, got {mass:g}"
    c = link[1:4] / mass
    central = inertia_matrix(link) - mass * (c @ c * np.eye(3) - np.outer(c, c))
    moments = np.linalg.eigvalsh(central)  # ascending
    tol = rtol * max(1.0, float(np.max(np.abs(moments))))
    if moments[0] < -tol:
        return (
            f"inertia about the centre of mass must be positive semidefinite, principal "
            f"moments {np.round(moments, 12).tolist()} kg m^2"
        )
    if moments[2] > moments[0] + moments[1] + tol:
        return (
            f"principal moments {np.round(moments, 12).tolist()} kg m^2 violate the triangle "
            "inequality (the largest exceeds the sum of the other two)"
        )
    return None
