"""The audit log never drops a row: a write request made while the database is away has its row
once the database is back, exactly once (backend/audit/service.py through the outbox)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import psycopg
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from config.settings import Settings
from tests.backend.conftest import login
from tests.pgproxy import PgProxy

pytestmark = [pytest.mark.database, pytest.mark.broker]


@pytest.fixture
def proxy(database_url: str) -> Iterator[PgProxy]:
    p = PgProxy(database_url)
    yield p
    p.close()


def _audit_rows(url: str) -> list[tuple[str, str, int, str | None]]:
    with psycopg.connect(url) as conn:
        rows = conn.execute("select method, path, status, actor from audit_log order by id")
        return [tuple(r) for r in rows]  # type: ignore[misc]


def test_write_requests_in_an_outage_have_their_audit_rows_afterwards(
    proxy: PgProxy, database_url: str, settings: Settings, tmp_path: Path
) -> None:
    app = create_app(settings.model_copy(update={"database_url": proxy.url}))
    with TestClient(app) as client:
        headers = login(client)
        outbox = app.state.outbox
        assert outbox.flush(5)
        before = len(_audit_rows(database_url))

        proxy.take_down()
        refused = client.post(
            "/api/runs",
            headers=headers,
            json={"scenario_key": "left-turn", "method": "baseline", "params": {}},
        )
        assert refused.status_code == 503, refused.text
        started = time.perf_counter()
        stopped = client.post("/api/field/estop", headers=headers)
        estop_s = time.perf_counter() - started
        time.sleep(1.0)
        assert outbox.state().pending >= 2
        assert "waiting for the database" in (outbox.state().describe() or "")
        assert len(_audit_rows(database_url)) == before  # nothing reached it meanwhile

        proxy.bring_back()
        assert outbox.flush(15)
    rows = _audit_rows(database_url)[before:]
    assert ("POST", "/api/runs", 503, "admin") in rows
    assert ("POST", "/api/field/estop", stopped.status_code, "admin") in rows
    assert len(rows) == len(set(rows)) == 2, rows  # each once
    assert estop_s < 1.0, estop_s  # the e-stop's reply did not wait for the database
