"""docker-compose.yml parses and references only defined services and volumes."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

COMPOSE = Path(__file__).resolve().parents[2] / "docker-compose.yml"


def _doc():
    return yaml.safe_load(COMPOSE.read_text())


def test_compose_services_and_references():
    doc = _doc()
    services, volumes = doc["services"], set(doc.get("volumes") or {})
    assert {"postgres", "redis", "migrate", "api", "worker"} <= set(services)
    for name, svc in services.items():
        for dep in svc.get("depends_on") or {}:
            assert dep in services, f"{name} depends on undefined {dep}"
        for v in svc.get("volumes") or []:
            src = v.split(":", 1)[0]
            if not src.startswith((".", "/")):
                assert src in volumes, f"{name} uses undefined volume {src}"
        if name != "migrate":
            assert "healthcheck" in svc, f"{name} has no healthcheck"
    # the workers scale: no fixed container name or host port
    assert "container_name" not in services["worker"] and "ports" not in services["worker"]
    # api and worker share the raw-log volume and use the same queue settings
    for name in ("api", "worker", "migrate"):
        env = services[name]["environment"]
        assert env["NAVHEALTH_DATA_DIR"] == "/data" and "rawlogs:/data" in services[name]["volumes"]
        assert env["NAVHEALTH_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert services["api"]["environment"]["NAVHEALTH_QUEUE"] == "celery"
    assert services["api"]["depends_on"]["migrate"]["condition"] == "service_completed_successfully"


def test_docker_compose_config_validates():
    docker = shutil.which("docker")
    if docker is None:
        pytest.skip("docker is not installed")
    if subprocess.run([docker, "compose", "version"], capture_output=True).returncode != 0:
        pytest.skip("`docker compose version` does not work here (no compose plugin)")
    r = subprocess.run(
        [docker, "compose", "-f", str(COMPOSE), "config", "-q"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
