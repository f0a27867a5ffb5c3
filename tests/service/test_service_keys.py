"""Several API keys (IDENT_API_KEY, IDENT_API_KEYS_FILE, IDENT_API_KEYS): parsing and who each
key names, in process (TestClient)."""

from __future__ import annotations

import hashlib
import json

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from pydantic import ValidationError

from ident_service.app import create_app
from ident_service.deps import PrincipalDep
from ident_service.middleware import ApiKeyMiddleware
from ident_service.principals import (
    PUBLIC,
    KeyRing,
    KeysError,
    Principal,
    parse_keys_env,
    read_keys_file,
)
from ident_service.settings import Settings

ALICE, BOB, ROOT = "alice-key-0123456789", "bob-key-0123456789", "root-key-0123456789"


def digest(key: str) -> str:
    return "sha256:" + hashlib.sha256(key.encode()).hexdigest()


def write(path, data) -> str:
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def test_a_yaml_keys_file_with_clear_and_digest_keys(tmp_path):
    path = tmp_path / "keys.yaml"
    path.write_text(
        f"- name: alice\n  key: {ALICE}\n- name: root\n  key: {digest(ROOT)}\n  admin: true\n"
    )
    ring = KeyRing.build(file_entries=read_keys_file(path))
    assert ring.names == ["alice", "root"]
    assert ring.identify(ALICE.encode()) == Principal("alice", admin=False)
    assert ring.identify(ROOT.encode()) == Principal("root", admin=True)
    assert ring.identify(digest(ROOT).encode()) is None  # the digest is not the key
    assert ring.identify(b"") is None and ring.identify(b"nope") is None


def test_a_json_keys_file_and_the_keys_variable(tmp_path):
    path = write(tmp_path / "keys.json", {"keys": [{"name": "alice", "key": ALICE}]})
    settings = Settings(data_dir=tmp_path, api_keys_file=path, api_keys=f"bob:{digest(BOB)}",
                        api_key=ROOT)  # fmt: skip
    ring = settings.keyring
    assert ring.names == ["default", "alice", "bob"]
    assert ring.identify(ROOT.encode()) == Principal("default", admin=True)
    assert ring.identify(BOB.encode()) == Principal("bob", admin=False)
    assert Settings(data_dir=tmp_path).keyring is None  # no key: an open service


@pytest.mark.parametrize(
    ("content", "words"),
    [
        ("- name: alice\n  key: [unclosed\n", "not valid YAML or JSON"),
        ("{}", "non-empty list"),
        ("[]", "non-empty list"),
        ("- just-a-string\n", "entry 1: expected a mapping"),
        (f"- name: alice\n  key: {ALICE}\n  role: x\n", "unknown fields ['role']"),
        ("- name: alice\n", "entry 1: missing key"),
        ("- name: 'a b'\n  key: 0123456789\n", "name must be"),
        ("- name: alice\n  key: short\n", "shorter than 8"),
        ("- name: alice\n  key: sha256:abc\n", "64 hex digits"),
        (f"- name: alice\n  key: {ALICE}\n  admin: yes-please\n", "admin must be true or false"),
        (f"- name: a\n  key: {ALICE}\n- name: a\n  key: {BOB}\n", "'a' is given twice"),
        (f"- name: a\n  key: {ALICE}\n- name: b\n  key: {digest(ALICE)}\n", "same key"),
    ],
)
def test_a_malformed_keys_file_is_a_settings_error(tmp_path, content, words):
    path = write(tmp_path / "keys.yaml", content)
    with pytest.raises(ValidationError) as raised:
        Settings(data_dir=tmp_path, api_keys_file=path)
    (error,) = raised.value.errors()
    assert error["loc"] == ("api_keys_file",) and words in error["msg"], error["msg"]
    assert ALICE not in error["msg"] and BOB not in error["msg"]  # no secret in the message


def test_a_missing_keys_file_is_a_settings_error(tmp_path):
    with pytest.raises(ValidationError, match="cannot be read"):
        Settings(data_dir=tmp_path, api_keys_file=str(tmp_path / "none.yaml"))


def test_the_keys_variable_refuses_malformed_pairs_and_duplicates(tmp_path):
    assert [e.principal for e in parse_keys_env(f" alice:{ALICE} , bob:{BOB},")] == [
        Principal("alice"),
        Principal("bob"),
    ]
    for text, words in [("alice", "not name:key"), (",", "name:key pairs"),
                        (f"alice:{ALICE},alice:{BOB}", "given twice"),
                        (f"default:{ALICE}", "given twice")]:  # fmt: skip
        with pytest.raises((KeysError, ValidationError), match=words):
            Settings(data_dir=tmp_path, api_keys=text, api_key=ROOT)
    path = write(tmp_path / "k.json", [{"name": "alice", "key": ALICE}])
    with pytest.raises(ValidationError, match="same key"):  # across the sources
        Settings(data_dir=tmp_path, api_keys_file=path, api_keys=f"bob:{ALICE}")


def test_the_middleware_puts_the_principal_on_the_scope():
    app = FastAPI()

    @app.get("/whoami")
    def whoami(principal: PrincipalDep) -> dict:
        return {"name": principal.name, "admin": principal.admin}

    @app.get("/public")
    def public(principal: PrincipalDep) -> dict:
        return {"public": principal == PUBLIC}

    ring = KeyRing.build(single=ROOT, env_entries=parse_keys_env(f"alice:{ALICE}"))
    app.add_middleware(ApiKeyMiddleware, keyring=ring, public=frozenset({"/public"}))
    with TestClient(app) as client:
        assert client.get("/whoami", headers={"X-API-Key": ALICE}).json() == {
            "name": "alice",
            "admin": False,
        }
        assert client.get("/whoami", headers={"X-API-Key": ROOT}).json()["name"] == "default"
        assert client.get("/whoami", headers={"X-API-Key": BOB}).status_code == 401
        assert client.get("/public").json() == {"public": True}
        assert client.get("/public", headers={"X-API-Key": ALICE}).json() == {"public": False}


def test_every_key_opens_the_service_and_the_websocket(tmp_path):
    path = write(tmp_path / "keys.json", [{"name": "alice", "key": digest(ALICE)}])
    settings = Settings(data_dir=tmp_path / "data", api_keys_file=path, api_keys=f"bob:{BOB}")
    with TestClient(create_app(settings)) as client:
        for key in (ALICE, BOB):
            assert client.get("/logs", headers={"X-API-Key": key}).status_code == 200
            with client.websocket_connect(f"/stream/identify?api_key={key}") as ws:
                ws.send_json({"type": "config", "robot": "no-such-robot"})
                assert ws.receive_json()["code"] == 4400  # authenticated: the protocol answers
        assert client.get("/logs", headers={"X-API-Key": digest(ALICE)}).status_code == 401
        assert client.get("/logs").status_code == 401
        assert client.get("/web/config.json").json() == {"key_required": True}
