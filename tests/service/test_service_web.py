"""The web page's routes (``ident_service.routers.web``): the page and its assets open without the
key, the example logs by their names only, a stored log's rows in the stream's column order."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ident.identification.options import OPTION
from ident.ingest import read_log
from ident.robot import datasets_dir, planar3
from ident_service.routers.web import WEB_DIR
from tests.service.conftest import API_KEY

KEY = {"X-API-Key": API_KEY}
EXAMPLES = datasets_dir() / "logs"
CSV = EXAMPLES / "planar3_excitation.csv"


def stored(client, path=CSV, headers=KEY) -> str:
    r = client.post("/logs", files={"file": (path.name, path.read_bytes())}, headers=headers)
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def test_the_page_and_its_assets_answer_without_the_key(keyed_client):
    page = keyed_client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert not re.findall(r"https?://", page.text), "the page must not load from the network"
    assets = re.findall(r'(?:src|href)="(/web/[^"]+)"', page.text)
    assert {a.rsplit("/", 1)[-1] for a in assets} >= {"app.js", "style.css", "favicon.svg"}
    for asset in assets:
        r = keyed_client.get(asset)
        assert r.status_code == 200 and r.content, asset
    js = keyed_client.get("/web/app.js")
    assert js.headers["content-type"].startswith("text/javascript")  # an ES module needs it
    for name in ("api.js", "chart.js", "stream.js"):  # the modules app.js imports
        assert f'"./{name}"' in js.text, name
        r = keyed_client.get(f"/web/{name}")
        assert r.status_code == 200 and "export" in r.text, name
        assert not re.findall(r"\bimport\s.*https?://", r.text), name
    assert keyed_client.get("/web/style.css").headers["content-type"].startswith("text/css")
    assert keyed_client.get("/web/config.json").json() == {"key_required": True}


def test_the_page_says_when_no_key_is_needed(client):
    assert client.get("/web/config.json").json() == {"key_required": False}
    assert client.get("/examples").status_code == 200


def test_only_get_of_the_page_is_public(keyed_client):
    assert keyed_client.head("/").status_code == 200
    assert keyed_client.head("/web/app.js").status_code == 200
    assert keyed_client.post("/").status_code == 401
    assert keyed_client.post("/web/app.js").status_code == 401
    assert keyed_client.get("/webx").status_code == 401  # a prefix is a folder, not a string


def test_every_asset_is_a_file_of_the_folder_and_nothing_else(keyed_client):
    for name in sorted(p.name for p in WEB_DIR.iterdir() if p.is_file()):
        assert keyed_client.get(f"/web/{name}").status_code == 200, name
    for path in (
        "/web/../robots",
        "/web/%2e%2e/robots",
        "/web/..%2Fapp.py",
        "/web/%2e%2e%2frouters%2fweb.py",
        "/web/nothing.js",
        "/web/",
        "/web",
    ):
        r = keyed_client.get(path)
        assert r.status_code in (401, 404, 422), (path, r.status_code)
        assert r.status_code != 200 and "planar3" not in r.text, path


@pytest.mark.parametrize("path", ["/choices", "/examples", f"/examples/{CSV.name}"])
def test_the_data_routes_need_the_key(keyed_client, path):
    assert keyed_client.get(path).status_code == 401
    assert keyed_client.get(path, headers={"X-API-Key": "wrong"}).status_code == 401
    assert keyed_client.get(path, headers=KEY).status_code == 200


def test_the_rows_need_the_key(keyed_client):
    log_id = stored(keyed_client)
    path = f"/logs/{log_id}/rows?robot=planar3"
    assert keyed_client.get(path).status_code == 401
    assert keyed_client.get(path, headers=KEY).status_code == 200


def test_choices_are_the_one_table_s(client):
    choices = client.get("/choices").json()
    assert choices["method"]["default"] == OPTION["method"].default == "wls"
    assert choices["method"]["choices"] == list(OPTION["method"].choices)
    assert choices["method"]["stream_choices"] == list(OPTION["method"].stream_choices)
    assert "constrained" not in choices["method"]["stream_choices"]
    assert choices["model"]["default"] == "wrench"
    assert {"wrench", "torque", "combined"} <= set(choices["model"]["choices"])
    assert choices["report_every"] == OPTION["report_every"].default


def test_the_examples_are_the_bundled_logs(client):
    items = client.get("/examples").json()["items"]
    expected = sorted(p.name for p in EXAMPLES.iterdir() if p.suffix in (".csv", ".mcap"))
    assert [i["name"] for i in items] == expected
    assert "README.md" not in [i["name"] for i in items]
    for item in items:
        r = client.get(f"/examples/{item['name']}")
        assert r.status_code == 200, item
        assert r.content == (EXAMPLES / item["name"]).read_bytes()
        assert len(r.content) == item["size"]
        assert item["format"] == item["name"].rsplit(".", 1)[1]
    assert client.get(f"/examples/{CSV.name}").headers["content-type"].startswith("text/csv")


@pytest.mark.parametrize(
    ("name", "status"),
    [
        ("README.md", 404),  # in the folder, not a log
        ("__init__.py", 422),
        ("planar3.urdf", 404),
        ("..%2Frobots%2Fplanar3.urdf", 404),
        ("%2e%2e", 422),
        (".hidden.csv", 422),
    ],
)
def test_an_example_not_in_the_listing_is_refused(client, name, status):
    r = client.get(f"/examples/{name}")
    assert r.status_code == status, (name, r.status_code, r.text)
    assert r.json()["detail"]


def test_an_example_uploads_as_the_log_it_is(client):
    data = client.get(f"/examples/{CSV.name}").content
    log = client.post("/logs", files={"file": (CSV.name, data)}).json()
    assert log["filename"] == CSV.name and log["summary"]["log"]["samples"] == 3001


def test_rows_are_the_log_in_the_stream_s_columns(client):
    log_id = stored(client)
    r = client.get(f"/logs/{log_id}/rows", params={"robot": "planar3"})
    assert r.status_code == 200 and r.headers["content-type"] == "application/octet-stream"
    columns = r.headers["x-ident-columns"].split(",")
    width = int(r.headers["x-ident-row-width"])
    rows = np.frombuffer(r.content, dtype="<f8").reshape(-1, width)
    log = read_log(CSV, robot=planar3())
    assert rows.shape == (log.n_samples, width) == (int(r.headers["x-ident-rows"]), 10)
    np.testing.assert_array_equal(rows, np.column_stack([log.t, log.q, log.dq, log.wrench]))
    assert float(r.headers["x-ident-dt"]) == log.dt
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json({"type": "config", "robot": "planar3"})
        ready = ws.receive_json()
    assert columns == ready["columns"] and width == ready["row_width"]


@pytest.mark.parametrize(
    ("model", "filter", "groups"),
    [("combined", None, ("tau",)), ("torque", None, ("tau",)), ("wrench", "none", ("ddq",))],
)
def test_rows_follow_the_model_and_filter(client, model, filter, groups):
    log_id = stored(client)
    params = {"robot": "planar3", "model": model, "format": "json"}
    config = {"type": "config", "robot": "planar3", "model": model}
    if filter is not None:
        params["filter"] = config["filter"] = filter
    r = client.get(f"/logs/{log_id}/rows", params=params)
    assert r.status_code == 200, r.text
    body = r.json()
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json(config)
        ready = ws.receive_json()
    assert ready["type"] == "ready", ready
    assert body["columns"] == ready["columns"] and body["row_width"] == ready["row_width"]
    log = read_log(CSV, robot=planar3())
    rows = np.asarray(body["rows"])
    assert rows.shape == (body["n_rows"], body["row_width"])
    assert rows.shape == (log.n_samples, len(ready["columns"]))
    for group in groups:
        at = ready["columns"].index(f"{group}_joint1")
        np.testing.assert_array_equal(rows[:, at : at + 3], getattr(log, group))
    assert body["dt"] == log.dt


def test_rows_of_a_log_without_what_the_model_needs_are_refused(client):
    joints = EXAMPLES / "planar3_joints.csv"  # joints only, no wrench
    log_id = stored(client, joints)
    r = client.get(f"/logs/{log_id}/rows", params={"robot": "planar3"})
    assert r.status_code == 422, r.text
    assert "wrench" in r.json()["detail"]


def test_rows_errors_name_what_is_wrong(client):
    log_id = stored(client)
    assert client.get("/logs/log-0123456789abcdef/rows?robot=planar3").status_code == 404
    assert client.get(f"/logs/{log_id}/rows").status_code == 422  # the robot is required
    r = client.get(f"/logs/{log_id}/rows?robot=no-such-robot")
    assert r.status_code == 404 and "no-such-robot" in r.json()["detail"]
    assert client.get(f"/logs/{log_id}/rows?robot=planar3&model=nope").status_code == 422
    assert client.get(f"/logs/{log_id}/rows?robot=planar3&format=xml").status_code == 422
    assert client.get(f"/logs/{log_id}/rows?robot=planar3&other=1").status_code == 422
    r = client.get(f"/logs/{log_id}/rows?robot=panda")  # the planar3 log's joints are not panda's
    assert r.status_code == 422 and r.json()["detail"]


def test_every_file_of_the_page_ships_in_the_wheel():
    """setup.py lists ``ident_service.web`` as a (data) package and pyproject.toml's package
    data takes its files by suffix: a new kind of asset must be added there."""
    import fnmatch
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    assert '"ident_service.web"' in (root / "setup.py").read_text()
    patterns = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]["ident_service.web"]
    for path in WEB_DIR.iterdir():
        assert any(fnmatch.fnmatch(path.name, p) for p in patterns), path.name
