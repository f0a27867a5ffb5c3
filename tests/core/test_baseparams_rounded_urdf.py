"""URDFs as manufacturers write them: joint rotations rounded to 4 decimals.

A rounded ``rpy`` (``1.5708`` for pi/2) leaves columns that the exact URDF makes exactly
dependent (~1e-15) dependent only to ~1e-5; the grouping tolerance must treat them alike.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ident.baseparams import base_parameters
from ident.robot.urdf import from_urdf

ROBOTS = Path(__file__).resolve().parents[2] / "datasets" / "robots"
TERM = re.compile(r"([+-]) ([0-9.e+-]+)\*(\w+)")


def _round_rpy(text: str) -> str:
    def repl(match: re.Match) -> str:
        values = " ".join(f"{round(float(v), 4):.4f}" for v in match.group(1).split())
        return f'rpy="{values}"'

    return re.sub(r'\brpy="([^"]*)"', repl, text)


def _terms(name: str) -> tuple[str, dict[str, float]]:
    head = name.split(" ")[0]
    return head, {p: float(c) * (-1 if s == "-" else 1) for s, c, p in TERM.findall(name)}


@pytest.mark.parametrize("urdf", sorted(ROBOTS.glob("*.urdf")), ids=lambda p: p.stem)
@pytest.mark.parametrize("model", ["wrench", "torque"])
def test_rounded_rotations_group_like_the_exact_urdf(urdf, model, tmp_path):
    rounded_file = tmp_path / urdf.name
    rounded_file.write_text(_round_rpy(urdf.read_text()))
    exact = base_parameters(from_urdf(urdf), model)
    rounded = base_parameters(from_urdf(rounded_file), model)
    assert rounded.n_base == exact.n_base
    np.testing.assert_array_equal(rounded.columns, exact.columns)
    n_same = 0
    for a, b in zip(exact.names, rounded.names, strict=True):
        n_same += a == b
        head_a, terms_a = _terms(a)
        head_b, terms_b = _terms(b)
        assert head_a == head_b and terms_a.keys() == terms_b.keys(), (a, b)
        for p, c in terms_a.items():
            # names print 4 significant digits; a coefficient on a rounding boundary
            # (0.15005) may print one unit of the last digit apart
            assert terms_b[p] == pytest.approx(c, rel=1e-3), (a, b)
    # the coefficients themselves agree to the rounding of the rotations (~1e-5)
    assert np.abs(rounded.matrix - exact.matrix).max() <= 1e-4 * np.abs(exact.matrix).max()
    assert n_same >= exact.n_base - 2
