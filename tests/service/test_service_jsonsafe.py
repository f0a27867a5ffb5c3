"""The raw-text measures of a JSON document (nesting depth, object members) against what
Python's own decoder makes of the same text, on documents whose strings hold brackets, colons,
quotes and backslashes; and the limits of ``jsonsafe.loads`` with a positive control at each."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident_service import jsonsafe

TRICKY = ["a:b", '{"x": [1]}', 'quote " inside', "back\\slash", "\\", '\\"', "]]}}", "é:ü", ""]


def random_document(rng: np.random.Generator, depth: int = 0):
    """Nested objects, arrays, numbers and tricky strings (keys included)."""
    kind = rng.integers(0, 5 if depth < 6 else 2)
    if kind == 0:
        return float(rng.normal())
    if kind == 1:
        return str(rng.choice(TRICKY)) + str(rng.integers(100))
    if kind == 2:
        return None if rng.random() < 0.5 else bool(rng.random() < 0.5)
    if kind == 3:
        return [random_document(rng, depth + 1) for _ in range(rng.integers(0, 4))]
    keys = [str(rng.choice(TRICKY)) + str(k) for k in range(rng.integers(0, 4))]
    return {key: random_document(rng, depth + 1) for key in keys}


def python_shape(text: str) -> jsonsafe.Shape:
    """Depth and members as the decoder sees them (independent of the byte scan)."""
    members = 0

    def count(pairs):
        nonlocal members
        members += len(pairs)
        return dict(pairs)

    def depth_of(value) -> int:
        if isinstance(value, dict):
            return 1 + max((depth_of(v) for v in value.values()), default=0)
        if isinstance(value, list):
            return 1 + max((depth_of(v) for v in value), default=0)
        return 0

    return jsonsafe.Shape(depth_of(json.loads(text, object_pairs_hook=count)), members)


@pytest.mark.parametrize("ensure_ascii", [True, False])
def test_the_byte_scan_agrees_with_the_decoder_on_random_documents(ensure_ascii):
    rng = np.random.default_rng(7)
    for _ in range(400):
        text = json.dumps(random_document(rng), ensure_ascii=ensure_ascii)
        assert jsonsafe.shape(text.encode()) == python_shape(text), text


def test_loads_refuses_too_many_members_before_decoding_and_passes_the_limit():
    text = json.dumps({"known": {f"k{i}": 0.0 for i in range(999)}})  # 1000 members
    assert jsonsafe.loads(text, max_bytes=10**6, max_depth=4, max_members=1000)["known"]
    with pytest.raises(
        jsonsafe.JSONLimitError, match="1000 object members exceeds the limit of 999"
    ):
        jsonsafe.loads(text, max_bytes=10**6, max_depth=4, max_members=999)
    # keys in strings are not members; arrays have none
    assert jsonsafe.shape(b'["a:b", "c:d", [1, 2]]') == jsonsafe.Shape(2, 0)
    assert jsonsafe.loads("[1, 2]", max_bytes=100, max_depth=2, max_members=0) == [1, 2]
