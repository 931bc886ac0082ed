"""exchange.opendrive and exchange.frame: the map's roads and junction, georeferenced."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pyproj import Transformer

from exchange.errors import ExportError
from exchange.frame import ExportFrame
from exchange.opendrive import Movement, movements, road_id, road_network
from solver import catalog
from solver.geometry import Arm, IntersectionMap
from tests.exchange.qc import check, problems
from tests.exchange.runs import SITE

LEFT_TURN = catalog.get("left-turn")
ROUTES = [Movement.of_route(p.route) for p in LEFT_TURN.participants]


def test_the_lane_kinds_and_the_routes_make_the_movements() -> None:
    found = movements(LEFT_TURN.map, ROUTES)
    # Per arm: the left-turn lane turns left, the two through lanes go straight.
    assert len(found) == 12
    assert Movement("south", 0, "west", 0) in found  # the VUT's left turn
    assert Movement("north", 1, "south", 1) in found  # the target's straight line
    assert Movement("north", 2, "south", 1) in found  # no outbound lane 2: the outermost
    right = dataclasses.replace(
        LEFT_TURN.map,
        arms={
            **LEFT_TURN.map.arms,
            "south": Arm("south", ("left", "through", "through_right"), 2),
        },
    )
    assert Movement("south", 2, "east", 1) in movements(right)
    # A route nothing else gives is added; one into a lane that does not exist is refused.
    u_turn = Movement("south", 0, "south", 0)
    assert u_turn in movements(LEFT_TURN.map, [u_turn])
    with pytest.raises(ExportError, match="no outbound lane"):
        movements(LEFT_TURN.map, [Movement("south", 0, "west", 5)])
    with pytest.raises(ExportError, match="not a movement"):
        Movement.of_route({"from_arm": "south"})


def test_lane_widths_and_roads_come_from_the_map() -> None:
    narrow = IntersectionMap.from_dict(
        {
            "lane_width_m": 3.0,
            "arm_length_m": 50.0,
            "arms": {
                a: {"inbound": ["left", "through"], "outbound": 1}
                for a in ("north", "east", "south", "west")
            },
        }
    )
    root = ET.fromstring(road_network(narrow, name="narrow"))
    roads = {int(r.attrib["id"]): r for r in root.iter("road")}
    arms = [roads[road_id(a)] for a in ("north", "east", "south", "west")]
    for road in arms:
        assert road.attrib["junction"] == "-1" and float(road.attrib["length"]) == 50.0
        assert [int(lane.attrib["id"]) for lane in road.iter("lane")] == [1, 0, -1, -2]
        widths = {float(w.attrib["a"]) for w in road.iter("width")}
        assert widths == {3.0}
    connecting = [r for r in roads.values() if r.attrib["junction"] != "-1"]
    assert len(connecting) == len(movements(narrow)) == 8
    # Right-hand traffic: the south arm's inbound lanes (right of its reference line) head north.
    south = roads[road_id("south")].find("planView/geometry")
    assert float(south.attrib["hdg"]) == pytest.approx(np.pi / 2)
    assert float(south.attrib["y"]) == pytest.approx(-(2 * 3.0 + 50.0))
    header = root.find("header")
    assert header.attrib["revMinor"] == "7" and header.find("geoReference") is None
    assert float(header.attrib["north"]) == pytest.approx(56.0)


def test_the_georeference_puts_the_map_where_the_site_says() -> None:
    """The export frame and its PROJ string agree with the site's own geodesy (PROJ's local
    tangent plane) to a tenth of a millimetre over the map and a kilometre beyond it."""
    frame = ExportFrame.of(SITE)
    root = ET.fromstring(road_network(LEFT_TURN.map, name="left-turn", site=SITE))
    proj = root.find("header/geoReference").text
    assert proj == frame.geo_reference
    to_wgs84 = Transformer.from_crs(proj, "EPSG:4326", always_xy=True)
    x = np.array([0.0, 100.0, -100.0, 30.0, 1000.0, -700.0])
    y = np.array([0.0, 0.0, 50.0, -100.0, 1000.0, 300.0])
    lat, lon, _ = SITE.to_wgs84(x, y)
    e, n = frame.xy(x, y)
    lon2, lat2 = to_wgs84.transform(e, n)
    metres = np.hypot((lat2 - lat) * 111_000.0, (lon2 - lon) * 111_000.0 * np.cos(np.radians(lat)))
    assert metres.max() < 1e-4
    # The south arm's road heads along the map's +y, which on this site is 63° - 90° off east.
    south = next(r for r in root.iter("road") if r.attrib["id"] == str(road_id("south")))
    hdg = float(south.find("planView/geometry").attrib["hdg"])
    assert hdg == pytest.approx(np.pi / 2 + np.radians(90.0 - 63.0))


def test_the_checker_finds_a_broken_road(tmp_path: Path) -> None:
    path = tmp_path / "broken.xodr"
    document = road_network(LEFT_TURN.map, name="left-turn").decode()
    path.write_text(document.replace('length="90.0"', 'length="ninety"', 1))
    found = problems(check("xodr", path, tmp_path))
    assert any("valid_schema" in p for p in found), found
