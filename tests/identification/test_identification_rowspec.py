"""RowSpec.parse: the users' words for the row forms, the default filter, bad words."""

from __future__ import annotations

import subprocess
import sys

import pytest

import ident.identification as identification
from ident.errors import InputError
from ident.filtering import Butterworth, FirstOrder
from ident.identification import ACCEL_WORDS, DEFAULT_FILTER, FORMS, RowSpec
from tests.conftest import REPO


def test_default_is_the_causal_butterworth_filter():
    spec = RowSpec.parse()
    assert (spec.form, spec.filter, spec.model, spec.bias, spec.trim) == (
        "filtered", DEFAULT_FILTER, "wrench", False, None,
    )  # fmt: skip
    assert spec == RowSpec(resample="auto") and spec.spec == Butterworth(order=4, cutoff_hz=5.0)
    assert RowSpec.parse(None) == RowSpec.parse("") == spec
    assert spec.filter_text == DEFAULT_FILTER and not spec.uses_accelerations


@pytest.mark.parametrize("word", [*ACCEL_WORDS, " Accel ", "NONE", "Acceleration"])
def test_accelerations_words_mean_the_accel_form(word):
    spec = RowSpec.parse(word, model="combined", bias=True)
    assert spec.form == "accel" and spec.uses_accelerations
    assert spec.filter == DEFAULT_FILTER and spec.filter_text is None  # the filter is unused
    assert (spec.model, spec.bias) == ("combined", True)
    assert RowSpec.parse(word, zero_phase=True).form == "accel"  # the word wins
    assert RowSpec.parse(word, form="zero-phase").form == "accel"


def test_filter_texts_zero_phase_and_trim():
    spec = RowSpec.parse("first:30", zero_phase=True, trim=0.25)
    assert (spec.form, spec.filter, spec.trim) == ("zero-phase", "first:30", 0.25)
    assert spec.spec == FirstOrder(30.0)
    assert spec.trim_samples(1e-3) == 250
    assert RowSpec.parse("butter:2:8").spec == Butterworth(order=2, cutoff_hz=8.0)


def test_form_by_name_as_the_http_api_gives_it():
    assert [RowSpec.parse(form=form).form for form in FORMS] == list(FORMS)
    assert RowSpec.parse("first:20", form="zero-phase").filter == "first:20"
    spec = RowSpec.parse("first:20", form="accel")  # a filter text is kept (and checked)
    assert spec.uses_accelerations and spec.filter == "first:20"
    assert RowSpec.parse(None, form=None) == RowSpec(resample="auto")


@pytest.mark.parametrize(
    ("words", "match"),
    [
        ({"filter": "wobble"}, "filter"),
        ({"filter": "butter:x:5"}, "butter"),
        ({"filter": "accelerate"}, "filter"),
        ({"form": "raw"}, "row form must be one of"),
        ({"model": "force"}, "model must be one of"),
        ({"trim": -1.0}, "trim"),
        ({"filter": "none", "form": "raw"}, "row form must be one of"),
    ],
)
def test_bad_words_are_input_errors(words, match):
    with pytest.raises(InputError, match=match):
        RowSpec.parse(**words)


def test_the_package_exports_every_name_and_the_words_load_without_the_estimators():
    assert sorted(dir(identification)) == sorted(identification.__all__)
    for name in identification.__all__:
        assert getattr(identification, name) is not None
    with pytest.raises(AttributeError):
        identification.no_such_name  # noqa: B018
    code = (
        "import sys; from ident.identification import DEFAULT_FILTER, ACCEL_WORDS; "
        "print('cvxpy' in sys.modules, 'ident.estimation' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("model", ["torque", "combined"])
def test_torque_and_combined_models_need_no_accelerations(model):
    spec = RowSpec.parse("first:30", model=model)
    assert spec.form == "filtered" and not spec.uses_accelerations
    assert RowSpec.parse(model=model, zero_phase=True).form == "zero-phase"
