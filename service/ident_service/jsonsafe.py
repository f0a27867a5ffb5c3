"""JSON decoding with the size and nesting checks first, for request bodies and websocket frames.

The nesting depth and the number of object members are measured on the raw text with
vectorized byte operations (brackets and colons outside strings), so a deeply nested document
or a dictionary of a million keys is refused before :func:`json.loads` makes it.
Callers run :func:`loads` in a worker thread: it is the heavy part of a large message.
"""

from __future__ import annotations

import json
import sys
from typing import Any, NamedTuple

import numpy as np


class JSONLimitError(ValueError):
    """A JSON document is too large, too deeply nested, or not JSON.

    Attributes
    ----------
    kind : str
        ``"size"``, ``"depth"`` or ``"syntax"``.
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


_STEP = np.zeros(256, dtype=np.int8)
_STEP[[ord("["), ord("{")]] = 1
_STEP[[ord("]"), ord("}")]] = -1


class Shape(NamedTuple):
    """What a JSON text holds, measured on its bytes before it is decoded.

    Attributes
    ----------
    depth : int
        Deepest nesting of ``[`` and ``{``.
    members : int
        Object members (``"key": value`` pairs) in all objects together.
    """

    depth: int
    members: int


def shape(data: bytes) -> Shape:
    """The nesting depth and the object members of a JSON text, outside its strings.

    Escaped backslashes and quotes are removed first, so the quotes left delimit strings.
    Vectorized (numpy releases the GIL in these loops): about 40 ms for 8 MB.
    """
    cleaned = data.replace(b"\\\\", b"").replace(b'\\"', b"")
    a = np.frombuffer(cleaned, dtype=np.uint8)
    outside = np.ones(a.size, dtype=bool)
    quotes = np.flatnonzero(a == ord('"'))
    if quotes.size:  # between an opening and a closing quote: inside a string
        edge = np.zeros(a.size + 1, dtype=np.int8)
        edge[quotes[0::2]] += 1
        edge[quotes[1::2]] -= 1
        outside = ~np.cumsum(edge[:-1], dtype=np.int8).view(bool)
    step = _STEP[a] * outside
    depth = int(np.cumsum(step, dtype=np.int64).max(initial=0))
    members = int(np.count_nonzero((a == ord(":")) & outside))
    return Shape(depth, members)


def loads(
    data: str | bytes, *, max_bytes: int, max_depth: int, max_members: int | None = None
) -> Any:
    """``json.loads`` after checking the size (bytes), the nesting depth and the members.

    Parameters
    ----------
    data : str or bytes
        The JSON text.
    max_bytes, max_depth : int
        Largest text, bytes; deepest nesting.
    max_members : int, optional
        Most object members (``"key": value`` pairs) of all objects together: a dictionary of
        a million keys costs seconds to decode and validate, with the interpreter lock held.

    Raises
    ------
    JSONLimitError
        Too large (``"size"``: bytes or members), too deep, or not JSON (the message says
        which, without echoing the input); an integer too long for Python to convert counts
        as not JSON.
    """
    raw = data.encode("utf-8", errors="surrogatepass") if isinstance(data, str) else data
    if len(raw) > max_bytes:
        raise JSONLimitError("size", f"JSON of {len(raw)} bytes exceeds the limit of {max_bytes}")
    depth, members = shape(raw)
    if depth > max_depth:
        raise JSONLimitError("depth", f"JSON nested {depth} deep exceeds the limit of {max_depth}")
    if max_members is not None and members > max_members:
        raise JSONLimitError(
            "size", f"JSON of {members} object members exceeds the limit of {max_members}"
        )
    try:
        return json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise JSONLimitError("syntax", f"not valid JSON: {str(exc)[:80]}") from None
    except ValueError:  # int(): Python refuses to convert integers of over 4300 digits
        limit = sys.get_int_max_str_digits()
        raise JSONLimitError(
            "syntax", f"not valid JSON: an integer of over {limit} digits"
        ) from None
