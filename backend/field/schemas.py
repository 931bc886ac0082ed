from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from mqtt_bridge.protocol import FixQuality
from solver.scenario import Role

# ``hold``: nothing arms until an instructor confirms the go (after an e-stop, or a crash).
# The go/no-go's checks, per participant (backend/field/gonogo.py).
CheckName = Literal["online", "rtk_fixed", "fresh", "start_pose", "link", "clock", "geofence"]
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
    battery_pct: float | None = Field(
        default=None, description="the device's battery (%), where it reports one"
    )
    gnss_age_s: float | None = Field(
        default=None,
        description="age of its newest position solution when it last said (s), where reported",
    )
    link_age_s: float | None = Field(
        default=None,
        description="since it last received anything on the link it acts on, when it last said "
        "(s), where reported (docs/protocol.md, status)",
    )


class GoCheckOut(BaseModel):
    name: CheckName
    ok: bool
    reason: str | None = Field(description="why it is red (None when green)")


class ParticipantGoOut(BaseModel):
    id: str
    ok: bool
    reason: str | None = Field(description="its first red check's reason")
    checks: list[GoCheckOut]


class GoNoGoOut(BaseModel):
    """The go/no-go of the run waiting to arm: every participant's checks, and whether an
    instructor confirmed exactly this one (docs/safety.md, "Go/no-go")."""

    run_id: int | None = Field(description="the run it is for; None when no run waits to arm")
    generation: int = Field(
        description="moves on whenever the run changes or a check turns red: a confirmation "
        "names the generation it saw, and one of an older generation does not count"
    )
    go: bool
    reason: str | None = Field(description="the first red check, None on a go")
    required: bool = Field(description="whether arming waits for an instructor's confirmation")
    confirmed: bool
    confirmed_by: str | None
    confirmed_at: float | None
    participants: list[ParticipantGoOut]


class GoConfirmIn(BaseModel):
    generation: int = Field(ge=0, description="the go/no-go's generation the instructor saw")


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
    gonogo: GoNoGoOut
