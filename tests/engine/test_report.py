"""The campaign report: a self-contained HTML file that shows what the metrics say."""

from __future__ import annotations

import copy
import dataclasses
import json
import re
from pathlib import Path
from typing import Any

import pytest

from engine.report import (
    RUN_COLUMNS,
    CampaignFileError,
    fixed,
    main,
    render_campaign_report,
    runs_from_campaign,
    write_campaign_report,
)
from solver.calibration import PetCalibration
from solver.metrics import campaign_metrics


def test_report_is_self_contained_and_complete(campaign: dict[str, Any], tmp_path: Path) -> None:
    path = write_campaign_report(campaign, tmp_path / "out")
    assert path == tmp_path / "out" / "synthetic-demo.html"
    text = path.read_text(encoding="utf-8")
    assert len(re.findall(r"src='data:image/png;base64,", text)) == 4  # ψ, risk, PET, speed
    assert "http://" not in text and "https://" not in text  # nothing to fetch
    assert "Synthetic runs." in text
    assert "simulated (traffic microsimulation), <b>not observed</b>" in text
    assert "the VUT never reached the conflict area" in text  # the invalid run, with its reason
    assert "vut-never-reached-conflict: 1" in text
    for heading in ("Summary", "Runs", "Risk distribution", "PET over time", "Speed curves"):
        assert heading in text


def test_report_numbers_are_the_metrics(campaign: dict[str, Any]) -> None:
    metrics = campaign_metrics(runs_from_campaign(campaign))
    text = render_campaign_report(campaign)
    assert f"{metrics.n_valid} / {metrics.n_runs}" in text
    assert metrics.pet_error_s is not None
    assert f"{metrics.pet_error_s.mean:.2f} ± {metrics.pet_error_s.std_error:.2f} s" in text
    assert metrics.severe is not None
    assert f"{metrics.severe.rate:.2f} ({metrics.severe.k}/{metrics.severe.n};" in text


def test_report_shows_the_start_spread_and_each_offset(campaign: dict[str, Any]) -> None:
    spread = copy.deepcopy(campaign)
    spread["start_spread_m"] = 12.0
    spread["runs"][0]["sample"]["start_offset_m"] = -7.26
    text = render_campaign_report(spread)
    assert "Target starts spread by ± 12 m" in text
    assert "<th>start Δ (m)</th>" in text and "<td>-7.3</td>" in text
    assert "Target starts spread by ± 0 m" in render_campaign_report(campaign)


def test_cli(campaign: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "c.json"
    src.write_text(json.dumps(campaign))
    assert main([str(src), str(tmp_path / "html")]) == 0
    assert capsys.readouterr().out.strip().endswith("synthetic-demo.html")
    assert main([str(tmp_path / "missing.json"), str(tmp_path)]) == 1
    assert main([]) == 2


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda c: c.pop("runs"), "missing field 'runs'"),
        (lambda c: c.update(runs=[]), "non-empty list"),
        (lambda c: c["runs"][0].pop("t_s"), r"runs\[0\]: missing field 't_s'"),
        (lambda c: c["runs"][1]["vut"].update(speed_mps=[1.0, 2.0]), r"runs\[1\].vut.speed_mps"),
        (lambda c: c["runs"][0].update(psi_target_s="fast"), r"runs\[0\].psi_target_s"),
        (lambda c: c["runs"][0]["targets"]["t1"]["pose"][3].__setitem__(0, None), "pose"),
        (lambda c: c["runs"][2]["sample"].update(start_offset_m="far"), r"runs\[2\].sample.start"),
        (lambda c: c["runs"][2].update(sample=[1.0]), r"runs\[2\].sample: expected an object"),
        (lambda c: c.update(start_spread_m="wide"), "start_spread_m: expected a finite number"),
    ],
)
def test_bad_campaign_files(campaign: dict[str, Any], mutate: Any, message: str) -> None:
    bad = copy.deepcopy(campaign)
    mutate(bad)
    with pytest.raises(CampaignFileError, match=message):
        render_campaign_report(bad)


def test_minimal_campaign_without_exposure(campaign: dict[str, Any]) -> None:
    """A baseline campaign: no naturalistic data, no proposal, no weights, no PET curves."""
    bare = {
        "campaign_id": "baseline",
        "runs": [
            {k: v for k, v in run.items() if k not in ("weight", "predicted_pet", "sample")}
            for run in campaign["runs"][:3]
        ],
    }
    text = render_campaign_report(bare)
    assert len(re.findall(r"src='data:image/png;base64,", text)) == 3  # no PET-over-time chart
    assert "Naturalistic PET data" not in text and "Synthetic runs." not in text
    assert "P(severe) under p (importance sampling, plain)</td><td>—" in text


VECTORS = json.loads(
    (Path(__file__).parents[1] / "vectors" / "format_fixed.json").read_text(encoding="utf-8")
)


@pytest.mark.parametrize(("value", "digits", "text"), VECTORS["cases"])
def test_the_report_rounds_as_the_campaign_page(value: float, digits: int, text: str) -> None:
    assert fixed(value, digits) == text


def test_the_report_shows_the_metrics_it_is_given(campaign: dict[str, Any]) -> None:
    """The API passes the metrics its page shows (full precision), not the file's rounded ones."""
    metrics = campaign_metrics(runs_from_campaign(campaign))
    assert metrics.max_jerk_max_mps3 is not None
    moved = dataclasses.replace(metrics, max_jerk_max_mps3=metrics.max_jerk_max_mps3 + 0.125)
    text = render_campaign_report(campaign, metrics=moved)
    assert f"{fixed(moved.max_jerk_max_mps3, 2)} m/s³" in text  # type: ignore[arg-type]


def test_calibration_is_a_table_and_collisions_say_no(campaign: dict[str, Any]) -> None:
    calibrated = copy.deepcopy(campaign)
    calibrated["calibration"] = PetCalibration().describe()
    text = render_campaign_report(calibrated)
    assert '{"kind"' not in text and "&#34;kind&#34;" not in text  # no raw JSON
    assert "<td>kernel width over commands</td><td>0.5 s</td>" in text
    assert "<td>method</td><td>kernel-run-to-run</td>" in text
    rows = re.findall(r"<tr>(.*?)</tr>", text.split("<h2>Runs</h2>")[1].split("</table>")[0])
    collision = RUN_COLUMNS.index("collision")
    cells = [c for row in rows if (c := re.findall(r"<td>(.*?)</td>", row))]
    assert cells and all(c[collision] == "no" or c[collision].startswith("yes: ") for c in cells)
    assert "Calibration of the commanded ψ: none" in render_campaign_report(campaign)


def test_a_fixed_campaign_does_not_warn_of_naturalistic_data(campaign: dict[str, Any]) -> None:
    fixed_campaign = copy.deepcopy(campaign)
    fixed_campaign["mode"] = "fixed"
    text = render_campaign_report(fixed_campaign)
    assert "Naturalistic PET data" not in text and "naturalistic data" not in text
    assert "Naturalistic PET data" in render_campaign_report(campaign)


def test_verdicts_go_into_the_report(campaign: dict[str, Any]) -> None:
    judged = copy.deepcopy(campaign)
    judged["runs"][0]["verdict"] = {"verdict": "fail", "comment": "target late <again>", "by": "o1"}
    judged["runs"][1]["verdict"] = {"verdict": "pass", "by": "o1", "at": 1.7e9}
    text = render_campaign_report(judged)
    n = len(judged["runs"])
    assert f"1 pass, 1 fail, {n - 2} not judged" in text
    assert "fail: target late &lt;again&gt; (o1)" in text  # escaped
    assert "<td>pass (o1)</td>" in text
