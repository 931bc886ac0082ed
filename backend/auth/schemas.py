from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from backend.types import Username

UserRole = Literal["viewer", "operator", "instructor", "admin"]


class LoginRequest(BaseModel):
    username: Username
    password: str = Field(min_length=1, max_length=256)


class TokenResponse(BaseModel):
    access_token: str
    token_type: str = "bearer"
    username: str
    role: str


class UserOut(BaseModel):
    username: str
    role: UserRole
    active: bool
    created_at: float
    """Unix seconds."""


class CreateUserRequest(BaseModel):
    """The username is the path's (so the audit row names the account)."""

    password: str = Field(min_length=1, max_length=256)
    role: UserRole


class RoleRequest(BaseModel):
    role: UserRole


class PasswordRequest(BaseModel):
    password: str = Field(min_length=1, max_length=256)


class OwnPasswordRequest(BaseModel):
    old_password: str = Field(min_length=1, max_length=256)
    new_password: str = Field(min_length=1, max_length=256)
