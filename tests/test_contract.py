"""One contract (issue 19): the same options, defaults and words in the CLI, the Python API, the
HTTP API and the websocket.

The table of options (:data:`ident.identification.options.OPTIONS`) is checked against every
front end both ways: each option of the table is in the front ends it names, under its name and
with its default (and choices); each option of a front end is in the table. Then the same
identification through the four front ends gives the same numbers, and the words they share
(the method, the sensor schema, the trajectory grammar, the report, the error labels) mean the
same everywhere.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import typing
from pathlib import Path

import numpy as np
import pytest
import typer.main
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from typer.testing import CliRunner

from ident.cli import app
from ident.identification import METHODS, IdentifyConfig, RowSpec, StreamIdentifier, identify
from ident.identification.options import FRONT_ENDS, OPTION, OPTIONS, REQUIRED, in_front
from ident.identification.words import (
    DEFAULT_METHOD,
    METHOD_NAMES,
    MODEL_NAMES,
    STREAM_METHODS,
)
from ident.ingest import LogMapping, read_log
from ident.robot import RobotMount, datasets_dir, planar3
from ident_service.app import create_app
from ident_service.schemas import EstimateRequest, SensorOut, SensorSpec
from ident_service.settings import Settings
from ident_service.stream_protocol import StreamConfig
from tests.service.waiting import wait

LOG = datasets_dir() / "logs" / "planar3_excitation.mcap"
REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


def cli_params() -> dict[str, typing.Any]:
    """The parameters of ``ident identify`` by their flag (``--armature/--no-armature`` for a
    flag with its negation) or ``LOGS`` for the argument."""
    command = typer.main.get_command(app).commands["identify"]
    out = {}
    for param in command.params:
        if param.param_type_name == "argument":
            out[param.name.upper()] = param
        else:
            out["/".join([param.opts[0], *param.secondary_opts])] = param
    return out


def plain(output: str) -> str:
    """Click's usage box as one line of words (the box drawn by rich wraps at 80 columns)."""
    return " ".join(output.translate({ord(c): " " for c in "│╭╮╰╯─"}).split())


def empty(value) -> bool:
    return value is None or value == [] or value == {} or value == ()


def same_default(option, value, front: str) -> bool:
    """Whether ``value`` is ``option``'s default in ``front`` (an empty mapping or list being
    the None of an option that holds one)."""
    expected = option.default_in(front)
    if expected is REQUIRED:
        return value is REQUIRED
    if option.type in ("mapping", "list") and empty(expected) and empty(value):
        return True
    return value == expected and type(value) is type(expected)


def pydantic_default(field):
    if field.is_required():
        return REQUIRED
    if field.default_factory is not None:
        return field.default_factory()
    return field.default


def literal_words(annotation) -> set[str]:
    """The strings of a ``Literal[...]`` annotation (inside ``| None`` too)."""
    if typing.get_origin(annotation) is typing.Literal:
        return {a for a in typing.get_args(annotation) if isinstance(a, str)}
    return set().union(*(literal_words(a) for a in typing.get_args(annotation)))


# -- the table against every front end, both ways -----------------------------------------------


def test_the_table_names_every_front_end_and_its_own_words():
    assert len({o.name for o in OPTIONS}) == len(OPTIONS)
    assert set(FRONT_ENDS) == {"cli", "http", "ws", "python"}
    for option in OPTIONS:
        assert option.name.isidentifier() and option.name == option.name.lower(), option.name
        assert option.help.strip() and option.help == option.help.strip(), option.name
        if option.cli is None or option.http_field is None or option.ws_field is None:
            # a front end without it says why (unless only the websocket lacks a log's option)
            assert option.why or option.ws_field is None or option.python, option.name
        assert set(option.defaults) <= set(FRONT_ENDS), option.name
        assert not option.defaults or option.why, f"{option.name}: a different default says why"
        if option.choices and not option.required and option.default_in("cli") is not None:
            assert option.default_in("cli") in option.choices, option.name
    assert tuple(METHODS) == METHOD_NAMES  # the light copy of the names is the method table's
    assert STREAM_METHODS == tuple(m for m in METHOD_NAMES if m not in ("constrained", "irls"))
    from ident.baseparams import ALL_MODELS

    assert MODEL_NAMES == ALL_MODELS


@pytest.mark.parametrize("option", in_front("cli"), ids=lambda o: o.name)
def test_every_cli_option_of_the_table_is_the_cli_option(option):
    param = cli_params().get(option.cli)
    assert param is not None, f"ident identify has no {option.cli}"
    default = REQUIRED if param.required else param.default
    assert same_default(option, default, "cli"), (option.name, default)
    assert param.help == option.help, f"{option.cli}: help not from the table"
    if option.choices:  # a word not among them: a usage error naming the likely one
        word = option.choices[0]
        args = ["identify", str(LOG), "--robot", "planar3", "--out", "-", option.cli, word + "x"]
        result = runner.invoke(app, args)
        assert result.exit_code == 2, result.output
        assert f"did you mean {word!r}" in plain(result.output), result.output


@pytest.mark.parametrize("option", in_front("http"), ids=lambda o: o.name)
def test_every_http_option_of_the_table_is_the_request_field(option):
    field = EstimateRequest.model_fields.get(option.http_field)
    assert field is not None, f"POST /estimates has no field {option.http_field!r}"
    assert same_default(option, pydantic_default(field), "http"), (option.name, field.default)
    if option.choices:
        assert literal_words(field.annotation) == set(option.choices), option.name


@pytest.mark.parametrize("option", in_front("ws"), ids=lambda o: o.name)
def test_every_websocket_option_of_the_table_is_the_config_field(option):
    field = StreamConfig.model_fields.get(option.ws_field)
    assert field is not None, f"the websocket's first message has no {option.ws_field!r}"
    assert same_default(option, pydantic_default(field), "ws"), (option.name, field.default)
    if option.choices:
        words = option.stream_choices or option.choices
        assert literal_words(field.annotation) == set(words), option.name


PARSERS = {
    "RowSpec.parse": RowSpec.parse,
    "LogMapping.parse": LogMapping.parse,
    "RobotMount.parse": RobotMount.parse,
}


@pytest.mark.parametrize("option", in_front("python"), ids=lambda o: o.name)
def test_every_python_option_of_the_table_is_the_keyword(option):
    where = option.python
    default = option.default_in("python")
    if where == "IdentifyConfig":
        fields = {f.name: f for f in dataclasses.fields(IdentifyConfig)}
        assert option.name in fields, f"IdentifyConfig has no {option.name}"
        assert same_default(option, fields[option.name].default, "python"), option.name
        assert "choices" in inspect.signature(identify).parameters  # identify(..., **choices)
    elif where == "identify":
        assert option.name in inspect.signature(identify).parameters
    else:
        parse = PARSERS[where]
        assert option.name in inspect.signature(parse).parameters, f"{where} has no {option.name}"
        # the parser's default (often None: "the default") means the table's default
        assert parse() == parse(**{option.name: default}), option.name


@pytest.mark.parametrize("option", in_front("ws"), ids=lambda o: o.name)
def test_the_websocket_options_are_the_stream_identifiers_keywords(option):
    """The websocket wraps :class:`StreamIdentifier`: its keywords, with the same defaults."""
    keywords = inspect.signature(StreamIdentifier).parameters
    if option.name in ("type", "report_every", "sensor", "sensor_frame", "gravity"):
        assert option.name not in keywords  # the wire's and the mount's, not the identifier's
        return
    assert option.name in keywords, f"StreamIdentifier has no {option.name}"
    if option.required:
        return
    plain, given = (
        StreamIdentifier(planar3()),
        StreamIdentifier(planar3(), **{option.name: option.default_in("ws")}),
    )
    assert plain.spec == given.spec and plain.method is given.method, option.name
    assert plain.dt == given.dt and plain.options == given.options, option.name


IO = ("logs", "robot", "out", "report", "quiet", "cluster", "validate", "wrench")


@pytest.mark.parametrize("option", [o for o in in_front("cli") if o.name not in IO],
                         ids=lambda o: o.name)  # fmt: skip
def test_the_top_level_identify_takes_every_cli_option_as_a_keyword(option):
    """``ident.identify(logs, robot, **words)``: the words of ``ident identify`` in snake_case
    (an unknown one is refused before the logs are looked at, naming the likely one)."""
    import ident
    from ident.errors import InputError

    with pytest.raises(InputError, match="at least one log"):
        ident.identify([], "planar3", **{option.name: option.default})
    with pytest.raises(InputError, match=f"did you mean {option.name!r}"):
        ident.identify([], "planar3", **{option.name + "x": option.default})


def test_no_front_end_option_is_missing_from_the_table():
    names = {o.name for o in OPTIONS}
    cli = {o.cli for o in in_front("cli")}
    assert set(cli_params()) - cli == set(), "ident identify options not in the table"
    http = {o.http_field for o in in_front("http")}
    assert set(EstimateRequest.model_fields) - http == set(), "POST /estimates fields"
    ws = {o.ws_field for o in in_front("ws")}
    assert set(StreamConfig.model_fields) - ws == set(), "websocket config fields"
    config = {o.name for o in OPTIONS if o.python == "IdentifyConfig"}
    assert {f.name for f in dataclasses.fields(IdentifyConfig)} - config == set()
    for where, parse in PARSERS.items():
        taken = {o.name for o in OPTIONS if o.python == where}
        assert set(inspect.signature(parse).parameters) - taken - {"cls"} == set(), where
    stream = set(inspect.signature(StreamIdentifier).parameters) - {"robot"}
    assert stream - names == set() and stream <= ws


def test_method_is_one_word_with_one_default_everywhere():
    """``POST /estimates`` said ``ols`` and the CLI ``wls``, the websocket ``estimator``."""
    assert OPTION["method"].default == DEFAULT_METHOD == "wls"
    assert cli_params()["--method"].default == DEFAULT_METHOD
    assert EstimateRequest.model_fields["method"].default == DEFAULT_METHOD
    assert StreamConfig.model_fields["method"].default == DEFAULT_METHOD
    assert "estimator" not in StreamConfig.model_fields
    assert IdentifyConfig().method == DEFAULT_METHOD
    assert StreamIdentifier(planar3()).method.name == DEFAULT_METHOD


def test_wls_the_default_is_the_better_estimate_on_noisy_data():
    """Why ``wls``: with the axes' noise unequal (forces in N, the torque in N·m, as real
    sensors), weighting each axis by its own noise gives smaller errors than ``ols``, and with
    equal noise the same (docs/workflows.md, "Which method")."""
    from ident.baseparams import base_parameters
    from tests.estimation.conftest import make_log

    robot = planar3()
    truth = base_parameters(robot).values(robot.nominal)

    def error(method, noise):
        errors = []
        for seed in range(3):
            log = make_log(robot, duration=6.0, wrench_noise=noise, seed=seed)
            est = identify([log], robot, method=method)
            errors.append((est.values - truth) / np.abs(truth))
        return float(np.sqrt(np.mean(np.square(errors))))

    unequal = [0.5, 0.5, 0.02]
    assert error("wls", unequal) < 0.5 * error("ols", unequal)
    equal = [0.2, 0.2, 0.2]
    # the same, within the scatter of three seeds
    assert error("wls", equal) == pytest.approx(error("ols", equal), rel=0.15)


# -- the same identification through every front end ---------------------------------------------


def test_same_estimate_everywhere(tmp_path):
    """The bundled planar3 log, defaults only, through the CLI, the Python API
    (``ident.identification.identify`` with an ``IdentifyConfig()``, and ``ident.identify``),
    ``POST /estimates`` and the websocket: the same values and std, to 1e-12.

    The websocket's default method is the batch one (``wls``: the accumulated batch estimate
    over all samples so far, in constant memory, not a recursive estimator). A stream cannot
    know the log's median step before the samples arrive, so it is given as ``dt`` (a stream's
    input, no identification option), and the samples go in frames of the batch reader's chunk
    (``RowSpec().chunk_size``): the same rows accumulated in the same blocks, the same numbers
    (bit for bit here). Sent in one frame without ``dt``, the values still agree to 1e-14 and
    the std to 1e-10 (the residual sums accumulated in other blocks).
    """
    robot = planar3()
    # the CLI
    out = tmp_path / "cli.json"
    result = runner.invoke(
        app, ["identify", str(LOG), "--robot", "planar3", "--out", str(out), "--quiet"]
    )
    assert result.exit_code == 0, result.output
    cli = json.loads(out.read_text())
    # the Python API
    log = read_log(LOG, robot=robot)
    python = identify([log], robot, IdentifyConfig())
    import ident  # the top-level API: paths and names, the CLI's words as keywords

    top = ident.identify(LOG, "planar3")
    with TestClient(create_app(Settings(data_dir=tmp_path / "data"))) as client:
        # the HTTP API
        log_id = client.post("/logs", files={"file": (LOG.name, LOG.read_bytes())}).json()["id"]
        job = client.post("/estimates", json={"log_ids": [log_id], "robot": "planar3"})
        assert job.status_code == 202, job.text
        http = wait(client, job.json()["id"])
        assert http["status"] == "done", http
        # the websocket
        rows = np.column_stack([log.t, log.q, log.dq, log.wrench])
        with client.websocket_connect("/stream/identify") as ws:
            ws.send_json({"type": "config", "robot": "planar3", "dt": log.dt})
            ready = ws.receive_json()
            assert ready["type"] == "ready" and ready["method"] == DEFAULT_METHOD
            chunk = RowSpec().chunk_size
            for start in range(0, len(rows), chunk):
                ws.send_bytes(rows[start : start + chunk].astype("<f8").tobytes())
            ws.send_json({"type": "end"})
            messages = []  # the reports due every report_every samples, then the final one
            with pytest.raises(WebSocketDisconnect):
                while True:
                    messages.append(ws.receive_json())
            stream = messages[-1]
            assert stream["type"] == "estimate" and stream["n_samples"] == len(rows)
    assert cli["method"] == python.method == http["estimate"]["method"] == DEFAULT_METHOD
    assert cli["names"] == list(python.names) == http["estimate"]["names"] == stream["names"]
    for name, values, std in [
        ("CLI", cli["values"], cli["std"]),
        ("ident.identify", top.values, top.std),
        ("POST /estimates", http["estimate"]["values"], http["estimate"]["std"]),
        ("websocket", stream["values"], stream["std"]),
    ]:
        np.testing.assert_allclose(values, python.values, rtol=1e-12, atol=0, err_msg=name)
        np.testing.assert_allclose(std, python.std, rtol=1e-12, atol=0, err_msg=name)


def test_a_report_has_the_same_files_from_the_cli_and_a_job(tmp_path):
    """Without a held-out log the CLI wrote 2 files and a job 4: now both show measured vs
    predicted on the first log of the fit."""
    folder = tmp_path / "report"
    args = ["identify", str(LOG), "--robot", "planar3", "--out", str(tmp_path / "e.json")]
    result = runner.invoke(app, [*args, "--report", str(folder), "--quiet"])
    assert result.exit_code == 0, result.output
    with TestClient(create_app(Settings(data_dir=tmp_path / "data"))) as client:
        log_id = client.post("/logs", files={"file": (LOG.name, LOG.read_bytes())}).json()["id"]
        job = client.post("/estimates", json={"log_ids": [log_id], "robot": "planar3"})
        job_id = job.json()["id"]
        job = wait(client, job_id)
        job_folder = client.app.state.storage.job_dir(job_id)
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["estimates.png", "residuals.png", "summary.txt", "validation.png"]
    assert sorted(p.name for p in job_folder.iterdir()) == files
    assert job["figures"] == [f for f in files if f.endswith(".png")]
    cli_summary = (folder / "summary.txt").read_text()
    assert "validation" not in cli_summary  # the fit's own log is no held-out validation
    assert "validation" not in (job_folder / "summary.txt").read_text()


# -- the words the front ends share ---------------------------------------------------------------


def test_one_sensor_schema():
    """``POST /robots`` took ``{rotation, translation}``, ``POST /estimates`` and ``--sensor
    FILE`` ``{xyz, rpy}``: now every front end takes (and answers) the keys of a sensor file."""
    from ident.robot.mount import SENSOR_KEYS

    assert tuple(SensorSpec.model_fields) == SENSOR_KEYS
    assert set(SensorOut.model_fields) == set(SENSOR_KEYS) - {"frame"}  # a frame answers a pose
    assert StreamConfig.model_fields["sensor"].annotation == SensorSpec | None
    assert EstimateRequest.model_fields["sensor"].annotation == SensorSpec | None


@pytest.mark.parametrize(
    "text", ["paper", "paper:1", "quintic:0:1:2", "quintic:0,0.5,1:1,0,-1:1.5"]
)
def test_one_trajectory_grammar(tmp_path, text):
    """``quintic:0:1:2`` was a 422 in the API: the CLI's text and the feedforward route are
    read by one parser (``ident.feedforward.trajectory_words``) to the same table."""
    from ident.feedforward import trajectory_words

    robot = planar3()
    estimate = identify([read_log(LOG, robot=robot)], robot)
    path = tmp_path / "e.json"
    estimate.to_json(path)
    out = tmp_path / "table.json"
    args = ["feedforward", str(path), "--robot", "planar3", "--trajectory", text, "--rate", "50"]
    result = runner.invoke(app, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    with TestClient(create_app(Settings(data_dir=tmp_path / "data"))) as client:
        job_id = client.post("/estimates/import", files={"file": ("e.json", path.read_bytes())})
        url = f"/estimates/{job_id.json()['id']}/feedforward"
        by_text = client.post(url, json={"trajectory": text, "rate": 50, "robot": "planar3"})
        assert by_text.status_code == 200, by_text.text
        words = trajectory_words(text)
        by_object = client.post(url, json={"trajectory": words, "rate": 50, "robot": "planar3"})
        assert by_object.status_code == 200, by_object.text
    cli = json.loads(out.read_text())
    assert by_text.json() == by_object.json()
    for key in ("t", "q_d", "dq_d", "ddq_d", "tau_ff"):
        np.testing.assert_array_equal(by_text.json()[key], cli[key], err_msg=key)


def test_a_422_of_the_service_is_labelled_as_the_docs_say(tmp_path):
    """The README's error table says ``ValidationError`` for a 422 of invalid input; the
    service's own checks labelled theirs ``BadRequest`` (the 400 of a broken body)."""
    with TestClient(create_app(Settings(data_dir=tmp_path / "data"))) as client:
        log_id = client.post("/logs", files={"file": (LOG.name, LOG.read_bytes())}).json()["id"]
        own = client.post("/estimates", json={"log_ids": [log_id], "robot": "planar3",
                                              "options": {"bogus": 1}})  # fmt: skip
        schema = client.post("/estimates", json={"log_ids": [log_id], "robot": "planar3",
                                                 "method": "wlss"})  # fmt: skip
        sensor = client.post("/robots", files={"file": ("r.urdf", b"<robot/>")},
                             data={"sensor": json.dumps({"translation": [0, 0, 0]})})  # fmt: skip
    for r in (own, schema, sensor):
        assert r.status_code == 422 and r.json()["error"] == "ValidationError", r.text
    table = (REPO / "service" / "README.md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| 422 |"))
    assert "`ValidationError`" in row
    assert "BadRequest" not in row
