"""Campaigns over HTTP: the request that schedules one, and what is shown of it.

Units are SI (s); ψ is the signed PET over the conflict area (> 0: the VUT passed first), ψ* the
PET a run was asked for (docs/exposure.md, docs/metrics.md).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from backend.runs.states import RunState
from backend.scenarios.schemas import RiskShapeOut
from backend.types import Key
from solver.exposure.sampling import START_SPREAD_MAX_M

Sampling = Literal["fixed", "naturalistic", "proposal"]
MAX_RUNS = 200
# |ψ| beyond this is no conflict at all (r(ψ) = 0 from |ψ| = 6 s); the bound keeps input sane.
PET_BOUND_S = 30.0
# Narrower than this, q(ψ*) of a draw can underflow to 0 and its weight p/q is no number.
MIN_PROPOSAL_STD_S = 0.05


Where = Literal["field", "simulation"]
MAX_SIMULATED_RUNS = 10_000
MAX_ROUND_SIZE = 1000


class CampaignCreate(BaseModel):
    scenario_key: Key
    method: Key
    sampling: Sampling
    where: Where = Field(
        "field",
        description="field: one real-time run per draw on the field; simulation: the draws "
        "simulated in lockstep by the queue's workers (backend/campaigns/lockstep.py).",
    )
    runs: int = Field(
        ge=1,
        le=MAX_SIMULATED_RUNS,
        description=f"How many runs to queue (at most {MAX_RUNS} on the field).",
    )
    vut: Key | None = Field(
        None, description="The simulated VUT (simulation only; default nominal)."
    )
    round_size: int = Field(
        10,
        ge=1,
        le=MAX_ROUND_SIZE,
        description="Simulation: draws per calibration round; a round's draws run in "
        "parallel, each commanded with what the rounds before it realised.",
    )
    repeat_invalid: int = Field(
        0, ge=0, le=10, description="Simulation: rerun an invalid run's draw up to this often."
    )
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Same request and seed, same draws.")
    pet_s: float | None = Field(
        None, ge=-PET_BOUND_S, le=PET_BOUND_S, description="ψ* of every run (s); fixed only."
    )
    proposal_mean_s: float | None = Field(
        None,
        ge=0.0,
        le=PET_BOUND_S,
        description="Centre |ψ| of q, a normal for each passing order (s); proposal only.",
    )
    proposal_std_s: float | None = Field(
        None, ge=MIN_PROPOSAL_STD_S, le=PET_BOUND_S, description="Std of q (s); proposal only."
    )
    calibrate: bool = Field(
        True,
        description="Correct the ψ commanded to the planner by what the campaign's earlier "
        "runs realised (method troublemaker; errors stay against ψ*).",
    )
    start_spread_m: float = Field(
        0.0,
        ge=0.0,
        le=START_SPREAD_MAX_M,
        description="Move each target start by an offset uniform in ± this (m) from the one ψ* "
        "asks for, so that the game, not the start, creates the conflict.",
    )


class CampaignProgress(BaseModel):
    """How many of the campaign's runs are in each state."""

    total: int
    queued: int
    armed: int
    running: int
    completed: int
    aborted: int
    cancelled: int


class CampaignSpec(BaseModel):
    """What was asked for, with the proposal's defaults filled in (proposal mode)."""

    scenario_key: str
    method: str
    sampling: Sampling
    runs: int
    seed: int
    pet_s: float | None
    proposal_mean_s: float | None
    proposal_std_s: float | None
    calibrate: bool
    start_spread_m: float


class SimulationProgress(BaseModel):
    """A simulated campaign's draws on the queue, and its calibration round."""

    status: Literal["running", "paused", "cancelled", "finished"]
    total: int
    done: int
    running: int
    queued: int
    """Queued, parked by a pause, or waiting for their round."""
    cancelled: int
    retried: int
    """Draws run again because their worker died."""
    round: int
    """The round being run (1-based)."""
    rounds: int
    round_size: int
    vut: str


class CampaignOut(BaseModel):
    id: int
    kind: Literal["field", "lockstep"] = "field"
    spec: CampaignSpec
    data_source: str
    data_provenance: str
    """Of the naturalistic PET data: observed, simulated, synthetic or unspecified."""
    created_by: str | None
    created_at: float
    status: Literal["active", "finished"]
    """``active`` while a run is queued, armed or running."""
    progress: CampaignProgress
    simulation: SimulationProgress | None = None
    """A simulated (lockstep) campaign's progress; None on the field."""


class CampaignRunOut(BaseModel):
    """One run of a campaign; the measured figures once it has completed with telemetry."""

    id: int
    index: int
    """1-based position in the campaign's draws."""
    state: RunState
    queue_position: int | None
    started_at: float | None
    ended_at: float | None
    abort_reason: str | None
    psi_target_s: float | None
    psi_command_s: float | None
    """The ψ the planner was told (s): ψ* corrected by the campaign's calibration, from the
    run's result; None before it ran or without a planner."""
    weight: float | None
    clipped: bool | None
    """Whether the start distance that ψ* asked for was outside its range (docs/exposure.md)."""
    start_offset_m: float | None
    """The draw's offset of the target start from the one ψ* asks for (m; > 0: farther out)."""
    signed_pet_s: float | None
    """Measured ψ (s), from the run's result."""
    pet_error_s: float | None
    """|ψ − ψ*| (s)."""
    risk: float | None
    severe: bool | None
    vut_max_jerk_mps3: float | None
    collision: bool | None
    valid: bool | None
    invalid_reasons: list[str]
    measured: bool
    verdict: Literal["pass", "fail"] | None = None
    """An operator's verdict on the run (``PUT /api/runs/{id}/verdict``); None: not judged."""
    verdict_comment: str | None = None
    """True when the run's persisted telemetry went into the summary."""


class EstimateOut(BaseModel):
    """An importance-sampling estimate under p (solver/exposure/estimate.py)."""

    value: float
    std_error: float
    ci_low: float
    ci_high: float
    confidence: float
    n: int
    effective_n: float
    estimator: str
    interval: str
    self_normalised_value: float


class CampaignSummary(BaseModel):
    """Table II over the completed runs with telemetry (docs/metrics.md, "Per campaign")."""

    runs: int
    valid_runs: int
    invalid_by_reason: dict[str, int]
    mean_min_pet_error_s: float | None
    mean_min_pet_error_se_s: float | None
    vut_max_jerk_mps3: float | None
    """Mean over valid runs of each run's max |jerk| (m/s³)."""
    vut_max_jerk_max_mps3: float | None
    velocity_hausdorff: float | None
    """Mean pairwise velocity Hausdorff distance of the targets (m/s)."""
    severe_conflict_rate: float | None
    severe_conflict_ci: list[float] | None
    collisions: int
    collisions_started_by_target: int = 0
    """Collisions where the target moved into the VUT (docs/metrics.md): never, with the shield."""
    collisions_started_by_vut: int = 0
    overlaps: int = 0
    """Runs where both were in the conflict area at once (invalid, reason ``overlap``)."""
    overlaps_started_by_target: int = 0
    target_limit_runs: int = 0
    """Runs where a target broke its motion limits."""
    p_severe_under_p: EstimateOut | None = None
    """Present when every valid run has a weight and there are at least two."""
    unmeasured_run_ids: list[int]
    """Completed runs left out because their telemetry is missing or incomplete."""


class DrawOut(BaseModel):
    """One draw of a simulated campaign; its last attempt's figures once it is done."""

    index: int
    """1-based."""
    status: Literal["waiting", "queued", "parked", "running", "done", "cancelled"]
    round: int
    """1-based."""
    psi_target_s: float | None
    psi_command_s: float | None
    weight: float | None
    signed_pet_s: float | None
    pet_error_s: float | None
    risk: float | None
    severe: bool | None
    valid: bool | None
    attempts: int
    tries: int
    """Jobs that started it (more than one: a worker died with it)."""


class CampaignDetail(CampaignOut):
    runs: list[CampaignRunOut]
    draws: list[DrawOut] = []
    """A simulated campaign's draws (its ``runs`` are empty: no field run was made)."""
    summary: CampaignSummary | None
    """None until a run has completed with telemetry."""
    risk: RiskShapeOut
    """The m and n the campaign's risk values and severe band are measured with."""


class CampaignCancelled(BaseModel):
    campaign: CampaignOut
    cancelled_run_ids: list[int]
    still_running_run_ids: list[int]
    """A running run is not cancelled: an instructor stops it."""
