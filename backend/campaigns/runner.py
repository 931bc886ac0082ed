"""Campaigns in lockstep: draw concrete scenarios (fixed ψ*, naturalistic p, or a proposal q),
run each on the simulated field, and measure them (solver.metrics) into the campaign file of
docs/metrics.md plus the ``summary`` the CLI and Table II read."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from backend.campaigns.lockstep import LockstepRun, run_lockstep
from solver import catalog
from solver.exposure.estimate import severe_probability
from solver.exposure.io import load_pet_csv
from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import NormalProposal
from solver.exposure.sampling import SampledScenario, draw_concrete
from solver.metrics import CampaignMetrics, RunRecord, TargetTrack, campaign_metrics

Sampling = Literal["fixed", "naturalistic", "proposal"]
DATA = Path(__file__).resolve().parents[2] / "data" / "naturalistic" / "left_turn_pet.csv"
TARGET_PET_PARAMETER = "target_pet_s"
Progress = Callable[[int, int, dict[str, Any]], None]


@dataclass(frozen=True)
class CampaignSpec:
    method: str
    sampling: Sampling
    runs: int
    scenario: str = "left-turn"
    pet_s: float | None = None
    vut: str = "nominal"
    seed: int = 0
    proposal_mean_s: float = 0.0
    proposal_std_s: float = 1.4
    data_path: Path = DATA

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError("a campaign needs at least one run")
        if (self.sampling == "fixed") != (self.pet_s is not None):
            raise ValueError("--pet is required with --sampling fixed, and only there")


def _record(
    run_id: str, sample: SampledScenario, run: LockstepRun, scenario_key: str
) -> tuple[RunRecord, dict[str, Any]]:
    scenario = catalog.get(scenario_key)
    vut = scenario.vut
    vs = run.samples[vut.id]
    t = np.asarray(vs["t"], dtype=float)
    keep = np.r_[True, np.diff(t) > 0]
    t = t[keep]

    def on_vut_clock(pid: str, key: str) -> np.ndarray:
        s = run.samples[pid]
        return np.interp(t, np.asarray(s["t"]), np.asarray(s[key]))

    def pose(pid: str) -> np.ndarray:
        return np.column_stack([on_vut_clock(pid, k) for k in ("x", "y", "yaw_rad")])

    targets = {
        spec.id: TargetTrack(
            speed_mps=on_vut_clock(spec.id, "speed_mps"), pose=pose(spec.id), size=spec.size
        )
        for spec in scenario.targets
    }
    result = run.result
    record = RunRecord(
        run_id=run_id,
        t_s=t - t[0],
        vut_speed_mps=np.asarray(vs["speed_mps"], dtype=float)[keep],
        vut_pose=pose(vut.id),
        vut_size=vut.size,
        targets=targets,
        signed_pet_s=result.get("signed_pet_s"),  # type: ignore[arg-type]
        vut_entered_conflict=bool(result["vut_entered_conflict"]),
        delta_reached=bool(result.get("delta_reached", False)),
        psi_target_s=sample.psi_target_s,
        weight=sample.weight,
    )
    t0 = float(t[0])
    entry = {
        "run_id": run_id,
        "psi_target_s": sample.psi_target_s,
        "weight": sample.weight,
        "signed_pet_s": record.signed_pet_s,
        "vut_entered_conflict": record.vut_entered_conflict,
        "delta_reached": record.delta_reached,
        "t_s": record.t_s.round(3).tolist(),
        "vut": {
            "speed_mps": record.vut_speed_mps.round(3).tolist(),
            "pose": record.vut_pose.round(3).tolist(),
            "length_m": vut.size.length_m,
            "width_m": vut.size.width_m,
        },
        "targets": {
            tid: {
                "speed_mps": tr.speed_mps.round(3).tolist(),
                "pose": tr.pose.round(3).tolist(),
                "length_m": tr.size.length_m,
                "width_m": tr.size.width_m,
            }
            for tid, tr in targets.items()
        },
        "predicted_pet": {
            "t_s": [round(tp - t0, 3) for tp, _ in result.get("predicted_pets", [])],
            "pet_s": [round(p, 3) for _, p in result.get("predicted_pets", [])],
        },
        "sample": sample.to_dict(),
        "outcome": {"state": run.outcome.state, "reason": run.outcome.reason},
        "result": {k: v for k, v in result.items() if k != "predicted_pets"},
    }
    return record, entry


def _summary(metrics: CampaignMetrics, entries: list[dict[str, Any]]) -> dict[str, Any]:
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
    }
    weights = [e["weight"] for e, r in zip(entries, metrics.runs, strict=True) if r.valid]
    if valid and all(w is not None for w in weights):
        psi = np.array([r.signed_pet_s for r in valid], dtype=float)
        summary["p_severe_under_p"] = severe_probability(psi, np.array(weights)).to_dict()
    return summary


def run_campaign(spec: CampaignSpec, *, progress: Progress | None = None) -> dict[str, Any]:
    scenario = catalog.get(spec.scenario)
    if spec.method not in scenario.methods:
        raise ValueError(
            f"method {spec.method!r} is not available for {spec.scenario}: "
            f"{', '.join(scenario.methods)}"
        )
    observations = load_pet_csv(spec.data_path)
    density = NaturalisticDensity.fit(observations.signed_pet_s)
    proposal = NormalProposal(spec.proposal_mean_s, spec.proposal_std_s)
    samples = draw_concrete(
        density=density,
        proposal=proposal,
        mode=spec.sampling,
        n=spec.runs,
        seed=spec.seed,
        psi_fixed=spec.pet_s,
        scenario=scenario,
    )
    takes_psi = TARGET_PET_PARAMETER in {p.name for p in scenario.parameters}
    records, entries = [], []
    started = time.perf_counter()
    for i, sample in enumerate(samples):
        params = dict(sample.params)
        if takes_psi and spec.method != "baseline":
            params[TARGET_PET_PARAMETER] = float(
                np.clip(sample.psi_target_s, *_range(scenario, TARGET_PET_PARAMETER))
            )
        concrete = scenario.concrete(params)
        run = run_lockstep(concrete, method=spec.method, vut=spec.vut, seed=spec.seed + i)
        record, entry = _record(f"r{i + 1:03d}", sample, run, spec.scenario)
        records.append(record)
        entries.append(entry)
        if progress is not None:
            progress(i + 1, len(samples), entry)
    metrics = campaign_metrics(records)
    for entry, run_metrics in zip(entries, metrics.runs, strict=True):
        entry["metrics"] = _jsonable(dataclasses.asdict(run_metrics))
    return {
        "campaign_id": f"{spec.scenario}-{spec.method}-{spec.sampling}-{spec.vut}-s{spec.seed}",
        "method": spec.method,
        "mode": spec.sampling,
        "scenario": spec.scenario,
        "vut": spec.vut,
        "seed": spec.seed,
        "clock": "lockstep",
        "synthetic_runs": False,
        "risk": {"m_s": 6.0, "n_s": 6.0},
        "exposure": {
            "naturalistic": {
                "source": str(spec.data_path.name),
                "provenance": observations.provenance,
                "signed_pet_s": observations.signed_pet_s.round(3).tolist(),
            },
            "proposal": {
                "kind": "normal",
                "mean_s": spec.proposal_mean_s,
                "std_s": spec.proposal_std_s,
            },
        },
        "wall_time_s": round(time.perf_counter() - started, 2),
        "runs": entries,
        "summary": _summary(metrics, entries),
    }


def _range(scenario: Any, name: str) -> tuple[float, float]:
    p = next(p for p in scenario.parameters if p.name == name)
    return p.min, p.max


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
