"""The campaign runner's measurement of one run (engine/runner.py ``measure_run``)."""

from __future__ import annotations

from typing import Any

from engine.runner import measure_run
from solver.metrics import INVALID_DELTA, run_metrics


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
