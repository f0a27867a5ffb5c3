"""Property-based tests of the HTTP API from its own OpenAPI document (schemathesis), against a
real ``ident serve`` (uvicorn) on loopback, with schemathesis's checks on.

Positive and negative cases for every operation. Every response must conform to the document:
a documented status code, content type and headers, a body valid against the response schema
(``response_schema_conformance``), invalid requests rejected, the API key enforced; none may
be a 5xx; every 4xx carries a message; the data stored before the run is intact after it. Only
``positive_data_acceptance`` is off: a schema-valid upload can still be a file that is not a log
or a URDF (422), which no schema can say.
"""

from __future__ import annotations

from collections import Counter

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode
from schemathesis.checks import positive_data_acceptance

from tests.service.conftest import API_KEY
from tests.service.logdata import write_exciting_log

pytestmark = pytest.mark.slow
HEADERS = {"X-API-Key": API_KEY}


@pytest.fixture(scope="module")
def seeded(tmp_path_factory):
    from tests.service.conftest import LiveServer

    root = tmp_path_factory.mktemp("schemathesis")
    server = LiveServer(root / "data", {"IDENT_API_KEY": API_KEY, "IDENT_MAX_UPLOAD_MB": "1"})
    server.start()
    log = write_exciting_log(root / "seed.csv", duration=0.5)
    try:
        with httpx.Client(base_url=server.url, headers=HEADERS, timeout=60) as client:
            stored = client.post("/logs", files={"file": ("seed.csv", log.read_bytes())}).json()
            schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json", headers=HEADERS)
            yield server, client, schema, stored
    finally:
        server.stop()


@pytest.mark.parametrize(
    ("mode", "examples"), [(GenerationMode.POSITIVE, 400), (GenerationMode.NEGATIVE, 250)]
)
def test_responses_conform_to_the_schema(seeded, mode, examples):
    server, client, schema, stored = seeded
    counts: Counter[str] = Counter()
    statuses: Counter[int] = Counter()

    @given(case=schema.as_strategy(generation_mode=mode))
    @settings(
        max_examples=examples,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    def run(case):
        # the real key replaces the generated one, unless a negative case dropped the header
        # (then the request must be refused: re-adding the key would make it a valid one)
        keyed = mode is GenerationMode.POSITIVE or "X-API-Key" in (case.headers or {})
        response = case.call_and_validate(
            base_url=server.url,
            headers=HEADERS if keyed else None,
            excluded_checks=[positive_data_acceptance],
        )
        counts[case.operation.label] += 1
        statuses[response.status_code] += 1
        assert response.status_code < 500, (case.operation.label, response.text[:500])
        if 400 <= response.status_code < 500:
            body = response.json()
            assert body.get("detail") and body.get("error"), (case.operation.label, body)

    run()
    total = sum(counts.values())
    assert total >= examples, counts
    assert len(counts) >= 10, counts  # every operation was exercised, not just one
    if mode is GenerationMode.POSITIVE:
        assert statuses[200] + statuses[201] >= 20, statuses  # and some requests succeeded
    else:
        assert statuses[422] + statuses[401] >= examples // 2, statuses  # rejected
    assert client.get(f"/logs/{stored['id']}").json() == stored  # stored data unchanged
    print(f"{mode.value}: {total} cases over {len(counts)} operations, statuses {dict(statuses)}")
