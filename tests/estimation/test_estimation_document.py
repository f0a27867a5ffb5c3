"""An estimate's JSON form is checked field by field before an Estimate is made from it: each
wrong type or shape is an InputError naming the field (it was a TypeError, a ValueError from
numpy, an AttributeError, or an estimate accepted with strings for numbers)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from ident.errors import InputError
from ident.estimation.estimate import Estimate


@pytest.fixture(scope="module")
def document() -> dict:
    q = 4
    rng = np.random.default_rng(0)
    root = rng.normal(size=(q, q))
    estimate = Estimate(
        robot="rpr",
        robot_name="rpr",
        joint_names=("j1", "j2", "j3"),
        axes=("fx", "fy", "tz"),
        model="wrench",
        names=("beta1", "beta2", "beta3", "bias_fx"),
        expressions=("m1", "mx2 + m3", "Izz3", "bias_fx"),
        values=rng.normal(size=q),
        std=np.array([0.1, 0.2, np.nan, 0.0]),
        covariance=root @ root.T,
        method="rls",
        known={"my1": 0.0},
        base_matrix=rng.normal(size=(3, 30)),
        standard=rng.normal(size=30),
        path={"t": [0.0, 1.0], "values": rng.normal(size=(2, q)).tolist()},
        warnings=({"code": "w", "message": "a warning"},),
    )
    return json.loads(estimate.to_json())


def test_an_estimates_own_json_passes_and_round_trips(document):
    again = Estimate.from_dict(document)
    assert json.loads(again.to_json()) == document
    with pytest.raises(InputError, match="a JSON object, got list"):
        Estimate.from_dict([document])


def _tuples(value):
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def test_the_same_document_with_tuples_from_python_passes(document):
    """A Python caller's tuples (a SanityWarning is a (code, message) tuple) are arrays too."""
    from ident.identification.sanity import SanityWarning

    data = _tuples(document)
    data["warnings"] = (SanityWarning("degrees", "x"),)
    again = Estimate.from_dict(data)
    assert again.warnings == ({"code": "degrees", "message": "x"},)
    assert json.loads(again.to_json()) == {
        **document,
        "warnings": [dict(code="degrees", message="x")],
    }
    for text in ("abc", b"abc"):  # a string is not an array of characters
        with pytest.raises(InputError, match="'values' must be a list"):
            Estimate.from_dict({**document, "values": text})


#: in-place changes of a good document, and what the error says
MUTATIONS = {
    "robot missing": (lambda d: d.pop("robot"), "'robot' is missing"),
    "robot a number": (lambda d: d.update(robot=3), "'robot' must be a string"),
    "names not strings": (lambda d: d.update(names=[1, 2, 3, 4]), "'names' must be a list of"),
    "an expression short": (lambda d: d["expressions"].pop(), "4 names but 3 expressions"),
    "a value a string": (lambda d: d["values"].__setitem__(0, "1.5"), "'values' must be a list"),
    "a value a bool": (lambda d: d["values"].__setitem__(0, True), "'values' must be a list"),
    "values nested": (lambda d: d.update(values=[[1.0]] * 4), "'values' must be a list"),
    "std short": (lambda d: d["std"].pop(), "'std' has 3 numbers"),
    "std negative": (lambda d: d["std"].__setitem__(0, -0.1), "'std' must not be negative"),
    "std -inf": (lambda d: d["std"].__setitem__(0, "-inf"), "'std' must not be negative"),
    "covariance ragged": (lambda d: d["covariance"][0].pop(), "rows of different lengths"),
    "covariance 3 rows": (lambda d: d["covariance"].pop(), "'covariance' has shape (3, 4)"),
    "covariance text": (lambda d: d.update(covariance="big"), "'covariance' must be a list"),
    "base matrix ragged": (lambda d: d["base_matrix"][1].pop(), "'base_matrix' has rows"),
    "standard a matrix": (lambda d: d.update(standard=[[1.0]]), "'standard' must be a list"),
    "true values short": (lambda d: d.update(true_values=[1.0]), "'true_values' has 1"),
    "known a list": (lambda d: d.update(known=[0.0]), "'known' must map"),
    "known nan": (lambda d: d.update(known={"a": "nan"}), "'known' must map"),
    "options a list": (lambda d: d.update(options=[]), "'options' must be an object"),
    "provenance text": (lambda d: d.update(provenance="x"), "'provenance' must be an object"),
    "path without t": (lambda d: d["path"].pop("t"), "'path' has no 't'"),
    "path rows": (lambda d: d["path"]["values"].pop(), "'path.values' has shape (1, 4)"),
    "path text": (lambda d: d.update(path="x"), "'path' must be an object"),
    "warnings an object": (lambda d: d.update(warnings={}), "'warnings' must be a list"),
    "warning numbers": (lambda d: d.update(warnings=[{"code": 1}]), "string values"),
}


@pytest.mark.parametrize("name", sorted(MUTATIONS))
def test_a_wrong_field_is_an_input_error_naming_it(document, name):
    change, says = MUTATIONS[name]
    data = copy.deepcopy(document)
    change(data)  # in place
    with pytest.raises(InputError) as raised:
        Estimate.from_dict(data)
    assert says in str(raised.value)
