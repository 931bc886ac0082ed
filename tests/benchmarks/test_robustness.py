"""bench robustness's goals and table (benchmarks/robustness.py); the campaigns themselves are
engine.runner's, tested there."""

from __future__ import annotations

import pytest

from benchmarks.robustness import MODELS, Goals, Row, _meets, check_models, table
from sim.vut import PROFILES, load_driver
from sim.vuts import ZOO


def _row(**kw: object) -> Row:
    values = {
        "mean_min_pet_error_s": 0.2,
        "severe_conflict_rate": 0.95,
        "collisions_started_by_target": 0,
        "target_limit_runs": 0,
        "valid_runs": 28,
    }
    values.update(kw)  # type: ignore[arg-type]
    return Row(
        vut="x",
        draws=30,
        runs=31,
        collisions=0,
        collisions_started_by_vut=0,
        overlaps=0,
        invalid_by_reason={},
        wall_time_s=1.0,
        meets=_meets(values, Goals(), 30),
        **values,  # type: ignore[arg-type]
    )


def test_every_model_of_the_bench_loads() -> None:
    assert set(MODELS) == set(ZOO) | set(PROFILES) and len(ZOO) >= 6
    for name in MODELS:
        load_driver(name)


def test_a_row_meets_the_goals_or_says_which_it_misses() -> None:
    assert all(_row().meets.values())
    bad = _row(mean_min_pet_error_s=0.31, collisions_started_by_target=1, valid_runs=24)
    assert {k for k, ok in bad.meets.items() if not ok} == {
        "mean_min_pet_error_s",
        "collisions_started_by_target",
        "valid_runs",
    }
    line = table([bad]).splitlines()[-1]
    assert "**0.31**" in line and "**1** (0)" in line and "**24** / 30 (31)" in line
    assert "| 0.95 |" in line
    # No valid run: no error, no rate; both miss.
    none = _row(mean_min_pet_error_s=None, severe_conflict_rate=None)
    assert not none.meets["mean_min_pet_error_s"] and not none.meets["severe_conflict_rate"]


def test_valid_runs_scale_with_a_shorter_campaign() -> None:
    values = {
        "mean_min_pet_error_s": 0.2,
        "severe_conflict_rate": 0.95,
        "collisions_started_by_target": 0,
        "target_limit_runs": 0,
        "valid_runs": 7,
    }
    assert _meets(values, Goals(), 8)["valid_runs"]  # 25/30 of 8 is 6.7
    assert not _meets({**values, "valid_runs": 6}, Goals(), 8)["valid_runs"]


def test_no_model_is_refused() -> None:
    with pytest.raises(ValueError, match="no VUT model"):
        check_models(["", " "])
    assert check_models(["nominal", " idm-gap"]) == ["nominal", "idm-gap"]
