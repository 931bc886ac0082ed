"""`troublemaker campaign --xosc DIR`: one OpenSCENARIO file per run, the map, an index, each
passing the ASAM quality checker."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.exchange.qc import check, problems
from troublemaker.cli import app


@pytest.mark.slow
def test_campaign_writes_openscenario_per_run(tmp_path: Path) -> None:
    out = tmp_path / "xosc"
    args = ["campaign", "--json", str(tmp_path / "c.json"), "--method", "troublemaker"]
    args += ["--sampling", "fixed", "--pet", "-1.5", "--runs", "1", "--xosc", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert f"openscenario: {out / 'index.json'}" in result.output
    index = json.loads((out / "index.json").read_text())
    campaign = json.loads((tmp_path / "c.json").read_text())
    assert index["campaign"] == campaign["campaign_id"]
    [run] = index["runs"]
    assert run["params"]["target_pet_s"] == -1.5 and run["method"] == "troublemaker"
    assert problems(check("xosc", out / run["scenario_file"], tmp_path)) == []
    assert problems(check("xodr", out / run["road_file"], tmp_path)) == []
