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


PUBLIC = {("GET", "/health"), ("GET", "/health/live"), ("GET", "/openapi.json"), ("GET", "/docs")}
"""Open without the key by default (IDENT_PUBLIC_HEALTH, IDENT_PUBLIC_DOCS)."""


@pytest.fixture
def closed_client(tmp_path):
    """A keyed service whose health and documentation need the key too."""
    from fastapi.testclient import TestClient

    from ident_service.app import create_app
    from ident_service.settings import Settings

    settings = Settings(data_dir=tmp_path / "closed", api_key=API_KEY, public_health=False,
                        public_docs=False)  # fmt: skip
    with TestClient(create_app(settings)) as c:
        yield c


def test_every_route_needs_the_key(closed_client):
    _every_route_needs_the_key(closed_client, every_http_route(closed_client.app))


def test_every_route_but_health_and_docs_needs_the_key_by_default(keyed_client):
    routes = every_http_route(keyed_client.app)
    assert PUBLIC <= set(routes)
    _every_route_needs_the_key(keyed_client, [r for r in routes if r not in PUBLIC])
    for method, path in PUBLIC:
        assert keyed_client.request(method, path).status_code == 200, path
    # public means GET/HEAD of exactly those paths
    assert keyed_client.post("/health").status_code == 401
    assert keyed_client.get("/health/x").status_code == 401
    assert keyed_client.get("/docsx").status_code == 401


def _every_route_needs_the_key(keyed_client, routes):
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
