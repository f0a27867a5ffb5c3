"""The defaults for real robots (issue 19, item 2): joint friction and armature of the torque
and combined models unless told ``none`` / off, irregular stamps resampled unless told not.
"""

from __future__ import annotations

import pytest

from ident.errors import InputError
from ident.identification import RowSpec, StreamIdentifier
from ident.identification.words import (
    DAHL_XC,
    DEFAULT_ARMATURE,
    DEFAULT_DERIVATIVE_WINDOW,
    DEFAULT_FRICTION,
    DEFAULT_RESAMPLE,
    RESAMPLE_AUTO,
    RESAMPLINGS,
    model_armature,
    model_friction,
)
from ident.robot import load_robot


def test_the_default_words():
    assert DEFAULT_FRICTION == f"viscous,coulomb:dahl:{DAHL_XC:g},offset"
    assert DEFAULT_ARMATURE is True and DEFAULT_RESAMPLE == RESAMPLE_AUTO in RESAMPLINGS
    assert DEFAULT_DERIVATIVE_WINDOW == 0.1


@pytest.mark.parametrize("model", ["torque", "combined"])
def test_the_torque_models_fit_friction_and_armature_unless_told(model):
    spec = RowSpec.parse(model=model)
    assert spec.friction == DEFAULT_FRICTION and spec.armature is True
    side = spec.joint_side
    assert side.terms == ("viscous", "coulomb", "offset") and side.coulomb_shape == "dahl"
    assert side.width == DAHL_XC and side.armature
    off = RowSpec.parse(model=model, friction="none", armature=False)
    assert off.joint_side.empty and off.friction is None
    assert RowSpec.parse(model=model, friction=" None ").joint_side.terms == ()
    assert RowSpec.parse(model=model, friction="viscous").joint_side.terms == ("viscous",)
    assert RowSpec.parse(model=model, armature=None).armature is True


@pytest.mark.parametrize("model", ["wrench", "gravity"])
def test_the_base_models_have_no_joint_side_by_default(model):
    spec = RowSpec.parse(model=model)
    assert spec.joint_side.empty and spec.friction is None and spec.armature is False
    assert RowSpec.parse(model=model, friction="none", armature=False) == spec
    with pytest.raises(InputError, match="joint-side parameters"):
        RowSpec.parse(model=model, friction="viscous")
    with pytest.raises(InputError, match="joint-side parameters"):
        RowSpec.parse(model=model, armature=True)


def test_model_words():
    assert model_friction("torque") == DEFAULT_FRICTION and model_friction("wrench") is None
    assert model_friction("torque", "") is None and model_friction("torque", "NONE") is None
    assert model_armature("combined") and not model_armature("gravity")
    assert not model_armature("torque", False) and model_armature("torque", True)


def test_the_dataclass_takes_its_fields_as_they_are():
    spec = RowSpec(model="torque")
    assert spec.joint_side.empty and spec.resample == "none" and not spec.resamples


@pytest.mark.parametrize(
    ("words", "resamples"),
    [
        ({}, True),  # auto, filtered
        ({"zero_phase": True}, True),
        ({"filter": "accel"}, False),  # auto: the accelerations form needs no uniform stamps
        ({"filter": "accel", "resample": "median"}, True),
        ({"resample": "none"}, False),
        ({"model": "gravity", "resample": "median"}, False),  # static rows: nothing to resample
    ],
)
def test_which_specs_resample(words, resamples):
    assert RowSpec.parse(**words).resamples is resamples


def test_the_gap_limit():
    dt = 1e-3
    assert RowSpec.parse(resample="none").gap_limit(dt) == pytest.approx(0.005)  # 5 steps
    assert RowSpec.parse().gap_limit(dt) == pytest.approx(0.02)  # a tenth of 1 / 5 Hz
    assert RowSpec.parse("butter:4:20").gap_limit(dt) == pytest.approx(0.005)  # 5 steps more
    assert RowSpec.parse(max_gap=0.3).gap_limit(dt) == 0.3
    assert RowSpec.parse("accel").gap_limit(dt) == pytest.approx(0.005)


def test_a_stream_takes_the_defaults_and_its_stamps_as_they_come():
    robot = load_robot("planar3")
    stream = StreamIdentifier(robot, method="rls", model="torque")
    assert stream.spec.resample == "auto" and stream.spec.joint_side.armature
    assert "fc1" in stream.names and "fv1" in stream.names
    with pytest.raises(InputError, match="needs the whole log"):
        StreamIdentifier(robot, model="torque", resample="median")
    plain = StreamIdentifier(robot, method="rls", model="torque", friction="none", armature=False)
    assert not any(name.startswith(("fc", "fv", "fo", "Ia")) for name in plain.names)
