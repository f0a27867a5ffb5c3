"""``deploy/compose.yaml``: the service, a Dask scheduler and two workers from the project's
image, wired together; checked as YAML, and by ``docker compose config`` where it exists."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
COMPOSE = REPO / "deploy" / "compose.yaml"


@pytest.fixture(scope="module")
def compose() -> dict:
    return yaml.safe_load(COMPOSE.read_text())


def _scheduler_port(command: list[str]) -> str:
    return command[command.index("--port") + 1]


def test_every_container_is_the_projects_image(compose):
    services = compose["services"]
    assert set(services) == {"service", "scheduler", "worker"}
    for name, service in services.items():
        assert service["image"] == "ident:latest", name
        build = service["build"]
        assert (COMPOSE.parent / build["context"]).resolve() == REPO, name
        context = COMPOSE.parent / build["context"]  # the Dockerfile is relative to it
        assert (context / build["dockerfile"]).resolve() == REPO / "Dockerfile"


def test_the_dockerfile_installs_the_cluster_extra():
    text = (REPO / "Dockerfile").read_text()
    assert re.search(r"pip install [^\n]*\[cluster\]", text)
    pyproject = (REPO / "pyproject.toml").read_text()
    assert re.search(r'^cluster = \[\n\s+"distributed', pyproject, re.M)


def test_the_scheduler_workers_and_service_are_wired(compose):
    scheduler, worker, service = (compose["services"][n] for n in ("scheduler", "worker",
                                                                   "service"))  # fmt: skip
    assert scheduler["command"][:2] == ["dask", "scheduler"]
    address = f"tcp://scheduler:{_scheduler_port(scheduler['command'])}"
    assert worker["command"][:3] == ["dask", "worker", address]
    assert worker["deploy"]["replicas"] == 2
    assert service["command"] == ["ident", "serve", "--host", "0.0.0.0"]
    assert service["environment"]["IDENT_DASK_SCHEDULER"] == address
    assert "8000:8000" in service["ports"]
    assert service["depends_on"]["scheduler"]["condition"] == "service_healthy"
    assert scheduler["healthcheck"]["test"][0] == "CMD" and worker["healthcheck"]["disable"]
    # the workers read the uploaded logs and write figures where the service keeps them
    data = re.search(r"IDENT_DATA_DIR=(\S+)", (REPO / "Dockerfile").read_text()).group(1)
    assert f"ident-data:{data}" in worker["volumes"] and f"ident-data:{data}" in service["volumes"]
    assert "ident-data" in compose["volumes"]


def test_the_readme_gives_the_command():
    assert "docker compose -f deploy/compose.yaml up --build" in (REPO / "README.md").read_text()
    assert "docker compose -f deploy/compose.yaml up --build" in COMPOSE.read_text()


def _compose_cli() -> list[str] | None:
    docker = shutil.which("docker")
    if docker and subprocess.run([docker, "compose", "version"], capture_output=True).returncode:
        docker = None
    if docker:
        return [docker, "compose"]
    legacy = shutil.which("docker-compose")
    return [legacy] if legacy else None


def test_docker_compose_accepts_the_file():
    cli = _compose_cli()
    if cli is None:
        pytest.skip("docker compose is not installed here (the YAML checks above still ran)")
    result = subprocess.run([*cli, "-f", str(COMPOSE), "config", "--quiet"], capture_output=True,
                            text=True)  # fmt: skip
    assert result.returncode == 0, result.stderr
