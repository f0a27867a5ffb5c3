"""Who may see a stored resource: its owner (the principal that created it) and admins.

Logs, uploaded robots and estimates record the name of the principal that created them
(``owner_key``; None on an open service, or made before the service had keys). A viewer is
the request's :class:`~ident_service.principals.Principal`, or None on a service without
keys: None and admins see everything, any other principal only its own resources. Another
owner's resource is answered as missing (404), never as forbidden: its id tells nothing.

Examples
--------
>>> from ident_service.principals import Principal
>>> may_see(Principal("alice"), "alice"), may_see(Principal("alice"), "bob")
(True, False)
>>> may_see(None, "bob"), may_see(Principal("root", admin=True), "bob")
(True, True)
"""

from __future__ import annotations

from typing import Any

from ident_service.principals import Principal

Viewer = Principal | None


def owner_name(viewer: Viewer) -> str | None:
    """The owner recorded on what ``viewer`` creates (None on an open service)."""
    return None if viewer is None else viewer.name


def sees_all(viewer: Viewer) -> bool:
    """Whether ``viewer`` sees every owner's resources (an open service, or an admin)."""
    return viewer is None or viewer.admin


def may_see(viewer: Viewer, owner: str | None) -> bool:
    """Whether ``viewer`` sees a resource of ``owner``."""
    return sees_all(viewer) or owner == viewer.name


def visible(viewer: Viewer, column: Any) -> list:
    """The WHERE clauses that keep the rows ``viewer`` sees (``column``: their owner)."""
    return [] if sees_all(viewer) else [column == viewer.name]


def same_owner(column: Any, owner: str | None) -> Any:
    """The WHERE clause of the rows of exactly ``owner`` (None included)."""
    return column.is_(None) if owner is None else column == owner
