from __future__ import annotations

from pydantic import BaseModel, Field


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
    clock_offset_s: float | None = Field(
        default=None,
        description="Add to the participant's timestamps to get the cloud's clock (s): the "
        "minimum of receive minus send time over the last 10 s.  None before any state.",
    )
    clock_offset_uncertainty_s: float | None = Field(
        default=None,
        description="How much that minimum moved over the window (s): latency jitter, drift, "
        "a clock step in progress.  None until the window holds two of its 2 s buckets.",
    )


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
