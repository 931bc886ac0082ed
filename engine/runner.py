"""Campaigns in lockstep: draw concrete scenarios (fixed ψ*, naturalistic p, or a proposal q),
run each on the simulated field, and measure them (solver.metrics) into the campaign file of
docs/metrics.md plus the ``summary`` the CLI and Table II read."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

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
from engine.lockstep import LockstepRun, run_lockstep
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
Progress = Callable[[int, int, CampaignRun], None]
Samples = Mapping[str, Mapping[str, Sequence[float]]]
"""Per participant: ``t`` (unix or simulated s), ``x``, ``y`` (m), ``yaw_rad``, ``speed_mps``, as
the field published them (lockstep capture or persisted telemetry)."""
MIN_SAMPLES = 2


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

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError("a campaign needs at least one run")
        if not 0 <= self.repeat_invalid <= 10:
            raise ValueError(f"repeat_invalid must be 0..10, got {self.repeat_invalid}")
        if (self.sampling == "fixed") != (self.pet_s is not None):
            raise ValueError("--pet is required with --sampling fixed, and only there")
        check_start_spread(self.start_spread_m)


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


def _record(
    run_id: str, sample: SampledScenario, run: LockstepRun, scenario_key: str
) -> tuple[RunRecord, CampaignRun]:
    record, entry = measure_run(
        run_id,
        scenario_key=scenario_key,
        samples=run.samples,
        result={
            **run.result.to_json(),
            "end_reason": run.outcome.reason,
            "vut_entered_conflict": run.vut_entered_conflict,
        },
        psi_target_s=sample.psi_target_s,
        weight=sample.weight,
        sample=sample.to_dict(),
        predicted_pets=run.predicted_pets,
    )
    return record, entry.model_copy(
        update={"outcome": RunEnd(state=run.outcome.state, reason=run.outcome.reason)}
    )


def run_campaign(spec: CampaignSpec, *, progress: Progress | None = None) -> CampaignFile:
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
    records, entries = [], []
    started = time.perf_counter()
    calibrate = spec.calibrate and aims_at_psi(scenario, spec.method)
    calibration = PetCalibration() if calibrate else None
    for i, sample in enumerate(samples):
        params = run_params(scenario, spec.method, sample)
        concrete = scenario.concrete(params)
        command = (
            None if calibration is None else calibration.command_s(params[TARGET_PET_PARAMETER])
        )
        for attempt in range(spec.repeat_invalid + 1):
            seed = spec.seed + i + 100_003 * attempt
            run = run_lockstep(
                concrete, method=spec.method, vut=spec.vut, seed=seed, psi_command_s=command
            )
            run_id = f"r{i + 1:03d}" + (f"-{attempt + 1}" if attempt else "")
            record, entry = _record(run_id, sample, run, spec.scenario)
            entry = entry.model_copy(update={"draw": i + 1, "attempt": attempt + 1})
            records.append(record)
            entries.append(entry)
            if run_metrics(record).valid:
                realised = record.signed_pet_s
                if calibration is not None and command is not None and realised is not None:
                    calibration = calibration.observe(command, realised)
                break
        if progress is not None:
            progress(i + 1, len(samples), entry)
    return build_campaign_file(
        campaign_id=f"{spec.scenario}-{spec.method}-{spec.sampling}-{spec.vut}-s{spec.seed}",
        method=spec.method,
        mode=spec.sampling,
        scenario=spec.scenario,
        vut=spec.vut,
        seed=spec.seed,
        clock="lockstep",
        exposure=exposure_record(
            observations,
            source=spec.data_path.name,
            proposal=TwoSidedNormalProposal(spec.proposal_mean_s, spec.proposal_std_s)
            if spec.sampling == "proposal"
            else None,
        ),
        calibration=None if calibration is None else calibration.describe(),
        start_spread_m=spec.start_spread_m,
        wall_time_s=round(time.perf_counter() - started, 2),
        runs=entries,
        metrics=campaign_metrics(records),
        summary={"repeated_runs": len(entries) - len(samples)},
    )


def _range(scenario: Any, name: str) -> tuple[float, float]:
    p = next(p for p in scenario.parameters if p.name == name)
    return p.min, p.max
