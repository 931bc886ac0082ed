"""Request dependencies: settings, the database session, the caller and their role."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, FastAPI, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session
from starlette.types import ASGIApp

from backend.auth.service import KnownAccounts, check_token, check_token_cached
from backend.auth.throttle import LoginThrottle
from backend.auth.tokens import Role, TokenClaims, require_role
from backend.errors import Unauthorized
from config.settings import Settings
from db.session import session_scope


# Dependencies that do no I/O are async so FastAPI does not hop to a worker thread for them:
# the e-stop path must not wait for a free thread.
async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings)]


def get_db(settings: SettingsDep) -> Iterator[Session]:
    """The request's session, committed when the endpoint returns (rolled back if it raised)."""
    assert settings.database_url is not None
    with session_scope(settings.database_url) as session:
        yield session


# scope="function": the commit runs when the endpoint returns, before the reply is sent (with
# the default "request" scope it ran after: a 201's run could read back 404), and a failed
# commit is the reply (503), not an error after a success was already sent.
SessionDep = Annotated[Session, Depends(get_db, scope="function")]
_bearer = HTTPBearer(auto_error=False)
BearerDep = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


def known_accounts(app: ASGIApp) -> KnownAccounts:
    """The app's :class:`KnownAccounts` (made on first use: one per app, on the event loop)."""
    assert isinstance(app, FastAPI)
    known = getattr(app.state, "known_accounts", None)
    if known is None:
        known = app.state.known_accounts = KnownAccounts()
    return known


async def get_known_accounts(request: Request) -> KnownAccounts:
    return known_accounts(request.app)


async def get_login_throttle(request: Request) -> LoginThrottle:
    throttle = getattr(request.app.state, "login_throttle", None)
    if throttle is None:
        throttle = request.app.state.login_throttle = LoginThrottle()
    return throttle


KnownAccountsDep = Annotated[KnownAccounts, Depends(get_known_accounts)]
LoginThrottleDep = Annotated[LoginThrottle, Depends(get_login_throttle)]


@dataclass(frozen=True)
class Caller:
    username: str
    role: str
    version: int = 0
    """The token version the caller's token carries (backend/auth/tokens.py)."""

    @classmethod
    def of(cls, claims: TokenClaims) -> Caller:
        return cls(claims.username, claims.role, claims.version)


def _token(credentials: HTTPAuthorizationCredentials | None) -> str:
    if credentials is None:
        raise Unauthorized("log in first: this needs a bearer token")
    return credentials.credentials


async def get_caller(
    settings: SettingsDep, credentials: BearerDep, known: KnownAccountsDep
) -> Caller:
    """The caller of a valid token whose account is, now, active with the token's role and
    version (one read of the accounts per request: a demoted or disabled user's tokens end at
    once, also when the change was made from the CLI)."""
    assert settings.database_url is not None
    claims = await check_token(
        _token(credentials),
        secret=settings.secret_key,
        database_url=settings.database_url,
        known=known,
    )
    return Caller.of(claims)


async def get_estop_caller(
    settings: SettingsDep, credentials: BearerDep, known: KnownAccountsDep
) -> Caller:
    """The caller for the emergency stop: signature and expiry, and the account as this process
    last saw it; no database, so an e-stop works while Postgres is away.  (A change made from
    the CLI reaches this check at anyone's next request through :func:`get_caller`.)"""
    token = _token(credentials)
    return Caller.of(check_token_cached(token, secret=settings.secret_key, known=known))


CallerDep = Annotated[Caller, Depends(get_caller)]
EstopCallerDep = Annotated[Caller, Depends(get_estop_caller)]


def role(needed: Role):  # type: ignore[no-untyped-def]
    """Dependency factory: the caller, provided they hold at least ``needed``."""

    async def check(caller: CallerDep) -> Caller:
        require_role(caller.role, needed)
        return caller

    return Depends(check)


OperatorDep = Annotated[Caller, role("operator")]
InstructorDep = Annotated[Caller, role("instructor")]
AdminDep = Annotated[Caller, role("admin")]
