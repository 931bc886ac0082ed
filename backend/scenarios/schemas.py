from __future__ import annotations

from typing import Literal

from pydantic import BaseModel

from solver.scenario import Role


class ParameterOut(BaseModel):
    name: str
    label: str
    unit: str
    min: float
    max: float
    default: float | None


class ScenarioOut(BaseModel):
    key: str
    name: str
    description: str
    methods: list[str]
    parameters: list[ParameterOut]
    participants: list[dict[str, str]]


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


class MapOut(BaseModel):
    bounds: MapBounds
    road_polygons: list[list[tuple[float, float]]]
    lane_markings: list[LaneMarking]
    conflict_area: list[tuple[float, float]]
    conflict_point: tuple[float, float]
    routes: dict[str, list[tuple[float, float]]]
    vehicles: dict[str, VehicleOut]
