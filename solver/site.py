"""Where the map frame lies on Earth: a test site's origin, the bearing of its +x axis, its
geofences, and the conversions between WGS84 and the map frame (and UTM, for exports).

The map frame is the local tangent plane at the origin (east-north-up, through geocentric
coordinates: PROJ's ``cart`` and ``topocentric`` operations), turned so that +x points along
``x_axis_bearing_deg`` (degrees clockwise from true north: 90 means +x points east and +y north).
z is up, along the ellipsoid's normal at the origin.  In that frame

    x =  e sin(b) + n cos(b)          y = -e cos(b) + n sin(b)

and a direction with bearing ``h`` has yaw ``b - h`` (radians, counter-clockwise from +x).

The site file (JSON, docs/site.md) is parsed here from its decoded form, as the scenario maps
are (``Site.from_dict``); reading the file is the caller's business.  PROJ's transformations
are exact to well below a millimetre over a site's few kilometres (tests/solver/test_site.py
measures it against the geodesic direct problem).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from pyproj import CRS, Transformer
from pyproj.enums import TransformDirection
from shapely.geometry import MultiPolygon, Point, Polygon


class SiteError(ValueError):
    """A site file that cannot be used, with what is wrong in words."""


@dataclass(frozen=True)
class GeoPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True)
class Site:
    """A geo-referenced test site.  Areas are polygons in the map frame (m)."""

    name: str
    origin: GeoPoint
    x_axis_bearing_deg: float
    drivable_area: Polygon | None = None
    participant_areas: Mapping[str, Polygon] = field(default_factory=dict)
    _enu: Transformer = field(init=False, repr=False, compare=False)
    # Each participant's area within the drivable one, computed once: the geofence is checked
    # at 10 Hz per participant, and a polygon intersection costs more than the check itself.
    _allowed: dict[str, Polygon | MultiPolygon] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        o = self.origin
        if not (-90.0 < o.lat_deg < 90.0) or not (-180.0 <= o.lon_deg <= 180.0):
            raise SiteError(f"origin {o.lat_deg}, {o.lon_deg}: not a latitude and longitude")
        if not math.isfinite(self.x_axis_bearing_deg):
            raise SiteError("x_axis_bearing_deg must be a number of degrees")
        pipeline = (
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            "+step +proj=cart +ellps=WGS84 +step +proj=topocentric "
            f"+ellps=WGS84 +lat_0={o.lat_deg!r} +lon_0={o.lon_deg!r} +h_0={o.alt_m!r}"
        )
        object.__setattr__(self, "_enu", Transformer.from_pipeline(pipeline))
        for what, area in self.areas().items():
            if not area.is_valid or area.area <= 0.0:
                raise SiteError(f"{what}: not a simple polygon with an area")
            shapely.prepare(area)
        object.__setattr__(self, "_allowed", self._intersect_areas())

    def _intersect_areas(self) -> dict[str, Polygon | MultiPolygon]:
        allowed: dict[str, Polygon | MultiPolygon] = {}
        for pid, own in self.participant_areas.items():
            if self.drivable_area is None:
                allowed[pid] = own
                continue
            inter = own.intersection(self.drivable_area)
            if not isinstance(inter, Polygon | MultiPolygon) or inter.area <= 0.0:
                # A participant that may be nowhere cannot be armed; say so when the site loads.
                raise SiteError(f"participant_areas.{pid} does not overlap the drivable_area")
            shapely.prepare(inter)
            allowed[pid] = inter
        return allowed

    # -- frames ----------------------------------------------------------------------------
    def to_map(
        self, lat_deg: Any, lon_deg: Any, alt_m: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """WGS84 (degrees, ellipsoidal height in m) to the map frame (m)."""
        lat = np.asarray(lat_deg, dtype=float)
        lon = np.asarray(lon_deg, dtype=float)
        alt = np.full_like(lat, self.origin.alt_m) if alt_m is None else np.asarray(alt_m, float)
        # PROJ's cart takes longitude first, in degrees.
        e, n, u = self._enu.transform(lon, lat, alt)
        x, y = self._rotate_from_enu(np.asarray(e), np.asarray(n))
        return x, y, np.asarray(u)

    def to_wgs84(
        self, x_m: Any, y_m: Any, z_m: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The map frame (m) to WGS84: latitude, longitude (degrees), ellipsoidal height (m)."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        z = np.zeros_like(x) if z_m is None else np.asarray(z_m, dtype=float)
        b = math.radians(self.x_axis_bearing_deg)
        e = x * math.sin(b) - y * math.cos(b)
        n = x * math.cos(b) + y * math.sin(b)
        lon, lat, alt = self._enu.transform(e, n, z, direction=TransformDirection.INVERSE)
        return np.asarray(lat), np.asarray(lon), np.asarray(alt)

    def _rotate_from_enu(self, e: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = math.radians(self.x_axis_bearing_deg)
        return e * math.sin(b) + n * math.cos(b), -e * math.cos(b) + n * math.sin(b)

    def yaw_from_heading(self, heading_deg: Any) -> np.ndarray:
        """A heading (degrees clockwise from true north) as a map-frame yaw in (-π, π]."""
        yaw = np.radians(self.x_axis_bearing_deg - np.asarray(heading_deg, dtype=float))
        return np.asarray(-np.remainder(-yaw + math.pi, 2.0 * math.pi) + math.pi)

    def heading_from_yaw(self, yaw_rad: Any) -> np.ndarray:
        """A map-frame yaw as a heading, degrees clockwise from true north in [0, 360)."""
        heading = np.remainder(
            self.x_axis_bearing_deg - np.degrees(np.asarray(yaw_rad, dtype=float)), 360.0
        )
        return np.where(heading >= 360.0, 0.0, heading)  # remainder(-1e-14, 360) is 360.0

    def north_yaw_rad(self) -> float:
        """The map-frame direction of true north at the origin (for a north arrow)."""
        return float(self.yaw_from_heading(0.0))

    # -- UTM -------------------------------------------------------------------------------
    def utm_crs(self) -> CRS:
        """The UTM zone of the origin (WGS84), as the paper's surveys used."""
        zone = int((self.origin.lon_deg + 180.0) // 6.0) % 60 + 1
        south = self.origin.lat_deg < 0.0
        return CRS.from_epsg((32700 if south else 32600) + zone)

    def to_utm(self, x_m: Any, y_m: Any) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame positions as UTM easting and northing (m) in ``utm_crs()``."""
        lat, lon, _ = self.to_wgs84(x_m, y_m)
        to_utm = Transformer.from_crs("EPSG:4326", self.utm_crs(), always_xy=True)
        easting, northing = to_utm.transform(lon, lat)
        return np.asarray(easting), np.asarray(northing)

    # -- geofences -------------------------------------------------------------------------
    def areas(self) -> dict[str, Polygon]:
        found = {f"participant_areas.{pid}": a for pid, a in self.participant_areas.items()}
        if self.drivable_area is not None:
            found["drivable_area"] = self.drivable_area
        return found

    def allowed_area(self, participant: str) -> Polygon | MultiPolygon | None:
        """Where ``participant`` may be: its own area within the drivable one (either may be
        missing; None when the site sets neither)."""
        return self._allowed.get(participant, self.drivable_area)

    def inside(self, participant: str, x_m: float, y_m: float) -> bool:
        """Whether the point is in ``participant``'s allowed area (true where none is set)."""
        area = self.allowed_area(participant)
        return area is None or bool(area.covers(Point(x_m, y_m)))

    def path_inside(self, participant: str, x_m: Any, y_m: Any) -> bool:
        """Whether every point of a planned path is in ``participant``'s allowed area."""
        area = self.allowed_area(participant)
        if area is None:
            return True
        points = shapely.points(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float))
        return bool(np.all(shapely.covers(area, points)))

    # -- the file --------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Site:
        """A site from its decoded JSON; ``SiteError`` names the first thing wrong."""
        if not isinstance(data, Mapping):
            raise SiteError("a site file holds one JSON object")
        origin = data.get("origin")
        if not isinstance(origin, Mapping):
            raise SiteError("origin: an object with lat_deg, lon_deg and alt_m is required")
        try:
            point = GeoPoint(
                lat_deg=_number(origin, "lat_deg", "origin"),
                lon_deg=_number(origin, "lon_deg", "origin"),
                alt_m=_number(origin, "alt_m", "origin", default=0.0),
            )
            bearing = _number(data, "x_axis_bearing_deg", "site")
        except KeyError as missing:
            raise SiteError(str(missing.args[0])) from None
        # The areas may be given in lat/lon, so they are converted by a site without them.
        bare = cls(name=str(data.get("name", "site")), origin=point, x_axis_bearing_deg=bearing)
        drivable = data.get("drivable_area")
        areas = data.get("participant_areas", {})
        if not isinstance(areas, Mapping):
            raise SiteError("participant_areas: an object of participant id to area")
        return cls(
            name=bare.name,
            origin=point,
            x_axis_bearing_deg=bearing,
            drivable_area=None if drivable is None else bare._polygon(drivable, "drivable_area"),
            participant_areas={
                str(pid): bare._polygon(area, f"participant_areas.{pid}")
                for pid, area in areas.items()
            },
        )

    def _polygon(self, area: Any, what: str) -> Polygon:
        if not isinstance(area, Mapping) or area.get("frame") not in ("wgs84", "map"):
            raise SiteError(f'{what}: an object with "frame" ("wgs84" or "map") and "points"')
        points = area.get("points")
        if (
            not isinstance(points, Sequence)
            or len(points) < 3
            or not all(
                isinstance(p, Sequence)
                and len(p) == 2
                and all(isinstance(c, int | float) and math.isfinite(c) for c in p)
                for p in points
            )
        ):
            raise SiteError(f"{what}: points must be at least 3 pairs of numbers")
        a = np.asarray(points, dtype=float)
        if area["frame"] == "wgs84":  # [lat_deg, lon_deg] pairs
            x, y, _ = self.to_map(a[:, 0], a[:, 1])
            a = np.column_stack([x, y])
        return Polygon(a)

    def to_dict(self) -> dict[str, Any]:
        """The site as recorded with a run (areas in the map frame)."""

        def polygon(p: Polygon) -> dict[str, Any]:
            xy = np.asarray(p.exterior.coords)[:-1]
            return {"frame": "map", "points": [[round(x, 3), round(y, 3)] for x, y in xy]}

        out: dict[str, Any] = {
            "name": self.name,
            "origin": {
                "lat_deg": self.origin.lat_deg,
                "lon_deg": self.origin.lon_deg,
                "alt_m": self.origin.alt_m,
            },
            "x_axis_bearing_deg": self.x_axis_bearing_deg,
            "utm_epsg": self.utm_crs().to_epsg(),
        }
        if self.drivable_area is not None:
            out["drivable_area"] = polygon(self.drivable_area)
        if self.participant_areas:
            out["participant_areas"] = {
                pid: polygon(p) for pid, p in self.participant_areas.items()
            }
        return out


def read_site(text: str) -> Site:
    """A site from its file's text; ``SiteError`` says what is wrong (bad JSON included)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SiteError(f"not JSON: {exc}") from None
    return Site.from_dict(data)


def _number(
    data: Mapping[str, Any], key: str, where: str, *, default: float | None = None
) -> float:
    if key not in data:
        if default is not None:
            return default
        raise KeyError(f"{where}.{key} is required")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SiteError(f"{where}.{key}: a finite number is required, not {value!r}")
    return float(value)
