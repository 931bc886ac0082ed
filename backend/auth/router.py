from __future__ import annotations

from fastapi import APIRouter

from backend.auth import service
from backend.auth.schemas import LoginRequest, TokenResponse
from backend.deps import CallerDep, SessionDep, SettingsDep

router = APIRouter(prefix="/api/auth", tags=["auth"])


@router.post("/login")
def login(body: LoginRequest, session: SessionDep, settings: SettingsDep) -> TokenResponse:
    user = service.authenticate(session, username=body.username, password=body.password)
    token = service.issue_token(
        username=user.username,
        role=user.role,
        secret=settings.secret_key,
        ttl_s=settings.token_ttl_s,
    )
    return TokenResponse(access_token=token, username=user.username, role=user.role)


@router.get("/me")
def me(caller: CallerDep) -> dict[str, str]:
    return {"username": caller.username, "role": caller.role}
