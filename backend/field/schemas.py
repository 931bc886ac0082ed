from __future__ import annotations

from pydantic import BaseModel


class ParticipantOut(BaseModel):
    id: str
    role: str | None
    online: bool
    age_s: float | None
    rate_hz: float
    latency_s: float | None
    lost: int
    ready: bool
    mode: str | None
    watchdog: str | None
    fix: str | None


class ServiceOut(BaseModel):
    id: str
    online: bool
    healthy: bool
    detail: str | None
    t: float


class FieldStatus(BaseModel):
    field_id: str
    state: str
    reason: str | None
    active_run_id: int | None
    estop_latched: bool
    database_ok: bool
    participants: list[ParticipantOut]
    services: list[ServiceOut]
