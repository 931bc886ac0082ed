"""The campaign file (docs/metrics.md, "The campaign file"): one model and one builder.

``troublemaker campaign`` writes it (engine.runner, lockstep), ``GET
/api/campaigns/{id}/campaign.json`` serves it (backend.campaigns.service, real time), and the
report reads it (engine.report).  ``load_campaign_file`` reads a file of any of them, older
ones too: every key not every writer has is optional, and one that is wrong raises
CampaignFileError naming it (``runs[1].vut.speed_mps: ...``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import ErrorDetails

from solver.conflict import VehicleSize
from solver.exposure.estimate import EstimateError, severe_probability
from solver.exposure.io import PetObservations
from solver.exposure.proposal import TwoSidedNormalProposal
from solver.metrics import INVALID_LIMITS, CampaignMetrics, RunMetrics, RunRecord, TargetTrack
from solver.pet import Overlap, Who
from solver.risk import RISK_M_S, RISK_N_S

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pose = tuple[Finite, Finite, Finite]
"""[x, y, yaw] of a footprint's centre (m, rad)."""


class CampaignFileError(ValueError):
    """A campaign file that cannot be read; the message says which field is wrong."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True)


class VehicleTrack(_Model):
    """One vehicle's record on the run's clock (``CampaignRun.t_s``)."""

    speed_mps: list[Finite]
    pose: list[Pose]
    length_m: Finite
    width_m: Finite
    lateral_offset_m: list[Finite] | None = None


class PredictedPet(_Model):
    """The planner's live predicted PET over the run (t on the run's clock, s)."""

    t_s: list[Finite]
    pet_s: list[Finite]


class RunSample(_Model):
    """The run's draw (solver.exposure.sampling ``SampledScenario.to_dict``); the report reads
    the start offset, the rest is kept as drawn."""

    model_config = ConfigDict(extra="allow", frozen=True)
    start_offset_m: Finite | None = None


class OverlapRecord(_Model):
    """Both in the conflict area at once (solver.pet.Overlap), on the run's clock (s)."""

    started_by: Who
    t_start_s: Finite
    t_end_s: Finite | None = None

    @classmethod
    def of(cls, overlap: Overlap) -> OverlapRecord:
        return cls(
            started_by=overlap.started_by,
            t_start_s=round(overlap.t_start_s, 3),
            t_end_s=None if overlap.t_end_s is None else round(overlap.t_end_s, 3),
        )

    def overlap(self) -> Overlap:
        return Overlap(self.started_by, self.t_start_s, self.t_end_s)


class RunEnd(_Model):
    state: str
    reason: str | None


class RunVerdict(_Model):
    """An operator's judgement of a run on the field (the API's ``PUT /api/runs/{id}/verdict``);
    lockstep runs have none."""

    verdict: Literal["pass", "fail"] | None = None
    comment: str | None = None
    by: str | None = None
    at: Finite | None = None
    """When it was last set (unix s)."""


class CampaignRun(_Model):
    """One run: its ψ*, what it measured, its curves, and (once measured with the others) its
    metrics (``solver.metrics.RunMetrics`` as plain JSON)."""

    run_id: str
    psi_target_s: Finite | None = None
    psi_command_s: Finite | None = None
    weight: Finite | None = None
    signed_pet_s: Finite | None = None
    vut_entered_conflict: bool
    delta_reached: bool = False
    """Whether the game's rationality check fired (the run's ``rationality_check_fired``)."""
    standoff: bool = False
    overlap: OverlapRecord | None = None
    """Both in the conflict area at once (then ``signed_pet_s`` is null): who started it."""
    t_s: list[Finite]
    vut: VehicleTrack
    targets: dict[str, VehicleTrack]
    sample: RunSample | None = None
    params: dict[str, Finite] | None = None
    """The run's concrete parameter values (solver.scenario.Scenario.validate_params)."""
    result: dict[str, Any] | None = None
    """The run's result as stored (solver.result.RunResult.to_json and the runner's keys)."""
    predicted_pet: PredictedPet | None = None
    outcome: RunEnd | None = None
    draw: int | None = None
    attempt: int | None = None
    metrics: dict[str, Any] | None = None
    verdict: RunVerdict | None = None

    @model_validator(mode="after")
    def _one_clock(self) -> CampaignRun:
        n = len(self.t_s)
        tracks = {"vut": self.vut, **{f"targets.{k}": v for k, v in self.targets.items()}}
        for name, track in tracks.items():
            for key in ("speed_mps", "pose", "lateral_offset_m"):
                values = getattr(track, key)
                if values is not None and len(values) != n:
                    raise ValueError(f"{name}.{key}: {len(values)} samples, expected {n}")
        return self

    def record(self) -> RunRecord:
        """The run as ``solver.metrics`` measures it."""

        def size(track: VehicleTrack) -> VehicleSize:
            return VehicleSize(track.length_m, track.width_m)

        return RunRecord(
            run_id=self.run_id,
            t_s=np.asarray(self.t_s, dtype=float),
            vut_speed_mps=np.asarray(self.vut.speed_mps, dtype=float),
            vut_pose=np.asarray(self.vut.pose, dtype=float).reshape(-1, 3),
            vut_size=size(self.vut),
            targets={
                tid: TargetTrack(
                    speed_mps=np.asarray(tr.speed_mps, dtype=float),
                    pose=np.asarray(tr.pose, dtype=float).reshape(-1, 3),
                    size=size(tr),
                    lateral_offset_m=None
                    if tr.lateral_offset_m is None
                    else np.asarray(tr.lateral_offset_m, dtype=float),
                )
                for tid, tr in self.targets.items()
            },
            signed_pet_s=self.signed_pet_s,
            vut_entered_conflict=self.vut_entered_conflict,
            delta_reached=self.delta_reached,
            standoff=self.standoff,
            psi_target_s=self.psi_target_s,
            weight=self.weight,
            overlap=None if self.overlap is None else self.overlap.overlap(),
        )


class Naturalistic(_Model):
    source: str = "?"
    provenance: str = "unspecified"
    """observed, simulated, synthetic or unspecified (solver.exposure.io)."""
    signed_pet_s: list[Finite] | None = None


class Exposure(_Model):
    naturalistic: Naturalistic | None = None
    proposal: dict[str, Any] | None = None
    """The proposal's ``describe()`` (solver.exposure.proposal); None outside proposal mode."""


class RiskShape(_Model):
    """The risk value's style knobs m and n (s; solver.risk)."""

    m_s: Finite = RISK_M_S
    n_s: Finite = RISK_N_S


class CampaignFile(_Model):
    campaign_id: str = "campaign"
    method: str | None = None
    mode: str | None = None
    scenario: str | None = None
    vut: str | None = None
    seed: int | None = None
    created: str | None = None
    clock: str | None = None
    """``lockstep`` or ``real time``."""
    synthetic_runs: bool = False
    """True when the runs were made up (to exercise the report): neither track nor simulator."""
    risk: RiskShape = RiskShape()
    exposure: Exposure = Exposure()
    calibration: dict[str, Any] | None = None
    start_spread_m: Finite | None = None
    wall_time_s: float | None = None
    runs: list[CampaignRun] = Field(min_length=1)
    summary: dict[str, Any] | None = None
    """Table II's numbers (``campaign_summary``) and the writer's own counts."""

    def to_json(self) -> dict[str, Any]:
        """The file's JSON (a key its writer does not know is null)."""
        return self.model_dump(mode="json")


def load_campaign_file(data: Mapping[str, Any]) -> CampaignFile:
    """A campaign file from its JSON; CampaignFileError names the first bad field."""
    try:
        return CampaignFile.model_validate(data)
    except ValidationError as exc:
        raise CampaignFileError(_explain(exc.errors()[0])) from None


def _explain(error: ErrorDetails) -> str:
    """One validation error as ``where: what``, where is a path like ``runs[1].vut``."""
    *parents, last = error["loc"] or ("campaign",)

    def path(loc: Sequence[int | str]) -> str:
        return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")

    where = path([*parents, last])
    kind = error["type"]
    if kind == "missing":
        return f"{path(parents) or 'campaign'}: missing field {last!r}"
    if where == "runs" and kind == "too_short":
        return "campaign: 'runs' must be a non-empty list"
    if kind in ("dict_type", "model_type"):
        return f"{where}: expected an object, got {error['input']!r}"
    if kind.startswith(("float", "finite")):
        return f"{where}: expected a finite number or null, got {error['input']!r}"
    if kind == "value_error":
        return f"{where}.{error['ctx']['error']}"
    return f"{where}: {error['msg']}"


# -- writing it --------------------------------------------------------------------------------


def exposure_record(
    observations: PetObservations, *, source: str, proposal: TwoSidedNormalProposal | None
) -> Exposure:
    """The ``exposure`` part of a campaign file."""
    return Exposure(
        naturalistic=Naturalistic(
            source=source,
            provenance=observations.provenance,
            signed_pet_s=observations.signed_pet_s.round(3).tolist(),
        ),
        **({} if proposal is None else {"proposal": proposal.describe()}),
    )


def campaign_summary(metrics: CampaignMetrics) -> dict[str, Any]:
    """Table II's numbers of a campaign (what the CLI prints and ``bench table2`` reads), plus
    P(severe) under p when every valid run has a weight and there are at least two."""

    def value(mean: Any) -> float | None:
        return None if mean is None else mean.mean

    valid = [r for r in metrics.runs if r.valid]
    summary: dict[str, Any] = {
        "runs": metrics.n_runs,
        "valid_runs": metrics.n_valid,
        "invalid_by_reason": dict(metrics.invalid_by_reason),
        "mean_min_pet_error_s": value(metrics.pet_error_s),
        "mean_min_pet_error_se_s": None
        if metrics.pet_error_s is None
        else metrics.pet_error_s.std_error,
        "vut_max_jerk_mps3": value(metrics.max_jerk_mean_mps3),
        "vut_max_jerk_max_mps3": metrics.max_jerk_max_mps3,
        "velocity_hausdorff": metrics.velocity_hausdorff_mean,
        "severe_conflict_rate": None if metrics.severe is None else metrics.severe.rate,
        "severe_conflict_ci": None
        if metrics.severe is None
        else [metrics.severe.ci_low, metrics.severe.ci_high],
        "collisions": metrics.collisions,
        "collisions_started_by_target": metrics.collisions_started_by.get("target", 0),
        "collisions_started_by_vut": metrics.collisions_started_by.get("vut", 0),
        "overlaps": metrics.overlaps,
        "overlaps_started_by_target": metrics.overlaps_started_by.get("target", 0),
        "target_limit_runs": metrics.invalid_by_reason.get(INVALID_LIMITS, 0),
    }
    weights = [r.weight for r in valid]
    if valid and all(w is not None for w in weights):
        psi = np.array([r.signed_pet_s for r in valid], dtype=float)
        try:
            estimate = severe_probability(psi, np.array(weights, dtype=float))
        except EstimateError:  # fewer than two runs: no interval, so no estimate
            pass
        else:
            summary["p_severe_under_p"] = estimate.to_dict()
    return summary


def build_campaign_file(
    *,
    campaign_id: str,
    method: str,
    mode: str,
    scenario: str,
    seed: int,
    clock: str,
    exposure: Exposure,
    calibration: Mapping[str, Any] | None,
    start_spread_m: float,
    runs: Sequence[CampaignRun],
    metrics: CampaignMetrics,
    summary: Mapping[str, Any],
    vut: str | None = None,
    created: str | None = None,
    wall_time_s: float | None = None,
) -> CampaignFile:
    """The file of ``runs`` measured together as ``metrics`` (``campaign_metrics`` over their
    records, in their order, with the risk shape of solver.risk): each run with its metrics,
    and the summary, ``campaign_summary`` with the writer's own ``summary`` counts."""
    return CampaignFile(
        campaign_id=campaign_id,
        method=method,
        mode=mode,
        scenario=scenario,
        vut=vut,
        seed=seed,
        created=created,
        clock=clock,
        synthetic_runs=False,
        risk=RiskShape(),
        exposure=exposure,
        calibration=None if calibration is None else dict(calibration),
        start_spread_m=start_spread_m,
        wall_time_s=wall_time_s,
        runs=[
            run.model_copy(update={"metrics": metrics_record(m)})
            for run, m in zip(runs, metrics.runs, strict=True)
        ],
        summary={**campaign_summary(metrics), **summary},
    )


def metrics_record(measured: RunMetrics) -> dict[str, Any]:
    """A run's metrics as the campaign file holds them (plain JSON)."""
    return _jsonable(dataclasses.asdict(measured))  # type: ignore[no-any-return]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.floating | np.integer):
        return value.item()
    return value
