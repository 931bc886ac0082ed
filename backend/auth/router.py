"""Logins, the caller's own account, and (admins only) every account.

A changed account's name is in the path, so the audit row of the change (backend/audit) names
it.  Routes that change an account are synchronous (a worker thread) and hash through the
bounded executor of backend/auth/passwords.py; the login is async, so a flood of logins waits
in that executor's queue and holds neither the event loop nor a worker thread.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Request

from backend.auth import service
from backend.auth.schemas import (
    CreateUserRequest,
    LoginRequest,
    OwnPasswordRequest,
    PasswordRequest,
    RoleRequest,
    TokenResponse,
    UserOut,
)
from backend.auth.tokens import TokenClaims
from backend.deps import AdminDep, CallerDep, KnownAccountsDep, LoginThrottleDep, SettingsDep
from db.models import User

router = APIRouter()
auth = APIRouter(prefix="/api/auth", tags=["auth"])
users = APIRouter(prefix="/api/users", tags=["users"])

UsernamePath = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")]


def _address(request: Request) -> str | None:
    return request.client.host if request.client else None


def _out(user: User) -> UserOut:
    return UserOut.model_validate(user, from_attributes=True)


@auth.post("/login")
async def login(
    body: LoginRequest,
    request: Request,
    settings: SettingsDep,
    throttle: LoginThrottleDep,
    known: KnownAccountsDep,
) -> TokenResponse:
    """A bearer token; 401 for an unknown user or a wrong password (the same answer, in the same
    time), 429 with Retry-After after repeated failures for the account or the address."""
    assert settings.database_url is not None
    token = await service.login(
        database_url=settings.database_url,
        username=body.username,
        password=body.password,
        address=_address(request),
        throttle=throttle,
        known=known,
        settings=settings,
    )
    # For the audit log (backend/audit/service.py): a login carries no token yet, and only a
    # successful one may name its account (a failed one could name anything, a password too).
    request.state.audit_actor = body.username
    return token


@auth.get("/me")
async def me(caller: CallerDep) -> dict[str, str]:
    return {"username": caller.username, "role": caller.role}


@auth.post("/password")
async def change_own_password(
    body: OwnPasswordRequest,
    request: Request,
    caller: CallerDep,
    settings: SettingsDep,
    throttle: LoginThrottleDep,
    known: KnownAccountsDep,
) -> TokenResponse:
    """Change your own password (the old one is needed): your other sessions end, and the
    answer is a new token for this one."""
    assert settings.database_url is not None
    return await service.change_own_password(
        database_url=settings.database_url,
        claims=TokenClaims(caller.username, caller.role, caller.version),
        old_password=body.old_password,
        new_password=body.new_password,
        throttle=throttle,
        address=_address(request),
        known=known,
        settings=settings,
    )


@users.get("")
def list_users(settings: SettingsDep, caller: AdminDep) -> list[UserOut]:
    assert settings.database_url is not None
    return [_out(u) for u in service.list_users(settings.database_url)]


@users.post("/{username}", status_code=201)
def create_user(
    username: UsernamePath,
    body: CreateUserRequest,
    settings: SettingsDep,
    known: KnownAccountsDep,
    caller: AdminDep,
) -> UserOut:
    """Create an account (409 if the name is taken; 422 for a password under 8 characters)."""
    assert settings.database_url is not None
    return _out(
        service.create_user(
            settings.database_url,
            username=username,
            password=body.password,
            role=body.role,
            known=known,
        )
    )


@users.put("/{username}/role")
def set_role(
    username: UsernamePath,
    body: RoleRequest,
    settings: SettingsDep,
    known: KnownAccountsDep,
    caller: AdminDep,
) -> UserOut:
    """Change the role; the user's tokens end (409 for the last active admin)."""
    assert settings.database_url is not None
    return _out(
        service.set_role(settings.database_url, username=username, role=body.role, known=known)
    )


@users.put("/{username}/password")
def set_password(
    username: UsernamePath,
    body: PasswordRequest,
    settings: SettingsDep,
    known: KnownAccountsDep,
    caller: AdminDep,
) -> UserOut:
    """Set a new password; the user's tokens end."""
    assert settings.database_url is not None
    return _out(
        service.set_password(
            settings.database_url, username=username, password=body.password, known=known
        )
    )


@users.post("/{username}/disable")
def disable_user(
    username: UsernamePath, settings: SettingsDep, known: KnownAccountsDep, caller: AdminDep
) -> UserOut:
    """Disable the account: it cannot log in, and its tokens end (409 for the last admin)."""
    assert settings.database_url is not None
    return _out(
        service.set_active(settings.database_url, username=username, active=False, known=known)
    )


@users.post("/{username}/enable")
def enable_user(
    username: UsernamePath, settings: SettingsDep, known: KnownAccountsDep, caller: AdminDep
) -> UserOut:
    assert settings.database_url is not None
    return _out(
        service.set_active(settings.database_url, username=username, active=True, known=known)
    )


router.include_router(auth)
router.include_router(users)
