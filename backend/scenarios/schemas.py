from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from solver.scenario import Role


class ParameterOut(BaseModel):
    name: str
    label: str
    unit: str
    min: float
    max: float
    default: float | None
    methods: list[str] | None = Field(
        default=None, description="the methods that use it (None: every method)"
    )


class RiskShapeOut(BaseModel):
    """The risk value's style knobs (s; solver/risk.py): r(ψ) = 0 at ψ = -m and at ψ = +n."""

    m_s: float
    n_s: float


class ScenarioOut(BaseModel):
    key: str
    name: str
    description: str
    methods: list[str]
    parameters: list[ParameterOut]
    participants: list[dict[str, str]]
    risk: RiskShapeOut
    """The m and n every risk value of this scenario's runs is measured with (the live view's
    too)."""


class LaneMarking(BaseModel):
    points: list[tuple[float, float]]
    style: Literal["solid", "dashed"]


class VehicleOut(BaseModel):
    role: Role
    length_m: float
    width_m: float


class MapBounds(BaseModel):
    xmin: float
    xmax: float
    ymin: float
    ymax: float


class SiteOut(BaseModel):
    """Where the map frame lies on Earth (docs/site.md), and the site's geofences in it."""

    name: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    x_axis_bearing_deg: float = Field(description="bearing of +x, degrees clockwise from north")
    utm_epsg: int
    north_yaw_rad: float = Field(description="map-frame direction of true north at the origin")
    drivable_area: list[tuple[float, float]] | None
    participant_areas: dict[str, list[tuple[float, float]]]


class MapOut(BaseModel):
    site: SiteOut | None = Field(
        default=None, description="The field's site (TM_SITE), or none for a simulated field"
    )
    bounds: MapBounds
    road_polygons: list[list[tuple[float, float]]]
    lane_markings: list[LaneMarking]
    conflict_area: list[tuple[float, float]]
    conflict_point: tuple[float, float]
    routes: dict[str, list[tuple[float, float]]]
    vehicles: dict[str, VehicleOut]
