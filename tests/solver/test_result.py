"""A run's result (solver/result.py): stored as JSON with the keys it always had, read back."""

from __future__ import annotations

import dataclasses

from solver.result import PlannerSummary, RunResult, ShieldSummary, Spread, StandoffSummary

TROUBLEMAKER = RunResult(
    min_pet_s=1.2,
    signed_pet_s=-1.2,
    first="target",
    min_predicted_pet_s=1.1,
    valid=False,
    invalid_reason="standoff at the conflict area (t1 yield)",
    standoff={"t1": StandoffSummary("yield", 3.0, 3.5, 6.0, None, 7.0)},
    standoff_resolved_at_s=6.0,
    trigger_t_s=None,
    samples={"vut": 300, "t1": 298},
    target_pet_s=-1.5,
    psi_command_s=-1.4,
    pet_error_s=0.3,
    planner=PlannerSummary(
        cycles=120,
        failed_solves=1,
        fallbacks=1,
        solve_ms=Spread(12.0, 30.0, 41.0),
        cycle_ms=Spread(),
        strategies={"rush": 100, "yield": 20},
        final_strategy="rush",
        last_failure="infeasible",
    ),
    interaction_start_s=2.0,
    rationality_check_fired=True,
    rationality_check_t_s=12.0,
)


def test_the_stored_result_reads_back_as_it_was() -> None:
    stored = {**TROUBLEMAKER.to_json(), "end_reason": "estop", "alarms": []}
    assert RunResult.from_json(stored) == TROUBLEMAKER
    baseline = dataclasses.replace(TROUBLEMAKER, planner=None, target_pet_s=None)
    assert RunResult.from_json(baseline.to_json()) == baseline


def test_the_keys_are_those_the_result_always_had() -> None:
    assert list(TROUBLEMAKER.to_json()) == [
        "min_pet_s",
        "signed_pet_s",
        "first",
        "min_predicted_pet_s",
        "valid",
        "invalid_reason",
        "standoff",
        "standoff_resolved_at_s",
        "trigger_t_s",
        "samples",
        "target_pet_s",
        "psi_command_s",
        "pet_error_s",
        "planner",
        "interaction_start_s",
        "rationality_check_fired",
        "rationality_check_t_s",
        "min_predicted_psi_s",
        "shield",
    ]


def test_the_shields_summary_round_trips_and_an_older_record_has_none() -> None:
    result = dataclasses.replace(TROUBLEMAKER, shield=ShieldSummary(stops=3, commits=1,
                                                                    first_at_s=4.2))  # fmt: skip
    assert RunResult.from_json(result.to_json()) == result
    assert RunResult.from_json({"signed_pet_s": 1.0}).shield == ShieldSummary()


def test_a_partial_record_reads_with_defaults() -> None:
    result = RunResult.from_json({"signed_pet_s": 1.0, "psi_command_s": -2.0})
    assert (result.signed_pet_s, result.psi_command_s) == (1.0, -2.0)
    assert not result.valid and not result.rationality_check_fired and result.planner is None
