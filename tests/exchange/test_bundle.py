"""exchange.bundle: runs, their shared maps and the index."""

from __future__ import annotations

import dataclasses
import json

import pytest

from exchange.bundle import INDEX, Bundle
from exchange.errors import ExportError
from solver.site import GeoPoint
from tests.exchange.runs import SITE, made_up_run


def test_runs_on_the_same_site_share_one_map_and_another_site_gets_its_own() -> None:
    elsewhere = dataclasses.replace(SITE, origin=GeoPoint(48.0, 11.0, 500.0))
    bundle = Bundle("c1")
    entries = [
        bundle.add(made_up_run(name="a")),
        bundle.add(made_up_run(name="b", site=SITE)),
        bundle.add(made_up_run(name="c", site=SITE)),
        bundle.add(made_up_run(name="d", site=elsewhere)),
    ]
    assert [e.road_file for e in entries] == [
        "left-turn.xodr",
        "left-turn_demo-proving-ground.xodr",
        "left-turn_demo-proving-ground.xodr",
        "left-turn_demo-proving-ground_2.xodr",
    ]
    files = bundle.files()
    assert b"lat_0=48.0" in files["left-turn_demo-proving-ground_2.xodr"]
    index = json.loads(files[INDEX])
    assert index["campaign"] == "c1" and [r["run"] for r in index["runs"]] == list("abcd")
    assert index["runs"][0]["weight"] == 0.8 and index["runs"][0]["state"] == "completed"


def test_a_run_that_cannot_be_exported_adds_nothing() -> None:
    bundle = Bundle()
    bad = dataclasses.replace(made_up_run(), params={"not a name": 1.0})
    with pytest.raises(ExportError):
        bundle.add(bad)
    assert set(bundle.files()) == {INDEX}
    bundle.add(made_up_run())
    with pytest.raises(ExportError, match="two runs are named r001"):
        bundle.add(made_up_run())
