"""One troublemaker run end to end over the real broker and database, through every process:
the worker runs the game in real time at 10 Hz against the simulated field's VUT."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import psycopg
import pytest

from db.session import libpq_url
from tests.stack import running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]

PSI_TARGET_S = 3.0


def _planner_frames(database_url: str, field_id: str, run_id: int) -> list[dict[str, Any]]:
    with psycopg.connect(libpq_url(database_url)) as conn:
        rows = conn.execute(
            "select payload from commands where field_id = %s and channel = 'planner'"
            " and run_id = %s order by t_sent",
            (field_id, run_id),
        ).fetchall()
    return [payload for (payload,) in rows]


def test_troublemaker_run_completes_with_strategy_frames_and_a_measured_pet(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    with running_stack(
        database_url=database_url, mqtt_url=mqtt_url, field_id=field_id, workdir=tmp_path
    ) as stack:
        run_id = stack.start_when_armed("troublemaker", {"target_pet_s": PSI_TARGET_S})
        done = stack.wait_run_end(run_id, timeout_s=90)
        assert done["state"] == "completed", (done["abort_reason"], stack.tail())
        result = done["result"]
        assert result["valid"], result
        assert result["min_pet_s"] is not None and result["signed_pet_s"] is not None
        assert result["target_pet_s"] == PSI_TARGET_S
        planner = result["planner"]
        assert planner["cycles"] > 50, planner
        assert planner["failed_solves"] == 0, planner
        names = {m["name"]: m for m in done["metrics"]}
        assert set(names) >= {"min_pet_s", "signed_pet_s", "pet_error_s"}
        assert names["signed_pet_s"]["expected"] == PSI_TARGET_S
        assert names["pet_error_s"]["value"] == pytest.approx(result["pet_error_s"])

    frames = _planner_frames(database_url, field_id, run_id)
    assert len(frames) > 50
    strategies = {f["strategy"] for f in frames}
    assert strategies <= {"rush", "yield"} and strategies, strategies
    assert all(f["predicted_pet_s"] is not None for f in frames)
    # A real-time cycle (game, motion planning, message building) fits the 100 ms period.
    cycle_ms = sorted(f["cycle_ms"] for f in frames if f["cycle_ms"] is not None)
    assert cycle_ms[len(cycle_ms) // 2] < 50.0, cycle_ms[-10:]


def test_a_calibrating_campaign_commands_its_second_run_from_its_first(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    """Two runs of a campaign through the queue, the field and the worker: the first is told ψ*,
    the second what the first taught (solver.calibration), and both are measured against ψ*."""
    from solver.calibration import PetCalibration

    psi = -3.0
    with running_stack(
        database_url=database_url, mqtt_url=mqtt_url, field_id=field_id, workdir=tmp_path
    ) as stack:
        campaign = stack.post(
            "/api/campaigns",
            {
                "scenario_key": "left-turn",
                "method": "troublemaker",
                "sampling": "fixed",
                "pet_s": psi,
                "runs": 2,
            },
        )
        assert campaign["spec"]["calibrate"] is True
        results, told = [], []
        for run in campaign["runs"]:
            stack.wait_armed(run["id"])
            started = stack.post(f"/api/runs/{run['id']}/start")
            told.append(started["psi_command_s"])  # decided at the start, for the live view
            done = stack.wait_run_end(run["id"], timeout_s=90)
            assert done["state"] == "completed", (done["abort_reason"], stack.tail())
            assert done["result"]["valid"], done["result"]
            results.append(done["result"])
    first, second = results
    assert first["psi_command_s"] == psi and second["target_pet_s"] == psi
    learnt = PetCalibration().observe(psi, first["signed_pet_s"]).command_s(psi)
    assert abs(learnt - psi) > 0.01, f"the first run ({first['signed_pet_s']}) taught nothing"
    assert second["psi_command_s"] == pytest.approx(learnt)
    # What the start recorded is what the worker aimed at.
    assert told == [pytest.approx(r["psi_command_s"]) for r in results]
    assert second["pet_error_s"] == pytest.approx(abs(second["signed_pet_s"] - psi), abs=1e-3)
