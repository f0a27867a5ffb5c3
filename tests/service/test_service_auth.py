"""With IDENT_API_KEY set, every route and the websocket refuse requests without the key."""

from __future__ import annotations

import re

import pytest
from starlette.testclient import WebSocketDenialResponse

from tests.service.conftest import API_KEY

DUMMY = {
    "log_id": "log-0123456789abcdef",
    "job_id": "est-0123456789abcdef",
    "robot_id": "planar3",
    "name": "wrench.png",
}


def concrete(path: str) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: DUMMY.get(m.group(1), "x"), path)


def every_http_route(app):
    spec = app.openapi()
    routes = [(m.upper(), concrete(path)) for path, ops in spec["paths"].items() for m in ops]
    # the documentation routes and unknown paths too
    return [*routes, ("GET", "/openapi.json"), ("GET", "/docs"), ("GET", "/no/such/path")]


def test_every_route_needs_the_key(keyed_client):
    routes = every_http_route(keyed_client.app)
    assert len(routes) >= 14
    for method, path in routes:
        for headers in ({}, {"X-API-Key": "wrong"}, {"X-API-Key": ""}):
            r = keyed_client.request(method, path, headers=headers)
            assert r.status_code == 401, (method, path, headers, r.status_code)
            assert "API key" in r.json()["detail"]
        ok = keyed_client.request(method, path, headers={"X-API-Key": API_KEY})
        assert ok.status_code != 401, (method, path)


def test_websocket_needs_the_key(keyed_client):
    with pytest.raises(WebSocketDenialResponse) as denied:
        with keyed_client.websocket_connect("/stream/identify"):
            pass
    assert denied.value.status_code == 401
    with pytest.raises(WebSocketDenialResponse):
        with keyed_client.websocket_connect("/stream/identify", headers={"X-API-Key": "nope"}):
            pass
    with keyed_client.websocket_connect("/stream/identify", headers={"X-API-Key": API_KEY}) as ws:
        ws.send_json({"type": "config", "robot": "no-such-robot"})
        assert ws.receive_json()["type"] == "error"  # authenticated: the protocol answers
    with keyed_client.websocket_connect(f"/stream/identify?api_key={API_KEY}") as ws:
        ws.send_json({"type": "config", "robot": "no-such-robot"})
        assert ws.receive_json()["code"] == 4400


def test_no_key_configured_means_open(client):
    assert client.get("/health").status_code == 200
    assert client.get("/robots").status_code == 200


def test_openapi_documents_the_key(keyed_client):
    spec = keyed_client.get("/openapi.json", headers={"X-API-Key": API_KEY}).json()
    schemes = spec["components"]["securitySchemes"]
    assert any(s.get("name") == "X-API-Key" and s.get("in") == "header" for s in schemes.values())
