from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from config.settings import Settings


@pytest.fixture
def settings(database_url: str, mqtt_url: str, field_id: str, tmp_path: Path) -> Settings:
    return Settings(
        database_url=database_url,
        mqtt_url=mqtt_url,
        field_id=field_id,
        frontend_dist=tmp_path / "no-frontend",
        viser_port=0,
        rerun_web_port=0,  # tests/backend/test_dashboards.py starts it
        data_dir=tmp_path,
        # These tests arm unattended; the go/no-go's confirmation has its own
        # (tests/backend/test_gonogo.py).
        arm_needs_go=False,
    )


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as c:
        yield c


def login(client: TestClient, username: str = "admin", password: str = "admin") -> dict[str, str]:
    response = client.post("/api/auth/login", json={"username": username, "password": password})
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}
