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
