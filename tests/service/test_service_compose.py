"""``deploy/compose.yaml``: the service, a Dask scheduler and two workers from the project's
image, wired together; checked as YAML against the Dockerfile, and by ``docker compose config``
where it exists. Each check is a function that raises AssertionError; the mutation test at the
end shows that each one fails on a file broken the way it guards against."""

from __future__ import annotations

import copy
import os
import re
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import yaml

from tests.service.test_service_docker import DOCKERFILE, parse_dockerfile, served_command

REPO = Path(__file__).resolve().parents[2]
COMPOSE = REPO / "deploy" / "compose.yaml"
#: an environment variable of one of these names holds a secret: never a value in the file
SECRET = re.compile(r"KEY|SECRET|TOKEN|PASSW", re.I)
#: the required-variable form: compose refuses to start when the variable is unset or empty
REQUIRED = re.compile(r"\$\{(?P<name>\w+):\?[^}]+\}")
SECRET_VALUE = re.compile(r"(key|secret|token|passw)\w*[\"']?\s*[:=]\s*(?!\$\{)[^\s#]", re.I)


@pytest.fixture(scope="module")
def compose() -> dict:
    return yaml.safe_load(COMPOSE.read_text())


@pytest.fixture(scope="module")
def image_env() -> dict[str, str]:
    df = parse_dockerfile(DOCKERFILE.read_text())
    return df.env(df.final)


def environment(service: dict) -> dict[str, str]:
    """A service's ``environment`` as a mapping (compose allows a list of NAME=VALUE too)."""
    env = service.get("environment") or {}
    if isinstance(env, list):
        env = dict(item.split("=", 1) if "=" in item else (item, None) for item in env)
    return {k: ("" if v is None else str(v)) for k, v in env.items()}


def _option(command: list[str], name: str) -> str:
    return command[command.index(name) + 1]


def _scheduler_port(command: list[str]) -> str:
    return _option(command, "--port")


# -- the checks ------------------------------------------------------------------------------


def check_restart_policies(compose: dict) -> None:
    for name, service in compose["services"].items():
        assert service.get("restart") in ("unless-stopped", "always", "on-failure"), (
            f"{name}: no restart policy"
        )


def check_healthy_dependencies(compose: dict) -> None:
    services = compose["services"]
    for name, service in services.items():
        depends = service.get("depends_on") or {}
        assert isinstance(depends, dict), f"{name}: depends_on as a list waits for a start only"
        for dependency, how in depends.items():
            check = services[dependency].get("healthcheck") or {}
            assert check.get("test") and not check.get("disable"), (
                f"{name} depends on {dependency}, which has no health check"
            )
            assert how.get("condition") == "service_healthy", (
                f"{name} waits for {dependency} to be {how.get('condition')}, not healthy"
            )


def check_healthchecks_ask_the_served_ports(compose: dict) -> None:
    services = compose["services"]
    scheduler = services["scheduler"]
    probe = " ".join(scheduler["healthcheck"]["test"])
    assert f", {_scheduler_port(scheduler['command'])})" in probe, probe
    worker = services["worker"]
    dashboard = _option(worker["command"], "--dashboard-address").rpartition(":")[2]
    url = re.search(r"http://[^'\"]+", " ".join(worker["healthcheck"]["test"])).group(0)
    assert str(urlsplit(url).port) == dashboard and urlsplit(url).path == "/health", url


def check_api_key_from_the_environment(compose: dict) -> None:
    value = environment(compose["services"]["service"]).get("IDENT_API_KEY", "")
    match = REQUIRED.fullmatch(value)
    assert match and match["name"] == "IDENT_API_KEY", (
        f"IDENT_API_KEY: {value!r}, give ${{IDENT_API_KEY:?message}} (required from the shell)"
    )


def check_no_hard_coded_secrets(compose: dict) -> None:
    for name, service in compose["services"].items():
        for variable, value in environment(service).items():
            if SECRET.search(variable):
                assert REQUIRED.fullmatch(value), f"{name}: {variable} has a value in the file"
        assert "env_file" not in service, f"{name}: an env_file next to the compose file"


COMPOSE_CHECKS = (
    check_restart_policies,
    check_healthy_dependencies,
    check_healthchecks_ask_the_served_ports,
    check_api_key_from_the_environment,
    check_no_hard_coded_secrets,
)


# -- the tests -----------------------------------------------------------------------------------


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
    from tests.service.test_service_docker import dependency_listing

    listed = dependency_listing(parse_dockerfile(DOCKERFILE.read_text()))
    assert any(re.match(r"distributed\b", d) for d in listed), listed
    pyproject = (REPO / "pyproject.toml").read_text()
    assert re.search(r'^cluster = \[\n\s+"distributed', pyproject, re.M)


def test_the_scheduler_workers_and_service_are_wired(compose, image_env):
    scheduler, worker, service = (compose["services"][n] for n in ("scheduler", "worker",
                                                                   "service"))  # fmt: skip
    assert scheduler["command"][:2] == ["dask", "scheduler"]
    address = f"tcp://scheduler:{_scheduler_port(scheduler['command'])}"
    assert worker["command"][:3] == ["dask", "worker", address]
    assert worker["deploy"]["replicas"] == 2
    # the service runs the image's command: ident serve on IDENT_PORT
    assert "command" not in service and "entrypoint" not in service
    assert environment(service)["IDENT_DASK_SCHEDULER"] == address
    # the workers read the uploaded logs and write figures where the service keeps them
    data = image_env["IDENT_DATA_DIR"]
    assert f"ident-data:{data}" in worker["volumes"] and f"ident-data:{data}" in service["volumes"]
    assert "ident-data" in compose["volumes"]


def test_the_api_is_published_on_the_port_it_is_served_on(compose, image_env):
    service = compose["services"]["service"]
    port = environment(service).get("IDENT_PORT", image_env["IDENT_PORT"])
    words = served_command(parse_dockerfile(DOCKERFILE.read_text()))
    assert words[words.index("--port") + 1] in (port, "$IDENT_PORT", "${IDENT_PORT}")
    assert [p.rpartition(":")[2] for p in service["ports"]] == [port]
    assert service["healthcheck"]["test"] == ["CMD", "python", "-m", "ident_service.healthcheck"]


def test_every_container_restarts_unless_stopped(compose):
    check_restart_policies(compose)


def test_each_dependency_waits_until_the_other_is_healthy(compose):
    check_healthy_dependencies(compose)


def test_the_healthchecks_ask_the_ports_that_are_served(compose):
    check_healthchecks_ask_the_served_ports(compose)


def test_the_api_key_is_required_from_the_environment(compose):
    check_api_key_from_the_environment(compose)


def test_no_secret_is_written_in_the_file(compose):
    check_no_hard_coded_secrets(compose)
    # nor anywhere else in the text (an anchor, a command line): NAME: value or NAME=value
    for line in COMPOSE.read_text().splitlines():
        if not line.strip().startswith("#"):
            # a ${NAME:?...} reference is no value (its message may say "key")
            assert not SECRET_VALUE.search(re.sub(r"\$\{[^}]*\}", "${}", line)), line


def test_the_readme_gives_the_command():
    for text in ((REPO / "README.md").read_text(), COMPOSE.read_text()):
        assert "docker compose -f deploy/compose.yaml up --build" in text
        assert "export IDENT_API_KEY=" in text


def _set(path: str, value) -> Callable[[dict], None]:
    def mutate(doc: dict) -> None:
        *parents, last = path.split(".")
        for key in parents:
            doc = doc[key]
        if value is None:
            del doc[last]
        else:
            doc[last] = value

    return mutate


BROKEN = {
    "no restart policy": (_set("services.worker.restart", None), check_restart_policies),
    "waits for a start": (
        _set("services.service.depends_on.worker.condition", "service_started"),
        check_healthy_dependencies,
    ),
    "depends on a service without a health check": (
        _set("services.worker.healthcheck", {"disable": True}),
        check_healthy_dependencies,
    ),
    "depends_on as a list": (
        _set("services.service.depends_on", ["scheduler", "worker"]),
        check_healthy_dependencies,
    ),
    "the worker checked on another port": (
        _set(
            "services.worker.command",
            ["dask", "worker", "tcp://scheduler:8786", "--dashboard-address", ":9999"],
        ),
        check_healthchecks_ask_the_served_ports,
    ),
    "a key with a default": (
        _set("services.service.environment.IDENT_API_KEY", "${IDENT_API_KEY:-changeme}"),
        check_api_key_from_the_environment,
    ),
    "no key": (
        _set("services.service.environment.IDENT_API_KEY", None),
        check_api_key_from_the_environment,
    ),
    "a hard-coded key": (
        _set("services.worker.environment.DASK_TOKEN", "s3cr3t"),
        check_no_hard_coded_secrets,
    ),
}


def test_every_check_has_a_broken_file():
    assert {check for _, check in BROKEN.values()} == set(COMPOSE_CHECKS)


@pytest.mark.parametrize("broken", list(BROKEN))
def test_each_check_fails_on_a_broken_file(broken, compose):
    mutate, check = BROKEN[broken]
    check(compose)
    doc = copy.deepcopy(compose)
    mutate(doc)
    assert doc != compose
    with pytest.raises(AssertionError):
        check(doc)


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
    command = [*cli, "-f", str(COMPOSE), "config", "--quiet"]
    env = {k: v for k, v in os.environ.items() if k != "IDENT_API_KEY"}
    refused = subprocess.run(command, capture_output=True, text=True, env=env)
    assert refused.returncode != 0 and "IDENT_API_KEY" in refused.stderr  # required
    result = subprocess.run(command, capture_output=True, text=True,
                            env={**env, "IDENT_API_KEY": "a-test-key"})  # fmt: skip
    assert result.returncode == 0, result.stderr
