"""solver/site.py: WGS84 <-> the map frame to 1 cm over 2 km, the bearing's convention, UTM,
geofences, and a site file that is wrong says what is wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import Geod

from solver.site import Site, SiteError

GEOD = Geod(ellps="WGS84")
# Sites on three continents and both hemispheres, with different bearings.
SITES = [
    {
        "name": "mcity",
        "origin": {"lat_deg": 42.3005, "lon_deg": -83.6985, "alt_m": 260.0},
        "x_axis_bearing_deg": 90.0,
    },
    {
        "name": "millbrook",
        "origin": {"lat_deg": 52.0389, "lon_deg": -0.5362, "alt_m": 130.0},
        "x_axis_bearing_deg": 37.5,
    },
    {
        "name": "south",
        "origin": {"lat_deg": -33.87, "lon_deg": 151.21, "alt_m": 20.0},
        "x_axis_bearing_deg": 251.0,
    },
]


def _site(i: int) -> Site:
    return Site.from_dict(SITES[i])


@pytest.mark.parametrize("i", range(len(SITES)))
def test_map_positions_match_the_geodesic_to_a_centimetre_over_two_kilometres(i: int) -> None:
    """Points placed by the geodesic direct problem (distance d along azimuth α from the origin,
    an independent computation) land at d·(cos(b - α), sin(b - α)) in the map frame."""
    site = _site(i)
    o = site.origin
    rng = np.random.default_rng(i)
    d = rng.uniform(0.0, 2000.0, 200)
    azimuth = rng.uniform(0.0, 360.0, 200)
    lon, lat, _ = GEOD.fwd(np.full(200, o.lon_deg), np.full(200, o.lat_deg), azimuth, d)
    # On the ellipsoid, where the geodesic is: a height misread by Δh moves a point 2 km away by
    # Δh · 2 km / 6,371 km sideways (3 mm per metre), so heights matter at this accuracy.
    x, y, _ = site.to_map(lat, lon, np.zeros(200))
    angle = np.radians(site.x_axis_bearing_deg - azimuth)
    error = np.hypot(x - d * np.cos(angle), y - d * np.sin(angle))
    assert error.max() < 0.01, error.max()


@pytest.mark.parametrize("i", range(len(SITES)))
def test_there_and_back_is_exact(i: int) -> None:
    site = _site(i)
    x = np.linspace(-1500.0, 1500.0, 31)
    y = np.linspace(900.0, -1200.0, 31)
    lat, lon, alt = site.to_wgs84(x, y, np.full(31, 2.0))
    x2, y2, z2 = site.to_map(lat, lon, alt)
    assert np.abs(x2 - x).max() < 1e-6 and np.abs(y2 - y).max() < 1e-6
    assert np.abs(z2 - 2.0).max() < 1e-6


def test_the_bearing_names_where_x_points() -> None:
    east = Site.from_dict({**SITES[0], "x_axis_bearing_deg": 90.0})
    o = east.origin
    lon, lat, _ = GEOD.fwd(o.lon_deg, o.lat_deg, 0.0, 100.0)  # 100 m due north
    x, y, _ = east.to_map(lat, lon, o.alt_m)
    assert abs(float(x)) < 0.01 and abs(float(y) - 100.0) < 0.01
    north = Site.from_dict({**SITES[0], "x_axis_bearing_deg": 0.0})
    x, y, _ = north.to_map(lat, lon, o.alt_m)
    assert abs(float(x) - 100.0) < 0.01 and abs(float(y)) < 0.01
    # Headings: north is +y when x points east; a vehicle heading east has yaw 0.
    assert east.yaw_from_heading(0.0) == pytest.approx(math.pi / 2)
    assert east.yaw_from_heading(90.0) == pytest.approx(0.0)
    assert east.north_yaw_rad() == pytest.approx(math.pi / 2)
    headings = np.array([0.0, 45.0, 179.9, 180.0, 270.0, 359.9])
    for site in (east, north, _site(1), _site(2)):
        yaw = site.yaw_from_heading(headings)
        assert np.all(yaw > -math.pi) and np.all(yaw <= math.pi)
        back = site.heading_from_yaw(yaw)
        assert np.all((back >= 0.0) & (back < 360.0))
        assert np.allclose(np.remainder(back - headings + 180.0, 360.0) - 180.0, 0.0, atol=1e-9)


def test_utm_is_the_origins_zone() -> None:
    assert _site(0).utm_crs().to_epsg() == 32617  # Ann Arbor: zone 17 N
    assert _site(1).utm_crs().to_epsg() == 32630  # Millbrook: zone 30 N
    assert _site(2).utm_crs().to_epsg() == 32756  # Sydney: zone 56 S
    site = _site(1)
    e0, n0 = site.to_utm(0.0, 0.0)
    e1, n1 = site.to_utm(*site._rotate_from_enu(np.array(0.0), np.array(100.0)))
    # 100 m north in the map frame is ~100 m of northing (grid convergence is small here).
    assert math.hypot(float(e1 - e0), float(n1 - n0)) == pytest.approx(100.0, abs=0.1)


def test_geofences_in_either_frame() -> None:
    site = Site.from_dict(
        {
            **SITES[0],
            "drivable_area": {
                "frame": "map",
                "points": [[-100, -100], [100, -100], [100, 100], [-100, 100]],
            },
            "participant_areas": {
                "t1": {"frame": "map", "points": [[0, 0], [50, 0], [50, 50], [0, 50]]},
                "t2": {
                    "frame": "wgs84",
                    "points": [
                        list(map(float, _latlon(SITES[0], x, y)))
                        for x, y in [(-10, -10), (10, -10), (10, 10), (-10, 10)]
                    ],
                },
            },
        }
    )
    assert site.inside("vut", 90.0, -90.0) and not site.inside("vut", 120.0, 0.0)
    assert site.inside("t1", 25.0, 25.0) and not site.inside("t1", -5.0, 25.0)
    assert site.inside("t2", 9.9, -9.9) and not site.inside("t2", 10.2, 0.0)
    assert site.path_inside("t1", [1.0, 20.0, 49.0], [1.0, 20.0, 49.0])
    assert not site.path_inside("t1", [1.0, 20.0, 51.0], [1.0, 20.0, 49.0])
    again = Site.from_dict(site.to_dict())
    assert again.inside("t2", 9.9, -9.9) and not again.inside("t2", 10.2, 0.0)
    assert Site.from_dict(SITES[0]).inside("anyone", 1e5, 1e5)  # no fence, no limit


def test_a_participant_area_is_cut_to_the_drivable_area_even_in_two_pieces() -> None:
    # A U-shaped drivable area and a bar across both arms: the allowed area is two pieces,
    # and the gap between the arms stays forbidden.
    site = Site.from_dict(
        {
            **SITES[0],
            "drivable_area": {
                "frame": "map",
                "points": [
                    [0, 0],
                    [30, 0],
                    [30, 30],
                    [20, 30],
                    [20, 10],
                    [10, 10],
                    [10, 30],
                    [0, 30],
                ],
            },
            "participant_areas": {
                "t1": {"frame": "map", "points": [[-5, 15], [35, 15], [35, 25], [-5, 25]]}
            },
        }
    )
    area = site.allowed_area("t1")
    assert area is not None and area.geom_type == "MultiPolygon"
    assert area.area == pytest.approx(200.0)
    assert site.inside("t1", 5.0, 20.0) and site.inside("t1", 25.0, 20.0)
    assert not site.inside("t1", 15.0, 20.0)  # between the arms: outside the drivable area
    assert not site.inside("t1", 5.0, 5.0)  # drivable, but not in t1's own area
    assert site.allowed_area("t1") is area  # computed once, not per check


def _latlon(raw: dict, x: float, y: float) -> tuple[float, float]:
    lat, lon, _ = Site.from_dict(raw).to_wgs84(x, y)
    return float(lat), float(lon)


@pytest.mark.parametrize(
    ("change", "says"),
    [
        ({"origin": None}, "origin"),
        ({"origin": {"lat_deg": 95.0, "lon_deg": 0.0}}, "not a latitude"),
        ({"origin": {"lon_deg": 0.0}}, "origin.lat_deg is required"),
        ({"origin": {"lat_deg": "42", "lon_deg": 0.0}}, "origin.lat_deg: a finite number"),
        ({"x_axis_bearing_deg": True}, "x_axis_bearing_deg: a finite number"),
        ({"drivable_area": {"frame": "utm", "points": []}}, '"frame"'),
        ({"drivable_area": {"frame": "map", "points": [[0, 0], [1, 1]]}}, "at least 3"),
        (
            {"drivable_area": {"frame": "map", "points": [[0, 0], [1, 1], [0, 1], [1, 0]]}},
            "not a simple polygon",
        ),
        ({"participant_areas": []}, "participant_areas"),
        (
            {
                "drivable_area": {"frame": "map", "points": [[0, 0], [10, 0], [10, 10], [0, 10]]},
                "participant_areas": {
                    "t1": {"frame": "map", "points": [[20, 0], [30, 0], [30, 10], [20, 10]]}
                },
            },
            "participant_areas.t1 does not overlap the drivable_area",
        ),
    ],
)
def test_a_wrong_site_file_says_what_is_wrong(change: dict, says: str) -> None:
    with pytest.raises(SiteError, match=says):
        Site.from_dict({**SITES[0], **change})
