"""The metric rows the worker stores for a finished run."""

from __future__ import annotations

from backend.worker.executor import run_metrics


def test_baseline_run_has_its_pets_and_no_expected_value() -> None:
    rows = run_metrics({"min_pet_s": 2.5, "signed_pet_s": -2.5, "min_predicted_pet_s": 2.4})
    assert [r["name"] for r in rows] == ["min_pet_s", "signed_pet_s", "min_predicted_pet_s"]
    assert all(r["expected"] is None for r in rows)
    assert rows[1]["value"] == -2.5


def test_troublemaker_run_is_measured_against_its_requested_pet() -> None:
    result = {
        "min_pet_s": 1.9,
        "signed_pet_s": 1.9,
        "min_predicted_pet_s": 1.8,
        "target_pet_s": 2.0,
        "pet_error_s": 0.1,
    }
    rows = {r["name"]: r for r in run_metrics(result)}
    assert rows["signed_pet_s"]["expected"] == 2.0
    assert rows["pet_error_s"] == {
        "name": "pet_error_s",
        "value": 0.1,
        "expected": 0.0,
        "units": "s",
    }
