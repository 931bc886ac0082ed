"""exchange.campaign and exchange.bundle: a lockstep campaign's runs as OpenSCENARIO files, read
back against what the field published."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from engine.lockstep import LockstepRun, run_lockstep
from engine.runner import CampaignSpec, measure_run, run_campaign
from exchange.bundle import INDEX
from exchange.campaign import campaign_bundle, run_name, write_campaign
from solver import catalog
from tests.exchange.runs import vertices

SCENARIO = catalog.get("left-turn")


@pytest.fixture(scope="module")
def lockstep() -> LockstepRun:
    """One real run: the simulated field and the cloud's loop on the simulated clock."""
    return run_lockstep(SCENARIO.concrete({"target_pet_s": -1.5}), method="troublemaker", seed=3)


@pytest.mark.slow
def test_a_campaign_file_run_reads_back_as_the_field_published_it(lockstep: LockstepRun) -> None:
    _, entry = measure_run(
        "r001",
        scenario_key=SCENARIO.key,
        samples=lockstep.samples,
        result=lockstep.result.to_json(),
        psi_target_s=-1.5,
        weight=None,
        sample=None,
    )
    entry = entry.model_copy(update={"params": SCENARIO.validate_params({"target_pet_s": -1.5})})
    campaign = {
        "campaign_id": "c",
        "scenario": SCENARIO.key,
        "method": "troublemaker",
        "runs": [entry.model_dump(mode="json")],
    }
    bundle = campaign_bundle(campaign)
    [exported] = bundle.index.runs
    back = vertices(bundle.files()[exported.scenario_file])
    assert set(back) == {"vut", "t1"}
    t_first = lockstep.samples["vut"]["t"][0]
    for pid, v in back.items():
        raw = lockstep.samples[pid]
        # The campaign file keeps times to the millisecond and poses to the millimetre.
        np.testing.assert_allclose(v[:, 0], np.asarray(raw["t"]) - t_first, atol=1e-3 + 1e-9)
        np.testing.assert_allclose(v[:, 1], raw["x"], atol=5e-4 + 1e-9)
        np.testing.assert_allclose(v[:, 2], raw["y"], atol=5e-4 + 1e-9)
        np.testing.assert_allclose(v[:, 3], raw["yaw_rad"], atol=5e-4 + 1e-9)
    assert exported.params["target_pet_s"] == -1.5
    assert exported.signed_pet_s == lockstep.result.signed_pet_s


@pytest.mark.slow
def test_a_lockstep_campaign_writes_one_file_per_run_and_an_index(tmp_path: Path) -> None:
    spec = CampaignSpec(method="baseline", sampling="fixed", pet_s=-1.5, runs=2, seed=4)
    campaign = run_campaign(spec)
    index_path = write_campaign(campaign.to_json(), tmp_path / "xosc")
    index = json.loads(index_path.read_text())
    assert [r["run"] for r in index["runs"]] == ["r001", "r002"] and index["skipped"] == []
    assert {p.name for p in (tmp_path / "xosc").iterdir()} == {
        INDEX,
        "left-turn.xodr",
        "r001.xosc",
        "r002.xosc",
    }
    for entry, run in zip(index["runs"], campaign.runs, strict=True):
        assert entry["params"] == run.params and entry["road_file"] == "left-turn.xodr"
        assert entry["state"] == run.outcome.state
        back = vertices((tmp_path / "xosc" / entry["scenario_file"]).read_bytes())
        np.testing.assert_array_equal(back["vut"][:, 0], run.t_s)
        np.testing.assert_array_equal(back["t1"][:, 1:3], np.asarray(run.targets["t1"].pose)[:, :2])


@pytest.mark.slow
def test_a_run_the_file_cannot_give_is_listed_with_why() -> None:
    spec = CampaignSpec(method="baseline", sampling="fixed", pet_s=-1.5, runs=1, seed=4)
    data = run_campaign(spec).to_json()
    data["runs"].append({**data["runs"][0], "run_id": "#7", "params": None})
    bundle = campaign_bundle(data)
    assert [r.run for r in bundle.index.runs] == ["r001"]
    [skipped] = bundle.index.skipped
    assert skipped.run == "run-7" and "no parameters" in skipped.reason
    with zipfile.ZipFile(io.BytesIO(bundle.zip())) as archive:
        assert sorted(archive.namelist()) == sorted([INDEX, "left-turn.xodr", "r001.xosc"])
        assert json.loads(archive.read(INDEX))["skipped"][0]["run"] == "run-7"


def test_run_names() -> None:
    assert run_name("r003-2") == "r003-2"
    assert run_name("#12") == "run-12"
    assert run_name("a/b c") == "a-b-c"
