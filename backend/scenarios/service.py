"""Logical scenarios: the built-in catalogue, mirrored into the database for runs to refer to."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from sqlalchemy.orm import Session

from backend.errors import NotFound
from backend.scenarios.schemas import (
    LaneMarking,
    MapBounds,
    MapOut,
    ParameterOut,
    RiskShapeOut,
    ScenarioOut,
    VehicleOut,
)
from db.models import ScenarioRow
from solver import catalog
from solver.risk import RISK_M_S, RISK_N_S
from solver.scenario import Scenario, ScenarioError


def get_scenario(key: str) -> Scenario:
    try:
        return catalog.get(key)
    except ScenarioError as exc:
        raise NotFound(str(exc)) from None


def sync_catalog(session: Session) -> None:
    """Upsert every built-in scenario, so runs can reference it by key."""
    for scenario in catalog.scenarios().values():
        row = session.get(ScenarioRow, scenario.key) or ScenarioRow(key=scenario.key)
        row.name, row.description, row.updated_at = scenario.name, scenario.description, time.time()
        row.definition = {
            "methods": list(scenario.methods),
            "parameters": [dataclasses.asdict(p) for p in scenario.parameters],
            "participants": [{"id": p.id, "role": p.role} for p in scenario.participants],
        }
        session.merge(row)


def describe(scenario: Scenario) -> ScenarioOut:
    return ScenarioOut(
        key=scenario.key,
        name=scenario.name,
        description=scenario.description,
        methods=list(scenario.methods),
        parameters=[ParameterOut(**dataclasses.asdict(p)) for p in scenario.parameters],
        participants=[{"id": p.id, "role": p.role} for p in scenario.participants],
        risk=RiskShapeOut(m_s=RISK_M_S, n_s=RISK_N_S),
    )


def list_scenarios() -> list[ScenarioOut]:
    return [describe(s) for s in catalog.scenarios().values()]


def _xy(points: np.ndarray, step: int = 1) -> list[tuple[float, float]]:
    return [(round(float(x), 3), round(float(y), 3)) for x, y in points[::step]]


def map_of(scenario: Scenario) -> MapOut:
    roads = scenario.map.road_polygons()
    allpts = np.vstack(roads)
    first_target = scenario.targets[0].id
    conflict = scenario.conflict(first_target)
    return MapOut(
        bounds=MapBounds(
            **{
                "xmin": float(allpts[:, 0].min()),
                "xmax": float(allpts[:, 0].max()),
                "ymin": float(allpts[:, 1].min()),
                "ymax": float(allpts[:, 1].max()),
            }
        ),
        road_polygons=[_xy(p) for p in roads],
        lane_markings=[
            LaneMarking(points=_xy(p), style=s) for p, s in scenario.map.lane_markings()
        ],
        conflict_area=_xy(conflict.polygon),
        conflict_point=(float(conflict.point[0]), float(conflict.point[1])),
        routes={p.id: _xy(scenario.path(p.id).xy, step=4) for p in scenario.participants},
        vehicles={
            p.id: VehicleOut(role=p.role, length_m=p.size.length_m, width_m=p.size.width_m)
            for p in scenario.participants
        },
    )
