"""Property-based tests of the HTTP API from its own OpenAPI document (schemathesis).

Positive and negative cases for every operation; none may produce a 5xx, every 4xx carries a
message, and the data stored before the run is intact after it.
"""

from __future__ import annotations

from collections import Counter

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode

from service.app import create_app
from service.settings import Settings
from tests.service.logdata import write_exciting_log

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def seeded(tmp_path_factory):
    root = tmp_path_factory.mktemp("schemathesis")
    app = create_app(Settings(data_dir=root / "data", max_upload_mb=1.0))
    log = write_exciting_log(root / "seed.csv", duration=0.5)
    with TestClient(app) as client:  # runs the lifespan: storage and workers are up
        stored = client.post("/logs", files={"file": ("seed.csv", log.read_bytes())}).json()
        yield app, client, stored


@pytest.mark.parametrize(
    ("mode", "examples"), [(GenerationMode.POSITIVE, 450), (GenerationMode.NEGATIVE, 250)]
)
def test_no_server_errors(seeded, mode, examples):
    app, client, stored = seeded
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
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
        response = case.call()
        counts[case.operation.label] += 1
        statuses[response.status_code] += 1
        assert response.status_code < 500, (
            case.operation.label,
            response.status_code,
            response.text[:500],
        )
        if 400 <= response.status_code < 500:
            body = response.json()
            assert body.get("detail"), (case.operation.label, response.text[:300])

    run()
    total = sum(counts.values())
    assert total >= examples, counts
    assert len(counts) >= 10, counts  # every operation was exercised, not just one
    # what was stored before is still there, unchanged
    assert client.get(f"/logs/{stored['id']}").json() == stored
    print(f"{mode.value}: {total} cases over {len(counts)} operations, statuses {dict(statuses)}")
