from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from backend.runs.states import RunState
from backend.types import Key, LongText, Text
from solver.result import PlannerSummary, ShieldSummary, StandoffSummary


class RunCreate(BaseModel):
    scenario_key: Key
    method: Key
    params: dict[str, float] = Field(default_factory=dict)


Verdict = Literal["pass", "fail"]


class ParticipantStopOut(BaseModel):
    """What a per-participant stop did."""

    participant: str
    aborted_run_id: int | None = Field(
        description="the running run it took part in, aborted (None: no run was running with it)"
    )


class RunEventOut(BaseModel):
    at: float
    from_state: RunState | None
    to_state: RunState
    actor: str
    reason: str | None


class AlarmOut(BaseModel):
    at: float
    """Unix s."""
    alarm: str


class RunResultOut(BaseModel):
    """A run's outcome as the worker stored it: ``solver.result.RunResult`` (whose parts are
    used as they are) with the worker's ``end_reason`` and ``alarms``.  Every field may be
    missing from an older or partial record, and then reads as None."""

    min_pet_s: float | None = None
    signed_pet_s: float | None = None
    """ψ (s; > 0: the VUT passed first)."""
    first: str | None = None
    min_predicted_pet_s: float | None = None
    min_predicted_psi_s: float | None = None
    """The predicted ψ (s; > 0: the VUT first) of the cycle with the smallest predicted PET."""
    valid: bool | None = None
    invalid_reason: str | None = None
    standoff: dict[str, StandoffSummary] | None = None
    standoff_resolved_at_s: float | None = None
    trigger_t_s: float | None = None
    samples: dict[str, int] | None = None
    target_pet_s: float | None = None
    psi_command_s: float | None = None
    pet_error_s: float | None = None
    planner: PlannerSummary | None = None
    interaction_start_s: float | None = None
    rationality_check_fired: bool | None = None
    rationality_check_t_s: float | None = None
    shield: ShieldSummary | None = None
    end_reason: str | None = None
    alarms: list[AlarmOut] | None = None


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
    result: RunResultOut | None
    abort_reason: str | None
    campaign_id: int | None
    psi_target_s: float | None
    """ψ* of a campaign's run (s; > 0: the VUT first)."""
    weight: float | None
    """p(ψ*)/q(ψ*) of a campaign's run; None outside campaigns and in fixed mode."""
    psi_command_s: float | None
    """The ψ the planner was told (s), set when the run started: ψ* corrected by the campaign's
    calibration (docs/method.md §9); None when nothing corrected it."""
    site: dict[str, Any] | None = Field(
        default=None,
        description="The field's site when the run started (docs/site.md: origin, bearing, "
        "UTM zone, geofences in the map frame); none on a field without one",
    )
    verdict: Verdict | None = Field(
        default=None, description="an operator's judgement of the run; None: not judged"
    )
    verdict_comment: str | None = None
    verdict_by: str | None = None
    verdict_at: float | None = Field(
        default=None, description="when the verdict or comment was last set (unix s)"
    )


class VerdictIn(BaseModel):
    """An operator's verdict and comment on a run that has ended; both may be cleared (None)."""

    verdict: Verdict | None
    comment: LongText | None = None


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
