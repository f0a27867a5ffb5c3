"""The Python API of ``import ident`` (issue 19, item 7): the README's example runs, the
functions take the command line's words, the argument order is the same everywhere, and the
pandas views round-trip."""

from __future__ import annotations

import inspect
import os
import re
import warnings

import numpy as np
import pytest

import ident
from ident.errors import DataWarning, InputError
from ident.estimation.estimate import Estimate
from ident.identification import RowSpec
from ident.identification import identify as identify_layer
from ident.ingest import Log
from tests.conftest import REPO

LOGS = ident.datasets_dir() / "logs"
TOP_LEVEL = ("load_robot", "read_log", "identify", "predict", "feedforward", "export_urdf")


def readme_example() -> str:
    """The first ``python`` block of the README's "Python API" section."""
    text = (REPO / "README.md").read_text()
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "the README's Python API section has no python block"
    return match.group(1)


def test_the_readme_example_runs(tmp_path, monkeypatch):
    code = readme_example()
    assert len([line for line in code.splitlines() if line.strip()]) <= 11
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        exec(compile(code, "README.md", "exec"), namespace)
    est = namespace["est"]
    assert isinstance(est, Estimate) and est.warnings == ()
    assert list(namespace["frame"].columns[:2]) == ["t", "q_joint1"]
    assert namespace["table"].tau_ff.shape[1] == 3
    assert namespace["prediction"].names == ("fx", "fy", "tz")


def test_the_top_level_names():
    for name in TOP_LEVEL:
        assert callable(getattr(ident, name)), name
        assert name in dir(ident) and name in ident.__all__
    assert ident.Estimate is Estimate and ident.Log is Log
    with pytest.raises(AttributeError):
        _ = ident.no_such_name


def test_identify_takes_the_cli_words_and_equals_the_layer_below():
    robot = ident.load_robot("planar3")
    log = ident.read_log(LOGS / "planar3_excitation.mcap", robot=robot)
    est = ident.identify(log, robot, filter="butter:4:10", method="ols")
    below = identify_layer([log], robot, method="ols", spec=RowSpec.parse("butter:4:10"))
    np.testing.assert_array_equal(est.values, below.values)
    assert est.options["filter"] == "butter:4:10"
    # a path and a robot name, the CLI's default method, known as words, the torque model
    by_path = ident.identify(str(LOGS / "planar3_excitation.csv"), "planar3", known="m3=1.0")
    assert by_path.method == "wls" and by_path.known["m3"] == 1.0
    assert by_path.data["logs"] == [str(LOGS / "planar3_excitation.csv")]
    torque = ident.identify(
        LOGS / "planar3_excitation.csv", "planar3", model="torque", filter="accel",
        friction="viscous",
    )  # fmt: skip
    assert torque.model == "torque" and torque.options["friction"] == "viscous"


def test_identify_refuses_an_unknown_word_naming_the_likely_one():
    with pytest.raises(InputError, match="did you mean 'filter'"):
        ident.identify(LOGS / "planar3_excitation.csv", "planar3", filtr="butter:4:10")
    with pytest.raises(InputError):
        ident.identify(LOGS / "planar3_excitation.csv", "planar3", filter="butter:x")


def test_the_argument_order_is_estimate_or_logs_then_robot():
    """Every public function that takes an estimate or logs and a robot takes them in that
    order (the issue found ``torque_model_from_estimate(robot, estimate)``)."""
    from ident import feedforward as ff
    from ident.identification import predict, predict_measurements, validate
    from ident.report.urdf import export_urdf

    def first_two(function):
        return list(inspect.signature(function).parameters)[:2]

    assert first_two(ident.identify) == ["logs", "robot"]
    for function in (ident.predict, ident.feedforward, ident.export_urdf, predict, validate,
                     predict_measurements, ff.torque_model_from_estimate):  # fmt: skip
        assert first_two(function) == ["estimate", "robot"], function
    assert first_two(export_urdf) == ["estimate", "urdf"]


def test_predict_feedforward_and_export_from_an_estimate_file(tmp_path):
    path = tmp_path / "est.json"
    est = ident.identify(LOGS / "panda_excitation.mcap", "panda", physical=True, prior="nominal")
    est.to_json(path)
    table = ident.feedforward(path, None, "quintic:0:0.5:1", rate=100.0)  # the estimate's robot
    assert table.tau_ff.shape == (101, 7)
    pred = ident.predict(path, "panda", LOGS / "panda_excitation.mcap")
    assert pred.names[:3] == ("fx", "fy", "fz")
    out = tmp_path / "panda_identified.urdf"
    urdf = ident.export_urdf(path, out=out)
    assert out.read_text() == urdf.text and "<inertial>" in urdf.text
    from ident import feedforward as ff  # the package is still the package

    assert ff.feedforward_table(
        ident.load_robot("panda"), ff.torque_model_from_estimate(est, ident.load_robot("panda")),
        ff.quintic_trajectory([0] * 7, [0.5] * 7, 1.0, rate=100.0),
    ).tau_ff.shape == table.tau_ff.shape  # fmt: skip


def test_estimate_to_frame():
    est = ident.identify(LOGS / "planar3_excitation.csv", "planar3")
    frame = est.to_frame()
    assert list(frame.index) == list(est.names)
    assert list(frame.columns) == ["expression", "value", "std", "relative_std_percent"]
    np.testing.assert_array_equal(frame["value"].to_numpy(), est.values)


@pytest.mark.parametrize(
    "name", ["planar3_excitation.csv", "panda_excitation.mcap", "planar3_joints.csv"]
)
def test_log_frames_round_trip(name):
    log = ident.read_log(LOGS / name)
    frame = log.to_frame()
    assert frame.shape[0] == log.n_samples
    back = Log.from_frame(frame)
    assert back.equals(log) and back.metadata == log.metadata
    if log.ddq is None:
        assert not any(c.startswith("ddq_") for c in frame.columns)


def test_log_from_frame_segments_time_index_and_errors():
    log = ident.read_log(LOGS / "planar3_excitation.csv")
    split = log.replace(segments=((0, 1000), (1000, log.n_samples)))
    assert Log.from_frame(split.to_frame()).segments == split.segments
    plain = split.to_frame().set_index("t")
    plain.attrs = {}
    back = Log.from_frame(plain, joint_names=["joint3", "joint1", "joint2"])
    assert back.joint_names == ("joint3", "joint1", "joint2") and len(back.segments) == 1
    np.testing.assert_array_equal(back.q[:, 0], log.q[:, 2])
    from ident.errors import LogError

    with pytest.raises(LogError, match="dq_joint1"):
        Log.from_frame(log.to_frame().drop(columns=["dq_joint1"]))
    with pytest.raises(LogError, match="time"):
        Log.from_frame(log.to_frame().drop(columns=["t"]))


def test_import_ident_stays_light():
    """The names are imported on first use (tests/test_startup_imports.py checks a fresh
    interpreter); here: the module has no eager attribute of the API's."""
    source = (REPO / "ident" / "__init__.py").read_text()
    assert "import_module" in source and "from ident.api" not in source
    assert os.environ.get("IDENT_DATASETS") is None or ident.datasets_dir().is_dir()
