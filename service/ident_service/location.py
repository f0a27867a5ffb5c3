"""The ``Location`` header of a response that created (201) or accepted (202) a resource."""

from __future__ import annotations

from typing import TypeVar

from fastapi import Response

Out = TypeVar("Out")


def located(response: Response, out: Out, collection: str) -> Out:
    """Set ``Location: <collection>/<out.id>`` on ``response`` and return ``out``.

    ``collection``: the resource's collection path (``/logs``, ``/robots``, ``/estimates``);
    ``out``: the response model, whose ``id`` names the resource.
    """
    response.headers["Location"] = f"{collection}/{out.id}"
    return out
