import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
COMPOSE = ROOT / "docker-compose.yml"


def test_compose_file_is_valid() -> None:
    tool = shutil.which("docker-compose")
    if tool is None:
        pytest.fail("docker-compose is not installed: run scripts/ensure-system-deps.sh")
    done = subprocess.run(
        [tool, "-f", str(COMPOSE), "config", "-q"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr


def test_compose_runs_the_cli_commands() -> None:
    services = yaml.safe_load(COMPOSE.read_text())["services"]
    assert {"postgres", "mosquitto", "api", "worker", "bridge", "sim"} <= set(services)
    for name in ("api", "worker", "bridge", "sim"):
        assert services[name]["command"][:2] == ["troublemaker", name]


def test_compose_broker_takes_only_its_accounts() -> None:
    """The broker is configured from the one-shot mqtt-credentials service's volume (accounts,
    ACL: no anonymous client), and every process logs in with its own account from there."""
    compose = yaml.safe_load(COMPOSE.read_text())
    services = compose["services"]
    assert "allow_anonymous" not in COMPOSE.read_text()
    assert services["mosquitto"]["command"] == ["mosquitto", "-c", "/mqtt/mosquitto.conf"]
    assert "mqtt-credentials" in services["mosquitto"]["depends_on"]
    assert "troublemaker mqtt-credentials" in (ROOT / "deploy" / "mqtt-credentials.sh").read_text()
    for name in ("api", "worker", "bridge", "sim"):
        service = services[name]
        assert service["environment"]["TM_MQTT_CREDENTIALS"] == "/mqtt/credentials.json"
        assert "mqtt:/mqtt:ro" in service["volumes"]


def test_compose_workers_scale() -> None:
    """`docker-compose up --scale worker=8` needs a worker with no fixed name or host port."""
    worker = yaml.safe_load(COMPOSE.read_text())["services"]["worker"]
    assert "container_name" not in worker and "ports" not in worker
    tool = shutil.which("docker-compose")
    assert tool is not None, "docker-compose is not installed: run scripts/ensure-system-deps.sh"
    done = subprocess.run(
        [tool, "-f", str(COMPOSE), "config", "--services"], capture_output=True, text=True
    )
    assert done.returncode == 0 and "worker" in done.stdout.split(), done.stderr
