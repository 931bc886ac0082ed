"""Logical scenarios (ISO 34501: parameters as ranges) and their concrete instances (values).

A logical scenario is data (solver/maps/*.json): the map, each participant's vehicle and route,
and the parameter ranges.  ``Scenario.concrete(params)`` checks a set of values against the ranges
and gives the start poses that follow from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal

import numpy as np

from solver.conflict import ConflictArea, Occupancy, VehicleSize, conflict_area
from solver.geometry import GeometryError, IntersectionMap, ReferencePath

Role = Literal["vut", "target"]


class ScenarioError(ValueError):
    """A scenario definition or parameter value that cannot be used."""


@dataclass(frozen=True)
class Parameter:
    name: str
    label: str
    unit: str
    min: float
    max: float
    default: float | None
    methods: tuple[str, ...] | None = None
    """The methods that use it (None: every method): a run of another method does not store
    it, so its record never shows a value that played no part (ψ* on a baseline run)."""

    def __post_init__(self) -> None:
        if self.methods is not None:  # a JSON list in the catalogue
            object.__setattr__(self, "methods", tuple(self.methods))


@dataclass(frozen=True)
class ParticipantSpec:
    id: str
    role: Role
    size: VehicleSize
    wheelbase_m: float
    route: dict[str, Any]
    start_distance_to_conflict_m: float


@dataclass(frozen=True)
class Pose:
    x_m: float
    y_m: float
    yaw_rad: float


@dataclass(frozen=True)
class ConcreteScenario:
    """One executable instance: parameter values and each participant's start on its path (m)."""

    scenario: Scenario
    params: dict[str, float]
    start_s: dict[str, float]

    def start_pose(self, participant: str) -> Pose:
        path = self.scenario.path(participant)
        s = self.start_s[participant]
        x, y = path.point_at(s)
        return Pose(float(x), float(y), float(path.yaw_at(s)))


@dataclass(frozen=True, eq=False)
class Scenario:
    key: str
    name: str
    description: str
    map: IntersectionMap
    participants: tuple[ParticipantSpec, ...]
    parameters: tuple[Parameter, ...]
    methods: tuple[str, ...]
    max_duration_s: float

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        try:
            participants = tuple(
                ParticipantSpec(
                    id=p["id"],
                    role=p["role"],
                    size=VehicleSize(p["vehicle"]["length_m"], p["vehicle"]["width_m"]),
                    wheelbase_m=float(p["vehicle"]["wheelbase_m"]),
                    route=dict(p["route"]),
                    start_distance_to_conflict_m=float(p["start_distance_to_conflict_m"]),
                )
                for p in data["participants"]
            )
            scenario = cls(
                key=data["key"],
                name=data["name"],
                description=data["description"],
                map=IntersectionMap.from_dict(data["map"]),
                participants=participants,
                parameters=tuple(Parameter(**p) for p in data["parameters"]),
                methods=tuple(data["methods"]),
                max_duration_s=float(data["max_duration_s"]),
            )
        except (KeyError, TypeError) as exc:
            raise ScenarioError(f"scenario definition is incomplete: {exc}") from None
        roles = [p.role for p in participants]
        if roles.count("vut") != 1 or roles.count("target") < 1:
            raise ScenarioError("a scenario needs exactly one VUT and at least one target")
        return scenario

    @property
    def vut(self) -> ParticipantSpec:
        return next(p for p in self.participants if p.role == "vut")

    @property
    def targets(self) -> tuple[ParticipantSpec, ...]:
        return tuple(p for p in self.participants if p.role == "target")

    def participant(self, participant_id: str) -> ParticipantSpec:
        for p in self.participants:
            if p.id == participant_id:
                return p
        raise ScenarioError(f"scenario {self.key} has no participant {participant_id!r}")

    @cached_property
    def _paths(self) -> dict[str, ReferencePath]:
        try:
            return {p.id: self.map.route(**p.route) for p in self.participants}
        except (GeometryError, TypeError) as exc:
            raise ScenarioError(f"scenario {self.key}: {exc}") from None

    def path(self, participant_id: str) -> ReferencePath:
        self.participant(participant_id)
        return self._paths[participant_id]

    @cached_property
    def _conflicts(self) -> dict[str, ConflictArea]:
        vut = self.vut
        return {
            t.id: conflict_area(self.path(vut.id), vut.size, self.path(t.id), t.size)
            for t in self.targets
        }

    def conflict(self, target_id: str) -> ConflictArea:
        """Conflict area between the VUT (``.a``) and one target (``.b``)."""
        return self._conflicts[target_id]

    def occupancy(self, participant_id: str, target_id: str | None = None) -> Occupancy:
        """Where ``participant_id`` occupies its conflict area (with ``target_id`` for the VUT)."""
        if participant_id == self.vut.id:
            return self.conflict(target_id or self.targets[0].id).a
        return self.conflict(participant_id).b

    def validate_params(self, params: dict[str, float]) -> dict[str, float]:
        """Values for every parameter (defaults filled in); ScenarioError names what is wrong."""
        known = {p.name: p for p in self.parameters}
        unknown = sorted(set(params) - set(known))
        if unknown:
            raise ScenarioError(f"unknown parameter(s) for {self.key}: {', '.join(unknown)}")
        values: dict[str, float] = {}
        for p in self.parameters:
            value = params.get(p.name, p.default)
            if value is None:
                continue
            if not isinstance(value, int | float) or not np.isfinite(value):
                raise ScenarioError(f"{p.name} must be a finite number, got {value!r}")
            if not p.min <= value <= p.max:
                raise ScenarioError(
                    f"{p.name} = {value} {p.unit} is outside its range {p.min}..{p.max} {p.unit}"
                )
            values[p.name] = float(value)
        lo, hi = values.get("trigger_ttc_min_s"), values.get("trigger_ttc_max_s")
        if lo is not None and hi is not None and lo > hi:
            raise ScenarioError(f"trigger window {lo}..{hi} s is empty: start must not exceed end")
        return values

    def params_for(self, method: str, values: dict[str, float]) -> dict[str, float]:
        """``values`` without the parameters ``method`` does not use (``Parameter.methods``)."""
        unused = {
            p.name for p in self.parameters if p.methods is not None and method not in p.methods
        }
        return {k: v for k, v in values.items() if k not in unused}

    def concrete(self, params: dict[str, float]) -> ConcreteScenario:
        values = self.validate_params(params)
        start_s: dict[str, float] = {}
        for p in self.participants:
            distance = p.start_distance_to_conflict_m
            if p.role == "target" and "target_start_distance_m" in values:
                distance = values["target_start_distance_m"]
            s = self.occupancy(p.id).s_point_m - distance
            if s < 0.0:
                raise ScenarioError(
                    f"{p.id} would start {-s:.1f} m before the start of its route: shorten the "
                    "start distance"
                )
            start_s[p.id] = s
        return ConcreteScenario(scenario=self, params=values, start_s=start_s)
