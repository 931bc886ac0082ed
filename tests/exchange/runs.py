"""Recorded runs made up along the scenario's own paths, for the writers' unit tests."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from exchange.recording import RecordedRun, RunOutcome, recorded_run
from solver import catalog
from solver.scenario import Scenario
from solver.site import Site

T0 = 1_700_000_000.0
"""The run's start on the (unix) clock its telemetry was stamped with."""
SITE = Site.from_dict(
    {
        "name": "Demo proving ground",
        "origin": {"lat_deg": 57.7808, "lon_deg": 12.7689, "alt_m": 190.0},
        "x_axis_bearing_deg": 63.0,
    }
)


def samples_along(scenario: Scenario, *, seconds: float = 8.0, rate_hz: float = 20.0):
    """Every participant at 5 m/s along its path from its default start, with a jitter in
    the sample times as a real field has."""
    rng = np.random.default_rng(7)
    concrete = scenario.concrete({})
    out = {}
    for p in scenario.participants:
        path = scenario.path(p.id)
        t = np.arange(0.0, seconds, 1.0 / rate_hz) + rng.uniform(0.0, 0.01, int(seconds * rate_hz))
        s = concrete.start_s[p.id] + 5.0 * t
        xy = path.point_at(s)
        out[p.id] = {
            "t": (T0 + t).tolist(),
            "x": xy[:, 0].tolist(),
            "y": xy[:, 1].tolist(),
            "yaw_rad": path.yaw_at(s).tolist(),
        }
    return out


def made_up_run(
    key: str = "left-turn", *, site: Site | None = None, name: str = "r001"
) -> RecordedRun:
    scenario = catalog.get(key)
    return recorded_run(
        name=name,
        scenario=scenario,
        method="troublemaker",
        params=scenario.validate_params({}),
        samples=samples_along(scenario),
        t0_s=T0,
        site=site,
        outcome=RunOutcome(state="completed", psi_target_s=-1.5, weight=0.8, signed_pet_s=-1.41),
    )


def vertices(document: bytes) -> dict[str, np.ndarray]:
    """Per entity, its FollowTrajectoryAction's vertices as rows of (time, x, y, h)."""
    root = ET.fromstring(document)
    found: dict[str, list[tuple[float, ...]]] = {}
    for group in root.iter("ManeuverGroup"):
        actor = group.find("Actors/EntityRef")
        assert actor is not None
        for vertex in group.iter("Vertex"):
            world = vertex.find("Position/WorldPosition")
            assert world is not None
            found.setdefault(actor.attrib["entityRef"], []).append(
                tuple(float(v) for v in (vertex.attrib["time"], *map(world.attrib.get, "xyh")))
            )
    return {k: np.array(v) for k, v in found.items()}
