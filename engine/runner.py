"""Campaigns in lockstep: draw concrete scenarios (fixed ψ*, naturalistic p, or a proposal q),
run each on the simulated field, and measure them (solver.metrics) into the campaign file of
docs/metrics.md plus the ``summary`` the CLI and Table II read."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from engine.campaign_file import (
    CampaignFile,
    CampaignRun,
    OverlapRecord,
    PredictedPet,
    RunEnd,
    RunSample,
    VehicleTrack,
    build_campaign_file,
    exposure_record,
)
from engine.lockstep import run_lockstep
from sim.vut import PROFILES
from solver import catalog
from solver.calibration import PetCalibration
from solver.conflict import VehicleSize
from solver.exposure.io import PetObservations, load_pet_csv
from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import TwoSidedNormalProposal
from solver.exposure.sampling import SampledScenario, check_start_spread, draw_concrete
from solver.metrics import (
    RunRecord,
    TargetTrack,
    campaign_metrics,
    run_metrics,
)
from solver.pet import Overlap, Passage, overlap, passage
from solver.result import RunResult
from solver.scenario import Scenario

Sampling = Literal["fixed", "naturalistic", "proposal"]
DATA = Path(__file__).resolve().parents[1] / "data" / "naturalistic" / "left_turn_pet.csv"
TARGET_PET_PARAMETER = "target_pet_s"
Samples = Mapping[str, Mapping[str, Sequence[float]]]
"""Per participant: ``t`` (unix or simulated s), ``x``, ``y`` (m), ``yaw_rad``, ``speed_mps``, as
the field published them (lockstep capture or persisted telemetry)."""
MIN_SAMPLES = 2
VUT_PROFILES: tuple[str, ...] = PROFILES
"""The built-in simulated VUTs (sim.vut): what the API offers (never a PATH.py:Class, which
would load code named by a request)."""
Progress = Callable[[int, int, "DrawResult"], None]
"""(draws done, draws in all, the draw just done)"""


class MissingTelemetry(ValueError):
    """A run whose record lacks a participant (or has too few samples) to be measured."""


@dataclass(frozen=True)
class CampaignSpec:
    method: str
    sampling: Sampling
    runs: int
    scenario: str = "left-turn"
    pet_s: float | None = None
    vut: str = "nominal"
    seed: int = 0
    proposal_mean_s: float = TwoSidedNormalProposal.centre_s
    """Centre |ψ| of the proposal on each side of the floor (TwoSidedNormalProposal)."""
    proposal_std_s: float = TwoSidedNormalProposal.std_s
    data_path: Path = DATA
    repeat_invalid: int = 0
    """Run a draw whose run was invalid again, with the same ψ* and start (a new seed), up to
    this many times.  Every attempt stays in the file and in the invalid counts; repeating the
    same draw, rather than drawing anew, keeps the valid runs distributed as q (or p)."""
    calibrate: bool = True
    """Command the planner a ψ corrected by what the campaign's earlier valid runs realised
    (solver.calibration); errors, severity and weights stay those of ψ*."""
    start_spread_m: float = 0.0
    """Each run's target start moves by an offset uniform in ± this (solver.exposure.sampling)."""
    round_size: int = 1
    """The calibration is learnt in rounds of this many draws: every draw of round k is
    commanded with what rounds < k realised (docs/method.md §9).  It belongs to the campaign,
    not to the number of workers, so the runs are the same however many run them; 1 (each run
    learns from every run before it) leaves nothing to run in parallel."""

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError("a campaign needs at least one run")
        if not 0 <= self.repeat_invalid <= 10:
            raise ValueError(f"repeat_invalid must be 0..10, got {self.repeat_invalid}")
        if (self.sampling == "fixed") != (self.pet_s is not None):
            raise ValueError("--pet is required with --sampling fixed, and only there")
        check_start_spread(self.start_spread_m)
        if not 1 <= self.round_size <= 10_000:
            raise ValueError(f"round_size must be 1..10000, got {self.round_size}")


def draw_samples(
    *,
    scenario_key: str,
    sampling: Sampling,
    runs: int,
    seed: int,
    pet_s: float | None,
    proposal_mean_s: float,
    proposal_std_s: float,
    start_spread_m: float = 0.0,
    data_path: Path = DATA,
) -> tuple[PetObservations, list[SampledScenario]]:
    """The naturalistic data and the campaign's concrete scenarios (ψ*, weight, start), drawn
    with the KDE of ``data_path`` and the two-sided normal proposal of centre ``mean`` and
    ``std`` (solver.exposure.proposal), each start spread by ±``start_spread_m``.  Same
    arguments, same draws.  Raises ValueError subclasses (ScenarioError, SamplingError,
    ProposalError, PetDataError) naming what is wrong."""
    scenario = catalog.get(scenario_key)
    observations = load_pet_csv(data_path)
    density = NaturalisticDensity.fit(observations.signed_pet_s)
    proposal = TwoSidedNormalProposal(proposal_mean_s, proposal_std_s)
    samples = draw_concrete(
        density=density,
        proposal=proposal,
        mode=sampling,
        n=runs,
        seed=seed,
        psi_fixed=pet_s,
        scenario=scenario,
        start_spread_m=start_spread_m,
    )
    return observations, samples


def aims_at_psi(scenario: Scenario, method: str) -> bool:
    """Whether the method's runs aim at ψ* (then they get it as ``target_pet_s``, and a campaign
    has a command to calibrate): every method but the baseline, where the scenario takes one."""
    takes_psi = TARGET_PET_PARAMETER in {p.name for p in scenario.parameters}
    return takes_psi and method != "baseline"


def run_params(scenario: Scenario, method: str, sample: SampledScenario) -> dict[str, float]:
    """The run's concrete parameters: the sample's, plus ψ* as ``target_pet_s`` (clipped to its
    range) for methods that aim at a PET (``aims_at_psi``)."""
    params = dict(sample.params)
    if aims_at_psi(scenario, method):
        params[TARGET_PET_PARAMETER] = float(
            np.clip(sample.psi_target_s, *_range(scenario, TARGET_PET_PARAMETER))
        )
    return params


def _vut_entered_conflict(scenario: Scenario, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> bool:
    s, _ = scenario.path(scenario.vut.id).to_frenet(x, y)
    return passage(t, s, scenario.occupancy(scenario.vut.id)).t_in_s is not None


def _area_overlap(
    scenario: Scenario, t: np.ndarray, vut_pose: np.ndarray, target_pose: np.ndarray
) -> Overlap | None:
    """Both in the first target's conflict area at once, from the poses (t on any clock)."""
    target = scenario.targets[0].id

    def through(pid: str, pose: np.ndarray) -> Passage:
        s, _ = scenario.path(pid).to_frenet(pose[:, 0], pose[:, 1])
        return passage(t, s, scenario.occupancy(pid, target))

    return overlap(through(scenario.vut.id, vut_pose), through(target, target_pose))


def measure_run(
    run_id: str,
    *,
    scenario_key: str,
    samples: Samples,
    result: Mapping[str, Any],
    psi_target_s: float | None,
    weight: float | None,
    sample: Mapping[str, Any] | None,
    predicted_pets: Sequence[tuple[float, float]] = (),
) -> tuple[RunRecord, CampaignRun]:
    """One run's record for ``solver.metrics`` and its entry in the campaign file.

    Every participant's samples are put on the VUT's clock (the record's ``t_s`` starts at 0).
    ``result`` is the run's outcome as stored (``solver.result.RunResult.to_json``, with the
    keys the worker or the lockstep runner add); ``predicted_pets`` the live predicted PET
    [(t, s)] where known.  Where the result does not say whether the VUT entered the conflict
    area (``vut_entered_conflict``), that is read from the VUT's poses.  Whether both were in
    the first target's area at once is always read from the poses: such an overlap is recorded
    with who started it, and then the run has no PET, whatever the result says.
    MissingTelemetry when a participant has fewer than two samples.
    """
    outcome = RunResult.from_json(result)
    scenario = catalog.get(scenario_key)
    vut = scenario.vut
    for p in scenario.participants:
        if len(samples.get(p.id, {}).get("t", ())) < MIN_SAMPLES:
            raise MissingTelemetry(f"run {run_id}: no telemetry of {p.id}")
    vs = samples[vut.id]
    t = np.asarray(vs["t"], dtype=float)
    keep = np.r_[True, np.diff(t) > 0]
    t = t[keep]

    def on_vut_clock(pid: str, key: str) -> np.ndarray:
        s = samples[pid]
        values = np.asarray(s[key], dtype=float)
        if key != "yaw_rad":
            return np.asarray(np.interp(t, np.asarray(s["t"]), values))
        # Across ±π a plain interpolation would swing the heading through 0.
        yaw = np.interp(t, np.asarray(s["t"]), np.unwrap(values))
        wrapped = (yaw + np.pi) % (2 * np.pi) - np.pi
        return np.asarray(np.where(np.abs(yaw) <= np.pi, yaw, wrapped))

    def pose(pid: str) -> np.ndarray:
        return np.column_stack([on_vut_clock(pid, k) for k in ("x", "y", "yaw_rad")])

    targets = {
        spec.id: TargetTrack(
            speed_mps=on_vut_clock(spec.id, "speed_mps"), pose=pose(spec.id), size=spec.size
        )
        for spec in scenario.targets
    }
    vut_pose = pose(vut.id)
    entered = result.get("vut_entered_conflict")
    if entered is None:  # a measured PET says the VUT passed through the area
        entered = outcome.signed_pet_s is not None or _vut_entered_conflict(
            scenario, t, vut_pose[:, 0], vut_pose[:, 1]
        )
    both = _area_overlap(scenario, t - t[0], vut_pose, targets[scenario.targets[0].id].pose)
    record = RunRecord(
        run_id=run_id,
        t_s=t - t[0],
        vut_speed_mps=np.asarray(vs["speed_mps"], dtype=float)[keep],
        vut_pose=vut_pose,
        vut_size=vut.size,
        targets=targets,
        signed_pet_s=None if both is not None else outcome.signed_pet_s,
        vut_entered_conflict=bool(entered) or both is not None,
        delta_reached=outcome.rationality_check_fired,
        psi_target_s=psi_target_s,
        weight=weight,
        standoff=outcome.standoff is not None,
        overlap=both,
    )
    t0 = float(t[0])

    def track(speed: np.ndarray, poses: np.ndarray, size: VehicleSize) -> VehicleTrack:
        return VehicleTrack(
            speed_mps=speed.round(3).tolist(),
            pose=poses.round(3).tolist(),
            length_m=size.length_m,
            width_m=size.width_m,
        )

    entry = CampaignRun(
        run_id=run_id,
        psi_target_s=psi_target_s,
        psi_command_s=outcome.psi_command_s,
        weight=weight,
        signed_pet_s=record.signed_pet_s,
        vut_entered_conflict=record.vut_entered_conflict,
        delta_reached=record.delta_reached,
        standoff=record.standoff,
        overlap=None if both is None else OverlapRecord.of(both),
        t_s=record.t_s.round(3).tolist(),
        vut=track(record.vut_speed_mps, record.vut_pose, vut.size),
        targets={tid: track(tr.speed_mps, tr.pose, tr.size) for tid, tr in targets.items()},
        sample=None if sample is None else RunSample.model_validate(sample),
        result=dict(result),
        # Optional in the campaign file: a run without planner output has none.
        predicted_pet=PredictedPet(
            t_s=[round(tp - t0, 3) for tp, _ in predicted_pets],
            pet_s=[round(p, 3) for _, p in predicted_pets],
        )
        if predicted_pets
        else None,
    )
    return record, entry


class DrawAttempt(BaseModel):
    """One attempt at a draw as run: everything ``measure_run`` needs to measure it again, in
    plain JSON (floats round-trip exactly through ``json``), so that a run made by a queue
    worker and stored in Postgres is measured exactly as one made in this process."""

    model_config = ConfigDict(frozen=True)
    run_id: str
    draw: int
    """1-based index of the draw in the campaign."""
    attempt: int
    seed: int
    samples: dict[str, dict[str, list[float]]]
    result: dict[str, Any]
    """``RunResult.to_json`` with the runner's ``end_reason`` and ``vut_entered_conflict``."""
    predicted_pets: list[tuple[float, float]]
    outcome: RunEnd


class DrawResult(BaseModel):
    """A draw's attempts (``repeat_invalid`` + 1 at most) and what its valid one teaches the
    calibration: (ψ commanded, ψ realised), None when no attempt was valid or nothing was
    commanded."""

    model_config = ConfigDict(frozen=True)
    index: int
    """0-based index of the draw."""
    attempts: list[DrawAttempt]
    observation: tuple[float, float] | None


@dataclass(frozen=True)
class PreparedCampaign:
    """A campaign's draws and the data they came from: the same for the same spec, wherever
    it is prepared (the CLI, the API, every queue worker)."""

    spec: CampaignSpec
    scenario: Scenario
    observations: PetObservations
    samples: list[SampledScenario]
    calibrate: bool
    """Whether commands are calibrated (the spec asks and the method aims at a ψ*)."""

    def psi_target(self, index: int) -> float:
        return run_params(self.scenario, self.spec.method, self.samples[index])[
            TARGET_PET_PARAMETER
        ]


@functools.lru_cache(maxsize=8)
def prepare(spec: CampaignSpec) -> PreparedCampaign:
    """``spec``'s draws (``draw_samples``); ValueError naming what is wrong.  Cached: a queue
    worker prepares a campaign once, not once per run."""
    scenario = catalog.get(spec.scenario)
    if spec.method not in scenario.methods:
        raise ValueError(
            f"method {spec.method!r} is not available for {spec.scenario}: "
            f"{', '.join(scenario.methods)}"
        )
    observations, samples = draw_samples(
        scenario_key=spec.scenario,
        sampling=spec.sampling,
        runs=spec.runs,
        seed=spec.seed,
        pet_s=spec.pet_s,
        proposal_mean_s=spec.proposal_mean_s,
        proposal_std_s=spec.proposal_std_s,
        start_spread_m=spec.start_spread_m,
        data_path=spec.data_path,
    )
    calibrate = spec.calibrate and aims_at_psi(scenario, spec.method)
    return PreparedCampaign(spec, scenario, observations, samples, calibrate)


def round_of(index: int, round_size: int) -> int:
    """The round (0-based) of the draw of 0-based ``index``."""
    return index // round_size


def calibration_after(observations: Sequence[tuple[float, float] | None]) -> PetCalibration:
    """The calibration learnt from these draws' observations, in draw order (None: a draw
    with nothing to teach).  Round k is commanded ``calibration_after`` rounds 0..k-1."""
    calibration = PetCalibration()
    for observation in observations:
        if observation is not None:
            calibration = calibration.observe(*observation)
    return calibration


def command_for(
    prepared: PreparedCampaign, index: int, calibration: PetCalibration | None
) -> float | None:
    """The ψ commanded to the planner in draw ``index``: ψ* corrected by ``calibration``
    (None in a campaign that does not calibrate)."""
    if calibration is None or not prepared.calibrate:
        return None
    return calibration.command_s(prepared.psi_target(index))


def run_draw(prepared: PreparedCampaign, index: int, command_s: float | None) -> DrawResult:
    """Draw ``index`` run in lockstep with ψ command ``command_s``, again (a new seed, the same
    ψ* and start) while invalid, up to ``repeat_invalid`` times.  Pure in its inputs: the same
    arguments give the same result in any process."""
    spec = prepared.spec
    sample = prepared.samples[index]
    concrete = prepared.scenario.concrete(run_params(prepared.scenario, spec.method, sample))
    attempts = []
    for attempt in range(spec.repeat_invalid + 1):
        seed = spec.seed + index + 100_003 * attempt
        run = run_lockstep(
            concrete, method=spec.method, vut=spec.vut, seed=seed, psi_command_s=command_s
        )
        done = DrawAttempt(
            run_id=f"r{index + 1:03d}" + (f"-{attempt + 1}" if attempt else ""),
            draw=index + 1,
            attempt=attempt + 1,
            seed=seed,
            samples=run.samples,
            result={
                **run.result.to_json(),
                "end_reason": run.outcome.reason,
                "vut_entered_conflict": run.vut_entered_conflict,
            },
            predicted_pets=run.predicted_pets,
            outcome=RunEnd(state=run.outcome.state, reason=run.outcome.reason),
        )
        attempts.append(done)
        record, _ = _measure(done, sample, spec.scenario)
        if run_metrics(record).valid:
            realised = record.signed_pet_s
            if command_s is not None and realised is not None:
                return DrawResult(index=index, attempts=attempts, observation=(command_s, realised))
            break
    return DrawResult(index=index, attempts=attempts, observation=None)


def _measure(
    attempt: DrawAttempt, sample: SampledScenario, scenario_key: str
) -> tuple[RunRecord, CampaignRun]:
    record, entry = measure_run(
        attempt.run_id,
        scenario_key=scenario_key,
        samples=attempt.samples,
        result=attempt.result,
        psi_target_s=sample.psi_target_s,
        weight=sample.weight,
        sample=sample.to_dict(),
        predicted_pets=attempt.predicted_pets,
    )
    return record, entry.model_copy(
        update={"outcome": attempt.outcome, "draw": attempt.draw, "attempt": attempt.attempt}
    )


def campaign_id_of(spec: CampaignSpec) -> str:
    return f"{spec.scenario}-{spec.method}-{spec.sampling}-{spec.vut}-s{spec.seed}"


def campaign_file(
    prepared: PreparedCampaign, draws: Sequence[DrawResult], *, wall_time_s: float | None
) -> CampaignFile:
    """The campaign file of ``draws`` (in draw order; a cancelled campaign's may be fewer than
    its samples), every attempt measured from its stored samples."""
    spec = prepared.spec
    records, entries = [], []
    for draw in draws:
        sample = prepared.samples[draw.index]
        # The concrete parameters the draw ran with, for exports (exchange/: OpenSCENARIO).
        params = prepared.scenario.concrete(run_params(prepared.scenario, spec.method, sample))
        for attempt in draw.attempts:
            record, entry = _measure(attempt, sample, spec.scenario)
            entry = entry.model_copy(update={"params": params.params})
            records.append(record)
            entries.append(entry)
    return build_campaign_file(
        campaign_id=campaign_id_of(spec),
        method=spec.method,
        mode=spec.sampling,
        scenario=spec.scenario,
        vut=spec.vut,
        seed=spec.seed,
        clock="lockstep",
        exposure=exposure_record(
            prepared.observations,
            source=spec.data_path.name,
            proposal=TwoSidedNormalProposal(spec.proposal_mean_s, spec.proposal_std_s)
            if spec.sampling == "proposal"
            else None,
        ),
        calibration=None
        if not prepared.calibrate
        else {**PetCalibration().describe(), "round_size": spec.round_size},
        start_spread_m=spec.start_spread_m,
        wall_time_s=wall_time_s,
        runs=entries,
        metrics=campaign_metrics(records),
        summary={"repeated_runs": len(entries) - len(draws), "round_size": spec.round_size},
    )


def run_campaign(spec: CampaignSpec, *, progress: Progress | None = None) -> CampaignFile:
    """The campaign in this process, round after round as the queue runs it
    (backend/campaigns/lockstep.py): every draw of round k is commanded with the calibration
    learnt from rounds < k, so the file is the same whichever runs it."""
    prepared = prepare(spec)
    started = time.perf_counter()
    draws: list[DrawResult] = []
    n = len(prepared.samples)
    for first in range(0, n, spec.round_size):
        calibration = (
            calibration_after([d.observation for d in draws]) if prepared.calibrate else None
        )
        for index in range(first, min(first + spec.round_size, n)):
            draws.append(run_draw(prepared, index, command_for(prepared, index, calibration)))
            if progress is not None:
                progress(index + 1, n, draws[-1])
    return campaign_file(prepared, draws, wall_time_s=round(time.perf_counter() - started, 2))


def _range(scenario: Any, name: str) -> tuple[float, float]:
    p = next(p for p in scenario.parameters if p.name == name)
    return p.min, p.max
