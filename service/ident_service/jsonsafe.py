"""JSON decoding with the size and nesting checks first, for request bodies and websocket frames.

The nesting depth is measured on the raw text with vectorized byte operations (brackets outside
strings), so a deeply nested document is refused before :func:`json.loads` recurses into it.
Callers run :func:`loads` in a worker thread: it is the heavy part of a large message.
"""

from __future__ import annotations

import json
import sys
from typing import Any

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


def nesting_depth(data: bytes) -> int:
    """Deepest nesting of ``[`` and ``{`` outside strings in a JSON text.

    Escaped backslashes and quotes are removed first, so the quotes left delimit strings.
    Vectorized (numpy releases the GIL in these loops): about 40 ms for 8 MB.
    """
    cleaned = data.replace(b"\\\\", b"").replace(b'\\"', b"")
    a = np.frombuffer(cleaned, dtype=np.uint8)
    step = _STEP[a]
    quotes = np.flatnonzero(a == ord('"'))
    if quotes.size:  # zero the steps inside strings: between an opening and a closing quote
        edge = np.zeros(a.size + 1, dtype=np.int8)
        edge[quotes[0::2]] += 1
        edge[quotes[1::2]] -= 1
        step[np.cumsum(edge[:-1], dtype=np.int8).view(bool)] = 0
    return int(np.cumsum(step, dtype=np.int64).max(initial=0))


def loads(data: str | bytes, *, max_bytes: int, max_depth: int) -> Any:
    """``json.loads`` after checking the size (bytes) and the nesting depth.

    Raises
    ------
    JSONLimitError
        Too large, too deep, or not JSON (the message says which, without echoing the input);
        an integer too long for Python to convert counts as not JSON.
    """
    raw = data.encode("utf-8", errors="surrogatepass") if isinstance(data, str) else data
    if len(raw) > max_bytes:
        raise JSONLimitError("size", f"JSON of {len(raw)} bytes exceeds the limit of {max_bytes}")
    depth = nesting_depth(raw)
    if depth > max_depth:
        raise JSONLimitError("depth", f"JSON nested {depth} deep exceeds the limit of {max_depth}")
    try:
        return json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise JSONLimitError("syntax", f"not valid JSON: {str(exc)[:80]}") from None
    except ValueError:  # int(): Python refuses to convert integers of over 4300 digits
        limit = sys.get_int_max_str_digits()
        raise JSONLimitError(
            "syntax", f"not valid JSON: an integer of over {limit} digits"
        ) from None
