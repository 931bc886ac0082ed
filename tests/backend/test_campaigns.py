"""Campaigns in lockstep: sampling, the closed loop, the metrics and the report, end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from engine.report import write_campaign_report
from engine.runner import CampaignSpec, run_campaign

SUMMARY_KEYS = {
    "valid_runs",
    "mean_min_pet_error_s",
    "vut_max_jerk_mps3",
    "velocity_hausdorff",
    "severe_conflict_rate",
    "collisions",
}


def test_proposal_campaign_has_weights_metrics_and_a_report(tmp_path: Path) -> None:
    campaign = run_campaign(
        CampaignSpec(method="baseline", sampling="proposal", runs=3, seed=3)
    ).to_json()
    assert set(campaign["summary"]) >= SUMMARY_KEYS
    assert campaign["summary"]["valid_runs"] == 3
    for run in campaign["runs"]:
        assert run["weight"] is not None and run["weight"] > 0
        assert run["signed_pet_s"] is not None
        assert run["metrics"]["pet_error"]["abs_error_s"] >= 0
        assert len(run["t_s"]) == len(run["targets"]["t1"]["speed_mps"])
    assert "p_severe_under_p" in campaign["summary"]
    json.dumps(campaign)  # the campaign file is plain JSON
    report = write_campaign_report(campaign, tmp_path)
    assert report.exists() and "<img" in report.read_text()


def test_fixed_campaign_requests_the_same_pet_every_run() -> None:
    campaign = run_campaign(
        CampaignSpec(method="baseline", sampling="fixed", pet_s=-2.0, runs=2)
    ).to_json()
    assert {r["psi_target_s"] for r in campaign["runs"]} == {-2.0}
    assert all(r["weight"] is None for r in campaign["runs"])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sampling": "fixed"}, "--pet is required"),
        ({"sampling": "proposal", "pet_s": 1.0}, "--pet is required"),
        ({"sampling": "proposal", "runs": 0}, "at least one run"),
        ({"sampling": "proposal", "repeat_invalid": -1}, "repeat_invalid"),
    ],
)
def test_impossible_campaigns_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CampaignSpec(method="baseline", **{"runs": 2, **kwargs})


PARKED_VUT = """
from sim.vut import DriverCommand


class Parked:
    \"\"\"Never sets off: every run it is in is invalid (it never reaches the area).\"\"\"

    default_cruise_speed_mps = 0.0

    def reset(self) -> None:
        pass

    def step(self, obs):
        return DriverCommand(-1.0, decision="parked")
"""


@pytest.mark.slow
def test_invalid_runs_are_repeated_with_the_same_draw_and_all_kept(tmp_path: Path) -> None:
    model = tmp_path / "parked.py"
    model.write_text(PARKED_VUT)
    campaign = run_campaign(
        CampaignSpec(
            method="baseline",
            sampling="proposal",
            runs=1,
            seed=4,
            vut=f"{model}:Parked",
            repeat_invalid=2,
        )
    ).to_json()
    runs, summary = campaign["runs"], campaign["summary"]
    assert [r["attempt"] for r in runs] == [1, 2, 3] and {r["draw"] for r in runs} == {1}
    assert len({r["psi_target_s"] for r in runs}) == 1  # the same draw every time
    assert [r["run_id"] for r in runs] == ["r001", "r001-2", "r001-3"]
    assert all(not r["metrics"]["validity"]["valid"] for r in runs)
    assert summary["runs"] == 3 and summary["valid_runs"] == 0
    assert summary["repeated_runs"] == 2
    assert summary["invalid_by_reason"], summary


@pytest.mark.slow
def test_calibration_learns_what_the_vut_repeats(tmp_path: Path) -> None:
    """Against the assertive VUT a rush at ψ* = -2.5 s ends about 0.4 s late, every time: the
    calibrated campaign commands the planner less and lands closer from its second run on; the
    uncalibrated one sends ψ* as it is and keeps missing."""

    def campaign(calibrate: bool) -> dict:
        spec = CampaignSpec(
            method="troublemaker",
            sampling="fixed",
            pet_s=-2.5,
            runs=4,
            vut="assertive",
            calibrate=calibrate,
        )
        return run_campaign(spec).to_json()

    plain, calibrated = campaign(False), campaign(True)
    assert plain["calibration"] is None
    assert all(r["psi_command_s"] == -2.5 for r in plain["runs"])  # told ψ* itself
    assert calibrated["calibration"]["kind"] == "kernel-run-to-run"
    commands = [r["psi_command_s"] for r in calibrated["runs"]]
    assert commands[0] == -2.5  # nothing learnt yet
    assert all(c > -2.5 for c in commands[1:]), commands
    assert all(r["psi_target_s"] == -2.5 for r in calibrated["runs"])  # errors are against ψ*

    def late_errors(c: dict) -> list[float]:
        return [r["metrics"]["pet_error"]["abs_error_s"] for r in c["runs"][2:]]

    assert max(late_errors(calibrated)) < min(late_errors(plain)), (
        late_errors(calibrated),
        late_errors(plain),
    )
    html = write_campaign_report(calibrated, tmp_path).read_text()
    assert "kernel-run-to-run" in html and "<th>ψ commanded (s)</th>" in html
    assert f"<td>{commands[1]:.2f}</td>" in html


@pytest.mark.slow
def test_the_game_creates_the_conflict_from_a_spread_start() -> None:
    """Starts moved 13-15 m (over 4 s at the target's 3 m/s) from where the nominal motion gives
    ψ*: the game still lands ψ* = -2 s from farther out (a rush, above 4.5 m/s) and from closer
    in (a wait), and ψ* = +2 s from closer in.  The bound is the issue's accuracy goal (0.3 s),
    per run, uncalibrated.  (ψ* = +2 s from farther out is missed; docs/exposure.md.)"""

    def runs(psi: float) -> list[dict]:
        spec = CampaignSpec(
            method="troublemaker",
            sampling="fixed",
            pet_s=psi,
            runs=3,
            seed=13,  # offsets +13.2, -13.9, +14.7 m
            start_spread_m=15.0,
            calibrate=False,
        )
        campaign = run_campaign(spec).to_json()
        assert campaign["start_spread_m"] == 15.0
        return campaign["runs"]

    landed = runs(-2.0) + [r for r in runs(2.0) if r["sample"]["start_offset_m"] < 0]
    assert len(landed) == 4
    for run in landed:
        draw = run["sample"]
        assert abs(draw["start_offset_m"]) > 13.0, draw
        assert run["metrics"]["validity"]["valid"], run["metrics"]["validity"]
        assert run["metrics"]["pet_error"]["abs_error_s"] < 0.3, (draw, run["signed_pet_s"])
    rush = landed[0]
    assert rush["sample"]["start_offset_m"] > 0 and max(rush["targets"]["t1"]["speed_mps"]) > 4.5
    with pytest.raises(ValueError, match="start spread"):
        CampaignSpec(method="troublemaker", sampling="proposal", runs=1, start_spread_m=40.0)
