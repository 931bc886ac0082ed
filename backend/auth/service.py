"""Users, password hashes (argon2) and bearer tokens (JWT, HS256)."""

from __future__ import annotations

import time
from typing import Literal

import jwt
from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.errors import Forbidden, Unauthorized
from db.models import User

Role = Literal["viewer", "operator", "instructor", "admin"]
ROLE_RANK: dict[str, int] = {"viewer": 0, "operator": 1, "instructor": 2, "admin": 3}
_hasher = PasswordHasher()


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def ensure_user(session: Session, *, username: str, password: str, role: Role) -> User:
    """Create the user if missing (used for the bootstrap admin); never overwrites a password."""
    user = session.scalar(select(User).where(User.username == username))
    if user is None:
        user = User(
            username=username,
            password_hash=hash_password(password),
            role=role,
            created_at=time.time(),
        )
        session.add(user)
        session.flush()
    return user


def authenticate(session: Session, *, username: str, password: str) -> User:
    user = session.scalar(select(User).where(User.username == username))
    if user is None or not user.active:
        raise Unauthorized("unknown user or wrong password")
    try:
        _hasher.verify(user.password_hash, password)
    except (VerifyMismatchError, InvalidHashError):
        raise Unauthorized("unknown user or wrong password") from None
    return user


def issue_token(*, username: str, role: str, secret: str, ttl_s: int) -> str:
    now = int(time.time())
    return jwt.encode(
        {"sub": username, "role": role, "iat": now, "exp": now + ttl_s}, secret, algorithm="HS256"
    )


def decode_token(token: str, *, secret: str) -> tuple[str, str]:
    """(username, role) of a valid token; Unauthorized otherwise."""
    try:
        claims = jwt.decode(
            token, secret, algorithms=["HS256"], options={"require": ["exp", "sub"]}
        )
    except jwt.PyJWTError as exc:
        raise Unauthorized(f"invalid or expired token: {exc}") from None
    role = claims.get("role")
    if role not in ROLE_RANK:
        raise Unauthorized("token carries no valid role")
    return str(claims["sub"]), str(role)


def require_role(role: str, needed: Role) -> None:
    if ROLE_RANK[role] < ROLE_RANK[needed]:
        raise Forbidden(f"this needs the {needed} role; you are {role}")
