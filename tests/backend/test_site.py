"""The field's site (TM_SITE) in the API: the scenario map carries where north is and the
geofences; without a site the map is the simulated field's own; a broken site file is refused
with the reason."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.field.site import field_site
from config.settings import Settings
from solver.site import SiteError
from tests.backend.conftest import login

pytestmark = [pytest.mark.database, pytest.mark.broker]

SITE = {
    "name": "millbrook",
    "origin": {"lat_deg": 52.0389, "lon_deg": -0.5362, "alt_m": 130.0},
    "x_axis_bearing_deg": 30.0,
    "participant_areas": {
        "t1": {"frame": "map", "points": [[-5, -80], [5, -80], [5, 80], [-5, 80]]}
    },
}


def test_the_map_carries_the_site(settings: Settings, tmp_path: Path) -> None:
    path = tmp_path / "site.json"
    path.write_text(json.dumps(SITE))
    with TestClient(create_app(settings.model_copy(update={"site": path}))) as client:
        headers = login(client)
        site = client.get("/api/scenarios/left-turn/map", headers=headers).json()["site"]
    assert site["name"] == "millbrook" and site["utm_epsg"] == 32630
    assert site["x_axis_bearing_deg"] == 30.0
    assert math.isclose(site["north_yaw_rad"], math.radians(30.0))  # north is 30° left of +x
    assert site["participant_areas"]["t1"] == [[-5, -80], [5, -80], [5, 80], [-5, 80]]
    assert site["drivable_area"] is None


def test_without_a_site_the_map_has_none(client: TestClient) -> None:
    headers = login(client)
    assert client.get("/api/scenarios/left-turn/map", headers=headers).json()["site"] is None


def test_a_broken_site_file_says_why(settings: Settings, tmp_path: Path) -> None:
    path = tmp_path / "site.json"
    path.write_text('{"origin": {"lat_deg": 52.0}, "x_axis_bearing_deg": 0}')
    with pytest.raises(SiteError, match=r"origin\.lon_deg is required"):
        field_site(settings.model_copy(update={"site": path}))
    path.write_text("{not json")
    with pytest.raises(SiteError, match="not JSON"):
        field_site(settings.model_copy(update={"site": path}))
    with pytest.raises(SiteError, match="No such file"):
        field_site(settings.model_copy(update={"site": tmp_path / "missing.json"}))
