from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from mqtt_bridge.protocol import FixQuality
from solver.scenario import Role

# ``hold``: nothing arms until an instructor confirms the go (after an e-stop, or a crash).
FieldState = Literal["idle", "armed", "running", "resetting", "estopped", "hold"]


class ParticipantOut(BaseModel):
    id: str
    role: Role | None
    online: bool
    age_s: float | None
    rate_hz: float
    latency_s: float | None
    lost: int
    ready: bool
    mode: str | None
    watchdog: Literal["ok", "tripped"] | None
    fix: FixQuality | None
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


class EstopParticipantOut(BaseModel):
    id: str
    sent_at: float = Field(description="when the e-stop was first sent to it (unix s)")
    sends: int = Field(description="how often it was sent: re-sent until acknowledged")
    acked_at: float | None = Field(description="when its acknowledgement arrived (unix s)")
    refused: str | None = Field(description="its reason, if it acknowledged with ok=false")


class EstopOut(BaseModel):
    """The latest emergency stop and, per participant, sent → acknowledged."""

    key: str
    at: float
    actor: str
    role: str
    confirmed: bool = Field(description="every participant acknowledged it")
    confirmed_at: float | None
    alarm: str | None = Field(description="who has not acknowledged, once 200 ms have passed")
    active: bool = Field(description="still re-sent to whoever has not acknowledged")
    participants: list[EstopParticipantOut]


class FieldStatus(BaseModel):
    field_id: str
    state: FieldState
    reason: str | None
    active_run_id: int | None
    estop_latched: bool
    hold_reason: str | None = Field(
        description="while set, nothing arms until an instructor confirms the go"
    )
    hold_allows_reset: bool = Field(
        description="on hold, the field may still bring participants back to their start poses"
    )
    estop: EstopOut | None
    database_ok: bool
    records_waiting: str | None = Field(
        default=None,
        description="records (audit rows, an e-stop's latch and record, run transitions) kept "
        "on the API's disk until the database takes them, or None when none wait",
    )
    participants: list[ParticipantOut]
    services: list[ServiceOut]
