"""The conflict area of two paths and when each vehicle occupies it.

The conflict area is the overlap of the two swept corridors (each path buffered by half its
vehicle's width, METHOD.md "PET over the conflict area").  Vehicle A occupies the conflict area
exactly when its footprint touches B's corridor, because A's footprint always lies in A's own
corridor.  For a vehicle that follows its path, that depends only on its arc length, so the
occupancy is precomputed once as an interval of s and the 20 Hz loop only compares numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from solver.geometry import FloatArray, GeometryError, ReferencePath

_SCAN_STEP_M = 0.02


@dataclass(frozen=True)
class VehicleSize:
    """Footprint of a vehicle: a rectangle centred on its reference point (m)."""

    length_m: float
    width_m: float

    def __post_init__(self) -> None:
        if not (0.5 <= self.length_m <= 20.0 and 0.3 <= self.width_m <= 4.0):
            raise GeometryError(f"implausible vehicle size {self.length_m} x {self.width_m} m")


@dataclass(frozen=True)
class Occupancy:
    """The interval of arc length over which a vehicle's footprint is in the conflict area."""

    s_in_m: float
    s_out_m: float
    s_point_m: float
    """Arc length of the conflict point (where the two centre lines cross)."""


@dataclass(frozen=True)
class ConflictArea:
    polygon: FloatArray
    """Outline of the conflict area (n x 2, m)."""
    point: FloatArray
    """The conflict point: where the two centre lines cross (2, m)."""
    a: Occupancy
    b: Occupancy


def _footprint(path: ReferencePath, s: float, size: VehicleSize) -> Polygon:
    x, y = path.point_at(s)
    yaw = float(path.yaw_at(s))
    c, si = np.cos(yaw), np.sin(yaw)
    hl, hw = size.length_m / 2, size.width_m / 2
    corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
    return Polygon([(x + c * u - si * v, y + si * u + c * v) for u, v in corners])


def _corridor(path: ReferencePath, size: VehicleSize) -> Polygon:
    return LineString(path.xy).buffer(size.width_m / 2, cap_style="flat", join_style="round")


def _occupancy(path: ReferencePath, size: VehicleSize, other: Polygon, s_point: float) -> Occupancy:
    prepared = other
    shapely.prepare(prepared)
    s_grid = np.arange(0.0, path.length_m, _SCAN_STEP_M)
    # Only a window around the conflict point can touch the other corridor.
    window = s_grid[np.abs(s_grid - s_point) < 30.0]
    inside = np.array([prepared.intersects(_footprint(path, s, size)) for s in window])
    if not inside.any():
        raise GeometryError("the paths cross but the footprints never reach the conflict area")
    idx = np.flatnonzero(inside)
    return Occupancy(
        s_in_m=float(window[idx[0]]), s_out_m=float(window[idx[-1]]), s_point_m=s_point
    )


def conflict_area(
    path_a: ReferencePath, size_a: VehicleSize, path_b: ReferencePath, size_b: VehicleSize
) -> ConflictArea:
    """Conflict area of two crossing paths; raises GeometryError when they do not cross."""
    line_a, line_b = LineString(path_a.xy), LineString(path_b.xy)
    crossing = line_a.intersection(line_b)
    if crossing.is_empty or crossing.geom_type != "Point":
        raise GeometryError("the two paths do not cross exactly once: no conflict point")
    point = np.array([crossing.x, crossing.y])
    corridor_a, corridor_b = _corridor(path_a, size_a), _corridor(path_b, size_b)
    area = corridor_a.intersection(corridor_b)
    s_a = float(line_a.project(crossing))
    s_b = float(line_b.project(crossing))
    return ConflictArea(
        polygon=np.asarray(area.exterior.coords),
        point=point,
        a=_occupancy(path_a, size_a, corridor_b, s_a),
        b=_occupancy(path_b, size_b, corridor_a, s_b),
    )
