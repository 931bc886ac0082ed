from __future__ import annotations

from pydantic import BaseModel, Field

from backend.types import Username


class LoginRequest(BaseModel):
    username: Username
    password: str = Field(min_length=1, max_length=256)


class TokenResponse(BaseModel):
    access_token: str
    token_type: str = "bearer"
    username: str
    role: str
