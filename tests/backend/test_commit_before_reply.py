"""A write is committed before its reply: what a 201 says exists can be read back at once.

On a real server (uvicorn), not the test client: the test client waits for the whole ASGI call,
teardown included, so it cannot see a commit that lands after the reply.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import httpx
import pytest
import uvicorn

from backend.app import create_app
from config.settings import Settings
from troublemaker.services import free_port

pytestmark = [pytest.mark.database, pytest.mark.broker]


@pytest.fixture
def server_url(settings: Settings) -> Iterator[str]:
    port = free_port()
    server = uvicorn.Server(
        uvicorn.Config(create_app(settings), host="127.0.0.1", port=port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, name="uvicorn")
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "the API did not start"
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(30)


def test_a_created_run_reads_back_straight_after_its_201(server_url: str) -> None:
    with (
        httpx.Client(base_url=server_url, timeout=10) as writer,
        httpx.Client(base_url=server_url, timeout=10) as reader,
    ):
        login = writer.post("/api/auth/login", json={"username": "admin", "password": "admin"})
        headers = {"Authorization": f"Bearer {login.json()['access_token']}"}
        missing = []
        for _ in range(60):
            created = writer.post(
                "/api/runs",
                json={"scenario_key": "left-turn", "method": "baseline", "params": {}},
                headers=headers,
            )
            assert created.status_code == 201, created.text
            run_id = created.json()["id"]
            if reader.get(f"/api/runs/{run_id}", headers=headers).status_code != 200:
                missing.append(run_id)
            cancelled = writer.post(f"/api/runs/{run_id}/cancel", headers=headers)
            assert cancelled.status_code == 200, cancelled.text
            if reader.get(f"/api/runs/{run_id}", headers=headers).json()["state"] != "cancelled":
                missing.append(-run_id)
    assert not missing, f"read back before their commit: {missing} (negative: the cancel)"
