"""Accounts (issue 13, item 8): token versions, the users API, login throttling and timing,
argon2 off the event loop, the production bootstrap.  Real Postgres; the broker of conftest."""

from __future__ import annotations

import asyncio
import statistics
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import update
from sqlalchemy.exc import OperationalError

from backend.app import create_app
from backend.auth import service
from backend.auth.service import AccountState, BootstrapRefused, bootstrap_accounts, ensure_user
from backend.auth.tokens import issue_token
from backend.deps import CallerDep, EstopCallerDep, known_accounts
from backend.errors import (
    DomainError,
    Unauthorized,
    database_unavailable_handler,
    domain_error_handler,
)
from config.settings import Settings
from db.models import User
from db.session import session_scope
from tests.backend.conftest import login

SECRET = "s" * 40


def _bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def _create(client: TestClient, admin: dict[str, str], name: str, role: str) -> None:
    response = client.post(
        f"/api/users/{name}", json={"password": f"{name}-password", "role": role}, headers=admin
    )
    assert response.status_code == 201, response.text


# --- token versions ---------------------------------------------------------------------------


def test_a_deactivated_users_token_is_refused_at_once(
    client: TestClient, database_url: str
) -> None:
    """Issue 13 item 8: a deactivated user's token kept working (here: deactivated in the
    database, as the old code could only have done it)."""
    with session_scope(database_url) as session:
        ensure_user(session, username="ivy", password="ivy-password", role="instructor")
    ivy = login(client, "ivy", "ivy-password")
    assert client.get("/api/queue", headers=ivy).status_code == 200
    with session_scope(database_url) as session:
        session.execute(update(User).where(User.username == "ivy").values(active=False))
    response = client.get("/api/queue", headers=ivy)
    assert response.status_code == 401
    assert "disabled" in response.json()["detail"]
    # The e-stop's check (no database) learnt it from that request.
    assert client.post("/api/field/estop", headers=ivy).status_code == 401


def test_a_demoted_instructor_can_no_longer_reset_or_start(client: TestClient) -> None:
    admin = login(client)
    _create(client, admin, "ivy", "instructor")
    ivy = login(client, "ivy", "ivy-password")
    assert client.post("/api/field/reset", headers=ivy).status_code in (200, 409)
    demoted = client.put("/api/users/ivy/role", json={"role": "viewer"}, headers=admin)
    assert demoted.status_code == 200 and demoted.json()["role"] == "viewer"
    # The old token names the instructor role: refused as a whole, not merely under-privileged.
    assert client.post("/api/field/reset", headers=ivy).status_code == 401
    assert client.post("/api/runs/1/start", headers=ivy).status_code == 401
    viewer = login(client, "ivy", "ivy-password")
    assert client.post("/api/field/reset", headers=viewer).status_code == 403
    assert client.get("/api/auth/me", headers=viewer).json() == {
        "username": "ivy",
        "role": "viewer",
    }


def test_a_change_made_from_another_process_ends_tokens_at_once(
    client: TestClient, settings: Settings
) -> None:
    """The CLI changes the database directly: the API has no cache to be told, and reads."""
    admin = login(client)
    _create(client, admin, "otto", "operator")
    otto = login(client, "otto", "otto-password")
    assert settings.database_url is not None
    service.set_role(settings.database_url, username="otto", role="viewer")  # as the CLI does
    # Anyone's next request brings the change to the e-stop's check (no database of its own).
    assert client.get("/api/queue", headers=admin).status_code == 200
    assert client.post("/api/field/estop", headers=otto).status_code == 401
    assert client.get("/api/queue", headers=otto).status_code == 401


def test_disable_enable_and_passwords_end_sessions(client: TestClient) -> None:
    admin = login(client)
    _create(client, admin, "vera", "viewer")
    vera = login(client, "vera", "vera-password")
    assert client.post("/api/users/vera/disable", headers=admin).json()["active"] is False
    assert client.get("/api/auth/me", headers=vera).status_code == 401
    refused = client.post("/api/auth/login", json={"username": "vera", "password": "vera-password"})
    assert refused.status_code == 401
    assert client.post("/api/users/vera/enable", headers=admin).json()["active"] is True
    vera = login(client, "vera", "vera-password")
    reset = client.put("/api/users/vera/password", json={"password": "new-password"}, headers=admin)
    assert reset.status_code == 200
    assert client.get("/api/auth/me", headers=vera).status_code == 401
    old = client.post("/api/auth/login", json={"username": "vera", "password": "vera-password"})
    assert old.status_code == 401
    login(client, "vera", "new-password")


def test_a_user_changes_their_own_password_with_the_old_one(client: TestClient) -> None:
    admin = login(client)
    _create(client, admin, "vera", "viewer")
    vera = login(client, "vera", "vera-password")
    other_tab = login(client, "vera", "vera-password")
    wrong = client.post(
        "/api/auth/password",
        json={"old_password": "not-it", "new_password": "brand-new-pw"},
        headers=vera,
    )
    assert wrong.status_code == 401
    short = client.post(
        "/api/auth/password",
        json={"old_password": "vera-password", "new_password": "short"},
        headers=vera,
    )
    assert short.status_code == 422 and "8 characters" in short.json()["detail"]
    changed = client.post(
        "/api/auth/password",
        json={"old_password": "vera-password", "new_password": "brand-new-pw"},
        headers=vera,
    )
    assert changed.status_code == 200, changed.text
    assert client.get("/api/auth/me", headers=_bearer(changed.json()["access_token"])).is_success
    assert client.get("/api/auth/me", headers=other_tab).status_code == 401
    login(client, "vera", "brand-new-pw")


def test_the_users_api_is_for_admins_and_audited_by_name(client: TestClient) -> None:
    admin = login(client)
    _create(client, admin, "otto", "operator")
    otto = login(client, "otto", "otto-password")
    assert client.get("/api/users", headers=otto).status_code == 403
    assert (
        client.post(
            "/api/users/x", json={"password": "12345678", "role": "admin"}, headers=otto
        ).status_code
        == 403
    )
    assert client.get("/api/users", headers=admin).json() == [
        {
            "username": u,
            "role": r,
            "active": True,
            "created_at": pytest.approx(time.time(), abs=120),
        }
        for u, r in (("admin", "admin"), ("otto", "operator"))
    ]
    taken = client.post(
        "/api/users/otto", json={"password": "12345678", "role": "viewer"}, headers=admin
    )
    assert taken.status_code == 409
    short = client.post(
        "/api/users/pat", json={"password": "1234567", "role": "viewer"}, headers=admin
    )
    assert short.status_code == 422
    unknown_role = client.put("/api/users/otto/role", json={"role": "root"}, headers=admin)
    assert unknown_role.status_code == 422
    assert client.post("/api/users/nobody/disable", headers=admin).status_code == 404
    wanted = {("/api/users/otto", "admin"), ("/api/users/nobody/disable", "admin")}
    deadline = time.monotonic() + 10
    while True:  # audit rows are written after the reply (backend/audit), so wait for them
        rows = client.get("/api/audit", headers=admin).json()
        if wanted <= {(e["path"], e["actor"]) for e in rows} or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert wanted <= {(e["path"], e["actor"]) for e in rows}


def test_the_last_active_admin_cannot_be_demoted_or_disabled(client: TestClient) -> None:
    admin = login(client)
    demote = client.put("/api/users/admin/role", json={"role": "viewer"}, headers=admin)
    assert demote.status_code == 409 and "last active admin" in demote.json()["detail"]
    assert client.post("/api/users/admin/disable", headers=admin).status_code == 409
    _create(client, admin, "ada", "admin")
    assert client.post("/api/users/admin/disable", headers=admin).status_code == 200


# --- the e-stop's caller ------------------------------------------------------------------------


def _tiny_app(database_url: str) -> FastAPI:
    app = FastAPI()
    app.state.settings = Settings(database_url=database_url, secret_key=SECRET)
    app.add_exception_handler(DomainError, domain_error_handler)
    app.add_exception_handler(OperationalError, database_unavailable_handler)

    @app.post("/estop")
    async def estop(caller: EstopCallerDep) -> dict[str, str]:
        return {"by": caller.username}

    @app.get("/ordinary")
    async def ordinary(caller: CallerDep) -> dict[str, str]:
        return {"by": caller.username}

    return app


def test_the_estop_caller_needs_no_database_but_knows_a_disabled_account() -> None:
    # Nothing listens on port 1: the e-stop's check must not try.
    app = _tiny_app("postgresql://nobody@127.0.0.1:1/nothing")
    token = issue_token(username="vera", role="viewer", version=3, secret=SECRET, ttl_s=60)
    with TestClient(app, raise_server_exceptions=False) as c:
        assert c.post("/estop", headers=_bearer(token)).json() == {"by": "vera"}
        assert c.get("/ordinary", headers=_bearer(token)).status_code == 503  # it reads
        forged = issue_token(username="vera", role="admin", version=3, secret="x" * 40, ttl_s=60)
        assert c.post("/estop", headers=_bearer(forged)).status_code == 401
        expired = issue_token(username="vera", role="viewer", version=3, secret=SECRET, ttl_s=-5)
        assert c.post("/estop", headers=_bearer(expired)).status_code == 401
        known_accounts(app).saw(AccountState("vera", "viewer", active=True, version=4))
        assert c.post("/estop", headers=_bearer(token)).status_code == 401  # an older version
        known_accounts(app).saw(AccountState("vera", "viewer", active=False, version=5))
        newest = issue_token(username="vera", role="viewer", version=5, secret=SECRET, ttl_s=60)
        assert c.post("/estop", headers=_bearer(newest)).status_code == 401  # disabled


def test_the_api_tells_the_estop_check_of_its_changes(
    client: TestClient, settings: Settings
) -> None:
    admin = login(client)
    _create(client, admin, "vera", "viewer")
    token = login(client, "vera", "vera-password")["Authorization"].removeprefix("Bearer ")
    known = known_accounts(client.app)
    assert service.check_token_cached(token, secret=settings.secret_key, known=known)
    client.post("/api/users/vera/disable", headers=admin)
    with pytest.raises(Unauthorized, match="disabled"):
        service.check_token_cached(token, secret=settings.secret_key, known=known)


# --- logins -------------------------------------------------------------------------------------


def _attempt(client: TestClient, username: str, password: str) -> tuple[int, dict[str, str]]:
    response = client.post("/api/auth/login", json={"username": username, "password": password})
    return response.status_code, dict(response.headers)


def test_failed_logins_back_off_per_account(client: TestClient) -> None:
    """Issue 13 item 8: 50 wrong passwords, no delay."""
    codes = [_attempt(client, "admin", f"guess-{k}")[0] for k in range(5)]
    assert codes == [401] * 5
    code, headers = _attempt(client, "admin", "admin")  # even the right password waits
    assert code == 429 and int(headers["retry-after"]) >= 1
    time.sleep(1.1)
    assert _attempt(client, "admin", "admin")[0] == 200
    # An unknown name is throttled exactly like a known one (no enumeration by throttling).
    assert [_attempt(client, "nobody", "x")[0] for k in range(6)] == [401] * 5 + [429]


def test_failed_logins_back_off_per_address(client: TestClient) -> None:
    codes = [_attempt(client, f"name{k}", "x")[0] for k in range(21)]
    assert codes == [401] * 20 + [429]


def test_an_unknown_user_costs_as_long_as_a_known_one(
    client: TestClient, database_url: str
) -> None:
    """Issue 13 item 8: a known user answered in 247 ms, an unknown one in 9 ms."""
    with session_scope(database_url) as session:
        for k in range(4):
            ensure_user(session, username=f"known{k}", password="right-password", role="viewer")

    def took(username: str) -> float:
        t0 = time.perf_counter()
        assert _attempt(client, username, "wrong-password")[0] == 401
        return time.perf_counter() - t0

    known = statistics.median(took(f"known{k}") for k in range(4))
    unknown = statistics.median(took(f"unknown{k}") for k in range(4))
    assert 0.5 < unknown / known < 2.0, (known, unknown)


def test_sixteen_logins_at_once_starve_neither_the_loop_nor_the_database(
    client: TestClient,
) -> None:
    """Issue 13 item 8: 16 concurrent logins pushed the e-stop's reply to 3.2 s; each login also
    held a database connection while hashing, so the pool (10) ran dry for every route."""
    token = login(client)
    stop = threading.Event()

    def logins() -> int:
        ok = 0
        while not stop.is_set():
            ok += _attempt(client, "admin", "admin")[0] == 200
        return ok

    with ThreadPoolExecutor(16) as pool:
        running = [pool.submit(logins) for _ in range(16)]
        time.sleep(0.5)
        latencies = []
        for _ in range(20):
            t0 = time.perf_counter()
            assert client.get("/api/queue", headers=token).status_code == 200  # reads Postgres
            latencies.append(time.perf_counter() - t0)
            time.sleep(0.05)
        stop.set()
        done = sum(f.result() for f in running)
    assert done >= 16
    assert statistics.median(latencies) < 0.25, latencies
    assert max(latencies) < 1.5, latencies


# --- start-up ---------------------------------------------------------------------------------


def _production(database_url: str, **overrides: object) -> Settings:
    values: dict[str, object] = {
        "env": "production",
        "database_url": database_url,
        "secret_key": SECRET,
        "admin_password": "a-production-password",
    }
    values.update(overrides)
    return Settings(**values)  # type: ignore[arg-type]


def test_production_refuses_a_database_made_in_development(database_url: str) -> None:
    """Issue 13 item 8: TM_ENV=production on a development database kept admin/admin."""
    with session_scope(database_url) as session:
        bootstrap_accounts(session, settings=Settings(database_url=database_url))
    refused = pytest.raises(BootstrapRefused, match="admin still have the development password")
    with refused, session_scope(database_url) as session:
        bootstrap_accounts(session, settings=_production(database_url))
    service.set_password(database_url, username="admin", password="a-better-password")
    with session_scope(database_url) as session:
        bootstrap_accounts(session, settings=_production(database_url))


def test_production_refuses_any_active_account_with_the_development_password(
    database_url: str,
) -> None:
    with session_scope(database_url) as session:
        ensure_user(session, username="admin", password="a-better-password", role="admin")
        ensure_user(session, username="olga", password="admin", role="operator")
    with pytest.raises(BootstrapRefused, match="olga"), session_scope(database_url) as session:
        bootstrap_accounts(session, settings=_production(database_url))
    service.set_active(database_url, username="olga", active=False)
    with session_scope(database_url) as session:
        bootstrap_accounts(session, settings=_production(database_url))


def test_the_api_does_not_start_in_production_with_the_development_password(
    settings: Settings, database_url: str
) -> None:
    with session_scope(database_url) as session:
        ensure_user(session, username="admin", password="admin", role="admin")
    production = settings.model_copy(
        update={"env": "production", "secret_key": SECRET, "admin_password": "a-prod-password"}
    )
    with pytest.raises(BootstrapRefused), TestClient(create_app(production)):
        pass


def test_the_live_streams_check_outlasts_a_database_outage() -> None:
    """The WebSocket checks the database like any request, but falls back to the last known
    account states when it cannot (backend/live/router.py passes fall_back=True)."""
    nowhere = "postgresql://nobody@127.0.0.1:1/nothing"
    known = service.KnownAccounts()
    token = issue_token(username="vera", role="viewer", version=2, secret=SECRET, ttl_s=60)

    def check(fall_back: bool) -> str:
        claims = asyncio.run(
            service.check_token(
                token, secret=SECRET, database_url=nowhere, known=known, fall_back=fall_back
            )
        )
        return claims.username

    with pytest.raises(OperationalError):
        check(False)
    assert check(True) == "vera"
    known.saw(AccountState("vera", "viewer", active=False, version=3))
    with pytest.raises(Unauthorized, match="disabled"):
        check(True)
