"""The latch and the hold through the API, kept in Postgres across restarts of the API; every
logged-in role may e-stop; re-arming after an e-stop needs an instructor's go."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.auth import service as auth
from backend.field import safety
from config.settings import Settings
from db.models import EstopRecord
from db.session import session_scope
from mqtt_bridge.protocol import StatusMsg
from mqtt_bridge.topics import Topic
from tests.backend.conftest import login
from tests.helpers import wait_for

pytestmark = [pytest.mark.database, pytest.mark.broker]


def _user(settings: Settings, username: str, role: auth.Role) -> None:
    assert settings.database_url is not None
    with session_scope(settings.database_url) as session:
        auth.ensure_user(session, username=username, password=f"{username}-password", role=role)


def _field(client: TestClient, headers: dict[str, str]) -> dict:  # type: ignore[type-arg]
    response = client.get("/api/field", headers=headers)
    assert response.status_code == 200, response.text
    return response.json()


def test_a_viewer_may_e_stop_and_it_is_recorded(client: TestClient, settings: Settings) -> None:
    _user(settings, "v1", "viewer")
    headers = login(client, "v1", "v1-password")
    response = client.post("/api/field/estop", headers=headers)
    assert response.status_code == 200, response.text
    assert response.json()["role"] == "viewer"
    field = _field(client, headers)
    assert field["estop_latched"] is True and field["state"] == "estopped"
    assert field["estop"]["actor"] == "v1"
    assert settings.database_url is not None

    def recorded() -> bool:
        with session_scope(settings.database_url) as session:  # type: ignore[arg-type]
            latched = safety.load(session, settings.field_id).latched
            rows = session.query(EstopRecord).filter_by(actor="v1").count()
        return latched and rows == 1

    wait_for("the latch and the e-stop's record in the database", recorded)
    # A viewer may not release what they stopped.
    assert client.post("/api/field/reset", headers=headers).status_code == 403


def test_reset_leaves_a_hold_that_only_an_instructor_lifts(
    client: TestClient, settings: Settings
) -> None:
    _user(settings, "op", "operator")
    admin = login(client)
    operator = login(client, "op", "op-password")
    assert client.post("/api/field/confirm", headers=admin).status_code == 409  # nothing held
    client.post("/api/field/estop", headers=operator)
    assert client.post("/api/field/confirm", headers=admin).status_code == 409  # reset first
    field = client.post("/api/field/reset", headers=admin).json()
    assert field["estop_latched"] is False
    assert "confirms the re-arm" in field["hold_reason"] and field["hold_allows_reset"] is True
    assert wait_for("the hold", lambda: _field(client, admin)["state"] == "hold")
    assert client.post("/api/field/reset", headers=admin).status_code == 409  # not latched
    assert client.post("/api/field/confirm", headers=operator).status_code == 403
    field = client.post("/api/field/confirm", headers=admin).json()
    assert field["hold_reason"] is None
    assert wait_for("idle", lambda: _field(client, admin)["state"] == "idle")


def test_the_latch_survives_a_restart_of_the_api(settings: Settings) -> None:
    with TestClient(create_app(settings)) as client:
        client.post("/api/field/estop", headers=login(client))
        assert settings.database_url is not None
        # The reply did not wait for the database; the writer did it right after.
    with TestClient(create_app(settings)) as client:
        headers = login(client)
        field = _field(client, headers)
        assert field["estop_latched"] is True
        assert wait_for("estopped", lambda: _field(client, headers)["state"] == "estopped")
        client.post("/api/field/reset", headers=headers)
    with TestClient(create_app(settings)) as client:
        field = _field(client, login(client))
        assert field["estop_latched"] is False and field["hold_reason"] is not None


def test_an_api_that_died_leaves_the_field_on_hold(settings: Settings) -> None:
    assert settings.database_url is not None
    with session_scope(settings.database_url) as session:
        # What an API killed with SIGKILL leaves behind: its instance still recorded.
        safety.claim(session, settings.field_id, instance="killed-api")
    with TestClient(create_app(settings)) as client:
        headers = login(client)
        field = _field(client, headers)
        assert field["estop_latched"] is False
        assert "restarted" in field["hold_reason"] and field["hold_allows_reset"] is False
        assert wait_for("the hold", lambda: _field(client, headers)["state"] == "hold")
        client.post("/api/field/confirm", headers=headers)
    with TestClient(create_app(settings)) as client:  # a clean shutdown leaves no hold
        assert _field(client, login(client))["hold_reason"] is None


def test_after_a_restart_the_estop_check_already_knows_a_disabled_account(
    settings: Settings,
) -> None:
    """The e-stop's token check needs no database, so it learns accounts at start-up: a token
    of an account disabled while the API was down is refused by the very first request."""
    assert settings.database_url is not None
    _user(settings, "gone", "viewer")
    with TestClient(create_app(settings)) as client:
        headers = login(client, "gone", "gone-password")
    auth.set_active(settings.database_url, username="gone", active=False)
    with TestClient(create_app(settings)) as client:
        assert client.post("/api/field/estop", headers=headers).status_code == 401
        assert client.get("/api/field", headers=headers).status_code == 401
        assert client.get("/api/field", headers=login(client)).json()["estop_latched"] is False


def test_the_estop_answered_at_the_front_is_audited_and_carries_the_security_headers(
    client: TestClient, settings: Settings
) -> None:
    """``backend/field/fastpath.py`` answers the e-stop before the routing and the audit
    middleware: it audits it itself and its reply still gets the security headers."""
    headers = login(client)
    refused = client.post("/api/field/estop", headers={"Authorization": "Bearer not-a-token"})
    assert refused.status_code == 401 and refused.headers["www-authenticate"] == "Bearer"
    assert "detail" in refused.json()
    done = client.post("/api/field/estop", headers=headers)
    assert done.status_code == 200 and done.json()["actor"] == "admin"
    assert "content-security-policy" in done.headers
    assert done.headers["x-frame-options"] == "DENY"

    def audited() -> list[tuple[int, str | None]] | None:
        rows = [
            (e["status"], e["actor"])
            for e in client.get("/api/audit", headers=headers).json()
            if e["path"] == "/api/field/estop"
        ]
        return rows if len(rows) == 2 else None

    assert sorted(wait_for("both e-stops' audit rows", audited), key=str) == sorted(
        [(401, None), (200, "admin")], key=str
    )


def _status(client: TestClient, settings: Settings, pid: str, mode: str, detail: str) -> None:
    """A participant's status as the live hub hears it from the broker."""
    hub = client.app.state.ctx.hub  # type: ignore[attr-defined]
    message = StatusMsg(
        participant=pid,
        seq=1,
        t=time.time(),
        online=True,
        mode=mode,
        detail=detail,  # type: ignore[arg-type]
    )
    hub.on_message(Topic(settings.field_id, "status", pid), message, time.time())


def test_a_participants_own_e_stop_latches_the_field(
    client: TestClient, settings: Settings
) -> None:
    """The worker e-stopping everyone on a geofence breach, a hand-held remote at the track, a
    chassis's own safety: the field latches as for the operator's e-stop, and an instructor's
    reset does not latch it again while the participants are still e-stopped."""
    headers = login(client)
    _status(client, settings, "t1", "ready", "ready")
    supervisor = client.app.state.ctx.supervisor  # type: ignore[attr-defined]
    wait_for("the supervisor to see t1 ready", lambda: supervisor.seen_modes.get("t1") == "ready")
    _status(client, settings, "t1", "estopped", "e-stop: maximum braking")
    field = wait_for(
        "the latch",
        lambda: (f := _field(client, headers))["estop_latched"] and f,
    )
    assert field["state"] == "estopped" and field["estop"]["actor"] == "t1"
    assert field["estop"]["role"] == "participant"
    assert client.post("/api/field/reset", headers=headers).status_code == 200
    time.sleep(0.6)  # a few supervisor ticks with t1 still reporting estopped
    assert _field(client, headers)["estop_latched"] is False
