from __future__ import annotations

from pydantic import BaseModel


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
    style: str


class VehicleOut(BaseModel):
    role: str
    length_m: float
    width_m: float


class MapOut(BaseModel):
    bounds: dict[str, float]
    road_polygons: list[list[tuple[float, float]]]
    lane_markings: list[LaneMarking]
    conflict_area: list[tuple[float, float]]
    conflict_point: tuple[float, float]
    routes: dict[str, list[tuple[float, float]]]
    vehicles: dict[str, VehicleOut]
