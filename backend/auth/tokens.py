"""Bearer tokens (JWT, HS256) that carry the account's role and token version.

A token is only as good as the account it names: ``users.token_version`` is bumped on a role or
password change and on deactivation, and every request compares it (backend/deps.py), so a
demoted or disabled user's old tokens stop working at once, not when they expire.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import jwt

from backend.errors import Forbidden, Unauthorized

Role = Literal["viewer", "operator", "instructor", "admin"]
ROLES: tuple[Role, ...] = ("viewer", "operator", "instructor", "admin")
ROLE_RANK: dict[str, int] = {role: rank for rank, role in enumerate(ROLES)}


@dataclass(frozen=True)
class TokenClaims:
    """What a valid token says: who, with which role, issued at which ``token_version``."""

    username: str
    role: str
    version: int


def issue_token(*, username: str, role: str, version: int, secret: str, ttl_s: int) -> str:
    now = int(time.time())
    claims = {"sub": username, "role": role, "ver": version, "iat": now, "exp": now + ttl_s}
    return jwt.encode(claims, secret, algorithm="HS256")


def decode_token(token: str, *, secret: str) -> TokenClaims:
    """The claims of a token whose signature and expiry are valid; Unauthorized otherwise.

    This says nothing about the account now: the caller checks the version (backend/deps.py).
    """
    try:
        claims = jwt.decode(
            token, secret, algorithms=["HS256"], options={"require": ["exp", "sub", "ver"]}
        )
    except jwt.PyJWTError as exc:
        raise Unauthorized(f"invalid or expired token: {exc}") from None
    role, version = claims.get("role"), claims.get("ver")
    if role not in ROLE_RANK:
        raise Unauthorized("token carries no valid role")
    if not isinstance(version, int) or isinstance(version, bool):
        raise Unauthorized("token carries no valid version")
    return TokenClaims(username=str(claims["sub"]), role=str(role), version=version)


def require_role(role: str, needed: Role) -> None:
    if ROLE_RANK[role] < ROLE_RANK[needed]:
        raise Forbidden(f"this needs the {needed} role; you are {role}")
