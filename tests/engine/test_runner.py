"""The campaign runner's measurement of one run (engine/runner.py ``measure_run``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from engine.campaign_file import CampaignRun, campaign_summary
from engine.runner import measure_run
from solver import catalog
from solver.metrics import INVALID_DELTA, INVALID_OVERLAP, campaign_metrics, run_metrics
from solver.result import RunResult


def _samples(run: dict[str, Any]) -> dict[str, dict[str, list[float]]]:
    """A campaign-file run's curves as the field's samples."""
    tracks = {"vut": run["vut"], **run["targets"]}
    return {
        pid: {
            "t": run["t_s"],
            "x": [p[0] for p in track["pose"]],
            "y": [p[1] for p in track["pose"]],
            "yaw_rad": [p[2] for p in track["pose"]],
            "speed_mps": track["speed_mps"],
        }
        for pid, track in tracks.items()
    }


def test_a_run_whose_rationality_check_fired_is_invalid_as_the_metrics_rule_says(
    campaign: dict[str, Any],
) -> None:
    """The result says ``rationality_check_fired`` (solver/closedloop.py); the metrics' rule is
    ``delta_reached``: it once read a key no result had, and never fired."""
    run = campaign["runs"][0]
    result = {"signed_pet_s": run["signed_pet_s"], "valid": True}
    fired = {**result, "rationality_check_fired": True, "rationality_check_t_s": 12.0}
    kwargs: dict[str, Any] = {
        "scenario_key": "left-turn",
        "samples": _samples(run),
        "psi_target_s": run["psi_target_s"],
        "weight": run["weight"],
        "sample": run["sample"],
    }
    record, entry = measure_run("r1", result=fired, **kwargs)
    assert record.delta_reached and entry.delta_reached is True
    reasons = run_metrics(record).validity.reasons
    assert INVALID_DELTA in {kind for kind, _ in reasons}, reasons
    calm, _ = measure_run("r2", result=result, **kwargs)
    assert INVALID_DELTA not in {kind for kind, _ in run_metrics(calm).validity.reasons}


def _drive(pid: str, t: np.ndarray, s: np.ndarray) -> dict[str, list[float]]:
    path = catalog.get("left-turn").path(pid)
    xy = path.point_at(s)
    return {
        "t": t.tolist(),
        "x": xy[:, 0].tolist(),
        "y": xy[:, 1].tolist(),
        "yaw_rad": np.asarray(path.yaw_at(s)).tolist(),
        "speed_mps": np.gradient(s, t).tolist(),
    }


@pytest.mark.parametrize("standing", ["vut", "t1"])
def test_an_overlap_is_a_collision_of_whoever_drove_in_not_a_pet(standing: str) -> None:
    """One vehicle stands at the conflict point, the other drives through it at 3 m/s: both
    are in the area at once and the footprints touch.  Whatever PET the loop's result claims
    (an old solver/pet.py said "VUT first by 4.5 s"), the run has none, is invalid, and the
    collision is the mover's."""
    sc = catalog.get("left-turn")
    t = 1_700_000_000.0 + np.arange(0.0, 20.0, 0.05)
    mover = "t1" if standing == "vut" else "vut"
    s_stand = np.full(t.size, sc.occupancy(standing).s_point_m)
    s_move = sc.occupancy(mover).s_point_m - 20.0 + 3.0 * (t - t[0])
    samples = {standing: _drive(standing, t, s_stand), mover: _drive(mover, t, s_move)}
    record, entry = measure_run(
        "r1",
        scenario_key="left-turn",
        samples=samples,
        result={"signed_pet_s": 4.53, "valid": True},
        psi_target_s=-1.5,
        weight=1.0,
        sample=None,
    )
    started_by = "target" if mover == "t1" else "vut"
    assert record.signed_pet_s is None and entry.signed_pet_s is None
    assert record.overlap is not None and record.overlap.started_by == started_by
    assert entry.overlap is not None and entry.overlap.started_by == started_by
    m = run_metrics(record)
    assert not m.valid and INVALID_OVERLAP in {kind for kind, _ in m.validity.reasons}
    assert m.collided and m.collision_started_by == started_by
    assert m.severe is None and m.pet_error is None
    # The campaign file keeps it: read back, the same.
    again = run_metrics(CampaignRun.model_validate(entry.model_dump()).record())
    assert again.overlap is not None and again.overlap.started_by == started_by
    assert again.overlap.t_start_s == pytest.approx(record.overlap.t_start_s, abs=1e-3)
    assert again.collision_started_by == started_by
    summary = campaign_summary(campaign_metrics([record]))
    assert summary["collisions"] == 1 and summary["overlaps"] == 1
    assert summary[f"collisions_started_by_{started_by}"] == 1


def test_a_typed_result_whose_rationality_check_fired_makes_the_run_invalid(
    campaign: dict[str, Any],
) -> None:
    """From ``RunResult`` as the loop writes it (a dataclass, so a renamed field fails here)."""
    run = campaign["runs"][0]
    result = RunResult(
        min_pet_s=abs(run["signed_pet_s"]),
        signed_pet_s=run["signed_pet_s"],
        first="vut" if run["signed_pet_s"] > 0 else "target",
        min_predicted_pet_s=None,
        valid=True,
        invalid_reason=None,
        standoff=None,
        standoff_resolved_at_s=None,
        trigger_t_s=None,
        samples={},
        rationality_check_fired=True,
        rationality_check_t_s=11.0,
    )
    record, _ = measure_run(
        "r1",
        scenario_key="left-turn",
        samples=_samples(run),
        result=result.to_json(),
        psi_target_s=run["psi_target_s"],
        weight=run["weight"],
        sample=run["sample"],
    )
    assert INVALID_DELTA in {kind for kind, _ in run_metrics(record).validity.reasons}
