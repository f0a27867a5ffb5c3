"""GET /health, /robots: built-ins, bundled and uploaded URDFs, bad uploads."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident.robot import datasets_dir, load_robot


def test_health(client):
    r = client.get("/health")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok" and body["database"] == "sqlite"
    assert body["jobs_running"] == 0 and body["jobs_queued"] == 0


def test_list_and_read_builtin_robots(client):
    r = client.get("/robots")
    assert r.status_code == 200
    ids = [x["id"] for x in r.json()["items"]]
    assert ids[0] == "planar3" and "panda" in ids
    one = client.get("/robots/planar3").json()
    assert one["joint_names"] == ["joint1", "joint2", "joint3"]
    assert one["sensor"]["axes"] == ["fx", "fy", "tz"]
    assert one["source"] == "builtin" and one["has_nominal"]
    panda = client.get("/robots/panda").json()
    assert panda["source"] == "bundled" and panda["n_joints"] == load_robot("panda").n_joints


def test_unknown_robot_is_404_with_message(client):
    r = client.get("/robots/no-such-robot")
    assert r.status_code == 404
    assert "unknown robot" in r.json()["detail"] and r.json()["error"] == "NotFound"
    assert client.get("/robots/..%2F..%2Fetc").status_code in (404, 422)


def test_upload_urdf_with_sensor(client, settings):
    urdf = (datasets_dir() / "robots" / "rpr.urdf").read_bytes()
    sensor = {"axes": ["fx", "fy", "tz"], "xyz": [0, 0, -0.05], "rpy": [0, 0, 3.0], "sign": -1}
    r = client.post(
        "/robots",
        files={"file": ("../../../etc/passwd", urdf, "application/xml")},
        data={"sensor": json.dumps(sensor), "name": "my-rpr"},
    )
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["source"] == "uploaded" and body["name"] == "my-rpr"
    # the one sensor schema (as `ident identify --sensor FILE`), in and out
    assert body["sensor"]["axes"] == ["fx", "fy", "tz"] and body["sensor"]["sign"] == -1
    assert body["sensor"]["xyz"] == [0, 0, -0.05]
    assert np.allclose(body["sensor"]["rpy"], [0, 0, 3.0], atol=1e-12)
    assert body["joint_kinds"] == [j.kind for j in load_robot("rpr").joints]
    again = client.get(f"/robots/{body['id']}").json()
    assert again == body
    assert body["id"] in [x["id"] for x in client.get("/robots").json()["items"]]
    # stored under its content hash, never under the user's name
    stored = list((settings.data_dir / "blobs").rglob("*.urdf"))
    assert len(stored) == 1 and stored[0].stem == __import__("hashlib").sha256(urdf).hexdigest()
    assert not (settings.data_dir / "etc").exists()


@pytest.mark.parametrize(
    ("content", "form", "message"),
    [
        (b"not xml at all", {}, "not a URDF"),
        (b"<robot name='x'><link name='a'/><joint", {}, "does not parse"),
        (b"<robot name='x'><link name='base'/></robot>", {}, "no moving joints"),
        (None, {"sensor": "{not json"}, "must be JSON"),
        (None, {"sensor": json.dumps({"axes": ["fq"]})}, "invalid sensor"),
        (None, {"sensor": json.dumps({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]})}, "rpy"),
        (None, {"sensor": json.dumps({"translation": [0, 0, 0]})}, "give the pose as xyz"),
        (None, {"sensor": json.dumps({"xyz": [0, 0]})}, "invalid sensor"),
        (None, {"sensor": json.dumps({"frame": "no_such_link"})}, "no_such_link"),
        (None, {"gravity": "[0, 0]"}, "gravity"),
    ],
)
def test_bad_robot_uploads_are_422_and_store_nothing(client, settings, content, form, message):
    urdf = content if content is not None else (datasets_dir() / "robots" / "rpr.urdf").read_bytes()
    r = client.post("/robots", files={"file": ("r.urdf", urdf)}, data=form)
    assert r.status_code == 422, r.text
    assert message in r.json()["detail"]
    assert [x["source"] for x in client.get("/robots").json()["items"]].count("uploaded") == 0
    assert not list((settings.data_dir / "blobs").rglob("*.urdf"))
    assert not [p for p in (settings.data_dir / "tmp").rglob("*") if p.is_file()]


def test_uploaded_robot_matches_the_library(client):
    urdf = (datasets_dir() / "robots" / "panda.urdf").read_bytes()
    body = client.post("/robots", files={"file": ("p.urdf", urdf)}).json()
    ref = load_robot("panda")
    assert body["joint_names"] == list(ref.joint_names)
    assert np.allclose(body["gravity"], ref.gravity)


def test_an_uploaded_sensor_is_the_cli_sensor_file(client, tmp_path):
    """POST /robots takes and answers the one sensor schema: the robot it makes stands on the
    sensor `ident identify --robot FILE --sensor SENSOR` mounts it on."""
    from ident.robot import RobotMount, read_sensor_file, sensor_words

    path = datasets_dir() / "robots" / "rpr.urdf"
    words = {"xyz": [0.01, -0.02, -0.05], "rpy": [0.1, -0.2, 3.0], "sign": -1, "axes": ["fx", "tz"]}
    sensor_file = tmp_path / "sensor.json"
    sensor_file.write_text(json.dumps(words))
    cli = RobotMount.parse(sensor=read_sensor_file(sensor_file)).apply(load_robot(path)).sensor
    body = client.post(
        "/robots",
        files={"file": ("rpr.urdf", path.read_bytes())},
        data={"sensor": json.dumps(words)},
    ).json()
    assert body["sensor"] == sensor_words(cli)
    np.testing.assert_allclose(body["sensor"]["rpy"], words["rpy"], atol=1e-12)
    np.testing.assert_allclose(body["sensor"]["xyz"], words["xyz"], atol=0)
    assert client.get(f"/robots/{body['id']}").json()["sensor"] == body["sensor"]
