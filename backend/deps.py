"""Request dependencies: settings, the database session, the caller and their role."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from backend.auth.service import Role, decode_token, require_role
from backend.errors import Unauthorized
from db.session import session_scope
from troublemaker.settings import Settings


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


@dataclass(frozen=True)
class Caller:
    username: str
    role: str


async def get_caller(
    settings: SettingsDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Caller:
    if credentials is None:
        raise Unauthorized("log in first: this needs a bearer token")
    username, role = decode_token(credentials.credentials, secret=settings.secret_key)
    return Caller(username, role)


CallerDep = Annotated[Caller, Depends(get_caller)]


def role(needed: Role):  # type: ignore[no-untyped-def]
    """Dependency factory: the caller, provided they hold at least ``needed``."""

    async def check(caller: CallerDep) -> Caller:
        require_role(caller.role, needed)
        return caller

    return Depends(check)


OperatorDep = Annotated[Caller, role("operator")]
InstructorDep = Annotated[Caller, role("instructor")]
