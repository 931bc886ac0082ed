"""`troublemaker campaign --realtime` against a running command centre: the CLI schedules the
campaign through the API, starts each run once the field has armed it, and writes the campaign
file measured from persisted telemetry; a refused request queues nothing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from engine.report import runs_from_campaign
from tests.stack import running_stack
from troublemaker.cli import app

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]


def test_a_realtime_campaign_from_the_cli(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    # Arming waits for an instructor's go/no-go, as on a track: the CLI's instructor confirms
    # each one (--confirm-go) once every check is green.
    with running_stack(
        database_url=database_url,
        mqtt_url=mqtt_url,
        field_id=field_id,
        workdir=tmp_path,
        extra_env={"TM_ARM_NEEDS_GO": "1"},
    ) as stack:
        out, report = tmp_path / "c.json", tmp_path / "report"
        common = ["campaign", "--realtime", "--api", stack.url, "--json", str(out)]
        cli = CliRunner()

        refused = cli.invoke(app, [*common, "--sampling", "fixed", "--runs", "1"])
        assert refused.exit_code == 1
        assert "pet_s: sampling 'fixed' needs" in refused.output
        assert stack.get("/api/campaigns") == [] and not out.exists()
        lockstep_only = cli.invoke(app, [*common, "--vut", "cautious", "--pet", "-2"])
        assert lockstep_only.exit_code == 2 and "for lockstep" in lockstep_only.output

        args = ["--method", "troublemaker", "--sampling", "fixed", "--pet", "-2.5", "--runs", "1"]
        done = cli.invoke(
            app, [*common, *args, "--seed", "3", "--report", str(report), "--confirm-go"]
        )
        assert done.exit_code == 0, (done.output, stack.tail())
        assert "go/no-go all green, confirmed" in done.output
        (campaign,) = stack.get("/api/campaigns")
        (run,) = stack.get(f"/api/campaigns/{campaign['id']}")["runs"]
        assert run["state"] == "completed"

    written = json.loads(out.read_text())
    assert written["clock"] == "real time" and written["campaign_id"] == f"#{campaign['id']}"
    assert written["summary"]["valid_runs"] == 1, written["summary"]
    (entry,) = written["runs"]
    assert entry["psi_target_s"] == -2.5
    assert entry["metrics"]["validity"]["valid"]
    assert entry["metrics"]["signed_pet_s"] == pytest.approx(run["signed_pet_s"], abs=1e-6)
    assert len(entry["targets"]["t1"]["speed_mps"]) == len(entry["t_s"]) > 100
    assert len(runs_from_campaign(written)) == 1  # a valid campaign file, as the report reads it
    assert list(report.glob("*.html"))
