"""The checks of an estimate's JSON form before an :class:`~ident.estimation.Estimate` is made.

An estimate read from a file or received by the service is data from elsewhere: every field
must have the type and the shape :meth:`Estimate.to_dict` writes, or the reader raises an
:class:`~ident.errors.InputError` naming the field (never a ``TypeError`` or a ``ValueError``
from deep inside numpy). Numbers are JSON numbers, or the strings ``"nan"``, ``"inf"`` and
``"-inf"`` that :meth:`Estimate.to_dict` writes for them; arrays are lists (or tuples, from
Python).

Examples
--------
>>> check_document({"format": "ident.estimate/1", "values": "abc"})
Traceback (most recent call last):
...
ident.errors.InputError: estimate JSON: 'robot' is missing
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ident.errors import InputError

#: What :meth:`Estimate.to_dict` writes for the floats JSON has no number for.
SPECIAL_NUMBERS = frozenset({"nan", "inf", "-inf"})

#: Arrays of the JSON form: lists, or tuples from Python callers (never a string).
ARRAY_TYPES = (list, tuple)

REQUIRED_TEXT = ("robot", "robot_name", "model", "method")
REQUIRED_TEXT_LISTS = ("joint_names", "axes", "names", "expressions")
OPTIONAL_TEXT_LISTS = ("columns",)
OPTIONAL_OBJECTS = ("options", "diagnostics", "data", "provenance")


def _fail(message: str) -> InputError:
    return InputError(f"estimate JSON: {message}")


def _is_number(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int | float):
        return True
    return isinstance(value, str) and value in SPECIAL_NUMBERS


def _is_finite(value: Any) -> bool:
    return _is_number(value) and not isinstance(value, str) and math.isfinite(value)


def _vector(data: Mapping[str, Any], name: str, length: int | None, where: str = "") -> None:
    value = data[name]
    name = where + name
    if not isinstance(value, ARRAY_TYPES) or not all(_is_number(v) for v in value):
        raise _fail(f"{name!r} must be a list of numbers")
    if length is not None and len(value) != length:
        raise _fail(f"{name!r} has {len(value)} numbers, the estimate names {length}")


def _matrix(
    data: Mapping[str, Any], name: str, shape: tuple[int | None, int | None], where: str = ""
) -> None:
    value = data[name]
    name = where + name
    if not isinstance(value, ARRAY_TYPES) or not all(isinstance(row, ARRAY_TYPES) for row in value):
        raise _fail(f"{name!r} must be a list of rows (lists of numbers)")
    widths = {len(row) for row in value}
    if len(widths) > 1:
        raise _fail(f"{name!r} has rows of different lengths {sorted(widths)[:4]}")
    if not all(_is_number(v) for row in value for v in row):
        raise _fail(f"{name!r} must hold numbers only")
    rows, cols = shape
    got = (len(value), widths.pop() if widths else 0)
    if (rows is not None and got[0] != rows) or (cols is not None and value and got[1] != cols):
        want = tuple("any" if n is None else n for n in shape)
        raise _fail(f"{name!r} has shape {got}, expected {want}")


def _text_list(data: Mapping[str, Any], name: str) -> None:
    value = data[name]
    if not isinstance(value, ARRAY_TYPES) or not all(isinstance(v, str) for v in value):
        raise _fail(f"{name!r} must be a list of strings")


def _path(value: Any, q: int) -> None:
    if not isinstance(value, Mapping):
        raise _fail("'path' must be an object {t, values} or null")
    for key in ("t", "values"):
        if key not in value:
            raise _fail(f"'path' has no {key!r}")
    _vector(value, "t", None, "path.")
    _matrix(value, "values", (len(value["t"]), q), "path.")


def _warnings(value: Any) -> None:
    if not isinstance(value, ARRAY_TYPES):
        raise _fail("'warnings' must be a list of {code, message}")
    for item in value:
        pair = isinstance(item, ARRAY_TYPES) and len(item) == 2  # JSON, or (code, message)
        if not (pair or isinstance(item, Mapping)) or not all(
            isinstance(v, str) for v in (item.values() if isinstance(item, Mapping) else item)
        ):
            raise _fail("'warnings' must be a list of {code, message} with string values")


def check_document(data: Any) -> None:
    """Raise :class:`~ident.errors.InputError` unless ``data`` is an estimate's JSON form.

    Parameters
    ----------
    data : Any
        The decoded JSON (before the special numbers are turned into floats).

    Raises
    ------
    InputError
        The first field whose type or shape is not the one :meth:`Estimate.to_dict` writes:
        q names, q expressions, q values and std (std >= 0 or nan), a (q, q) covariance or
        null, a (b, 10 n) base matrix, a (10 n,) standard vector, q true values, ``known``
        names to numbers, a path of len(t) rows of q values.
    """
    if not isinstance(data, Mapping):
        raise _fail(f"an estimate is a JSON object, got {type(data).__name__}")
    for name in (*REQUIRED_TEXT, *REQUIRED_TEXT_LISTS, "values", "std"):
        if name not in data:
            raise _fail(f"{name!r} is missing")
    for name in REQUIRED_TEXT:
        if not isinstance(data[name], str):
            raise _fail(f"{name!r} must be a string")
    for name in (*REQUIRED_TEXT_LISTS, *(n for n in OPTIONAL_TEXT_LISTS if n in data)):
        _text_list(data, name)
    q = len(data["names"])
    if len(data["expressions"]) != q:
        raise _fail(f"{q} names but {len(data['expressions'])} expressions")
    _vector(data, "values", q)
    _vector(data, "std", q)
    negative = [s for s in data["std"] if not isinstance(s, str) and s < 0]
    if negative or "-inf" in data["std"]:
        raise _fail("'std' must not be negative")
    if data.get("covariance") is not None:
        _matrix(data, "covariance", (q, q))
    if data.get("true_values") is not None:
        _vector(data, "true_values", q)
    if data.get("standard") is not None:
        _vector(data, "standard", None)
    if data.get("base_matrix") is not None:
        _matrix(data, "base_matrix", (None, None))
    for name in OPTIONAL_OBJECTS:
        if name in data and not isinstance(data[name], Mapping):
            raise _fail(f"{name!r} must be an object")
    if "known" in data:
        known = data["known"]
        if not isinstance(known, Mapping) or not all(map(_is_finite, known.values())):
            raise _fail("'known' must map parameter names to finite numbers")
    if data.get("path") is not None:
        _path(data["path"], q)
    if data.get("warnings") is not None:
        _warnings(data["warnings"])
