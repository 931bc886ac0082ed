from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from backend.runs.states import RunState
from backend.types import Key, Text


class RunCreate(BaseModel):
    scenario_key: Key
    method: Key
    params: dict[str, float] = Field(default_factory=dict)


class RunEventOut(BaseModel):
    at: float
    from_state: RunState | None
    to_state: RunState
    actor: str
    reason: str | None


class RunOut(BaseModel):
    id: int
    scenario_key: str
    method: str
    params: dict[str, float]
    state: RunState
    queue_position: int | None
    created_by: str | None
    created_at: float
    armed_at: float | None
    started_at: float | None
    ended_at: float | None
    result: dict[str, Any] | None
    abort_reason: str | None
    campaign_id: int | None
    psi_target_s: float | None
    """ψ* of a campaign's run (s; > 0: the VUT first)."""
    weight: float | None
    """p(ψ*)/q(ψ*) of a campaign's run; None outside campaigns and in fixed mode."""
    psi_command_s: float | None
    """The ψ the planner was told (s), set when the run started: ψ* corrected by the campaign's
    calibration (docs/method.md §9); None when nothing corrected it."""


class MetricOut(BaseModel):
    """One criterion of a run: what was measured against what was expected (CARLA style)."""

    name: str
    value: float | None
    expected: float | None
    units: str


class RunDetail(RunOut):
    events: list[RunEventOut]
    metrics: list[MetricOut]


class StopRequest(BaseModel):
    reason: Text | None = None


class QueueOrder(BaseModel):
    run_ids: list[int] = Field(min_length=1, max_length=1000)
