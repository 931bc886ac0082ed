"""An intersection map (solver.geometry.IntersectionMap) as an ASAM OpenDRIVE 1.7 road network,
written with scenariogeneration.

Each arm is one road from its far end to the box edge along the line between the two directions
(the map's solid centre line), so that OpenDRIVE's right lanes (ids -1, -2, …, innermost first)
are the arm's inbound lanes and its left lanes (1, 2, …) the outbound ones, all of the map's
lane width.  The box is one junction whose connecting roads (one lane each, G2 clothoids:
scenariogeneration's, not the map's quintic connectors) carry the movements the lane kinds
allow: a ``left`` lane turns left into the outbound lane of the same rank, a ``through`` lane
goes straight into the outbound lane in line with it (the outermost one where there is none),
a ``right`` lane turns right; every route a scenario's participant drives is added where the
lane kinds do not already give it.  Coordinates are in the export frame (exchange.frame).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np
from scenariogeneration import xodr

from exchange.errors import ExportError
from exchange.frame import ExportFrame
from solver.geometry import IntersectionMap
from solver.site import Site

ODR_MINOR = 7
"""OpenDRIVE 1.7: the revision released with OpenSCENARIO 1.2, and the newest every rule of
the ASAM quality checker's OpenDRIVE bundle applies to."""
ARMS = ("north", "east", "south", "west")
JUNCTION_ID = 100
_CONNECTING_START_ID = 101


@dataclass(frozen=True)
class Movement:
    """A way through the box: from an inbound lane into an outbound lane (lanes innermost
    first, as in IntersectionMap)."""

    from_arm: str
    from_lane: int
    to_arm: str
    to_lane: int

    @classmethod
    def of_route(cls, route: Mapping[str, Any]) -> Movement:
        """A participant's route as the scenario file gives it (from_arm, from_lane, …)."""
        try:
            return cls(
                str(route["from_arm"]),
                int(route["from_lane"]),
                str(route["to_arm"]),
                int(route["to_lane"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ExportError(f"route {dict(route)!r} is not a movement: {exc}") from None


def road_id(arm: str) -> int:
    """The OpenDRIVE road id of an arm (north 1, east 2, south 3, west 4)."""
    return ARMS.index(arm) + 1


def _exit_arm(m: IntersectionMap, arm: str, turn: str) -> str:
    """The arm reached from ``arm``'s inbound lanes by turning ``turn`` (left, through, right)."""
    d = m.arms[arm].heading
    wanted = {"left": (-d[1], d[0]), "through": (d[0], d[1]), "right": (d[1], -d[0])}[turn]
    for name, other in m.arms.items():
        if np.allclose(-other.heading, wanted):
            return name
    raise ExportError(f"no arm lies {turn} of {arm}")  # unreachable for a four-arm map


def _turns(kind: str) -> set[str]:
    """The movements a lane kind allows: ``left``, ``through`` (or ``straight``), ``right``,
    combined as in ``through_right``; a kind naming none (a bus lane, say) allows none."""
    tokens = set(re.split(r"[^a-z]+", kind.lower()))
    if "straight" in tokens:
        tokens.add("through")
    return tokens & {"left", "through", "right"}


def movements(m: IntersectionMap, routes: Iterable[Movement] = ()) -> tuple[Movement, ...]:
    """The movements of the junction: those the lane kinds allow, then ``routes`` not among
    them (ExportError for a route that leaves from or into a lane the map does not have)."""
    found: list[Movement] = []
    for arm in ARMS:
        inbound = m.arms[arm].inbound
        for turn in ("left", "through", "right"):
            lanes = [i for i, kind in enumerate(inbound) if turn in _turns(kind)]
            if not lanes:
                continue
            to = _exit_arm(m, arm, turn)
            count = m.arms[to].outbound
            if count == 0:  # a one-way road: nothing to turn into
                continue
            for rank, lane in enumerate(lanes):
                if turn == "left":
                    target = min(rank, count - 1)
                elif turn == "through":
                    target = min(lane, count - 1)
                else:  # right lanes are the outer ones: the outermost turns into the outermost
                    target = max(count - len(lanes) + rank, 0)
                found.append(Movement(arm, lane, to, target))
    for route in routes:
        for arm in (route.from_arm, route.to_arm):
            if arm not in m.arms:
                raise ExportError(f"route {route}: the map has no arm {arm!r}")
        if not 0 <= route.from_lane < len(m.arms[route.from_arm].inbound):
            raise ExportError(f"route {route}: {route.from_arm} has no inbound lane")
        if not 0 <= route.to_lane < m.arms[route.to_arm].outbound:
            raise ExportError(f"route {route}: {route.to_arm} has no outbound lane")
        if route not in found:
            found.append(route)
    return tuple(found)


def _box_edge(m: IntersectionMap, arm: str) -> float:
    """Distance from the centre to where ``arm`` meets the box (m)."""
    return m.box_half_y if arm in ("north", "south") else m.box_half_x


def _network(
    m: IntersectionMap, frame: ExportFrame, name: str, routes: Iterable[Movement]
) -> xodr.OpenDrive:
    odr = xodr.OpenDrive(name, revMajor="1", revMinor=str(ODR_MINOR), geo_reference=None)
    junction = xodr.CommonJunctionCreator(id=JUNCTION_ID, name="box", startnum=_CONNECTING_START_ID)
    for arm in ARMS:
        spec = m.arms[arm]
        d = spec.heading
        edge = _box_edge(m, arm)
        far, near = -d * (edge + m.arm_length_m), -d * edge
        (fx, nx), (fy, ny) = frame.xy(np.array([far[0], near[0]]), np.array([far[1], near[1]]))
        heading = float(frame.yaw(np.arctan2(d[1], d[0])))
        road = xodr.create_road(
            xodr.Line(m.arm_length_m),
            road_id(arm),
            left_lanes=spec.outbound,
            right_lanes=len(spec.inbound),
            lane_width=m.lane_width_m,
        )
        road.planview.set_start_point(float(fx), float(fy), heading)
        # Where the road meets the box, heading into it (scenariogeneration's convention).
        junction.add_incoming_road_cartesian_geometry(
            road, float(nx), float(ny), heading, "successor"
        )
        odr.add_road(road)
    for move in movements(m, routes):
        junction.add_connection(
            road_id(move.from_arm),
            road_id(move.to_arm),
            -(move.from_lane + 1),  # inbound lane i: right lane -(i + 1)
            move.to_lane + 1,  # outbound lane j: left lane j + 1
        )
    odr.add_junction_creator(junction)
    odr.adjust_roads_and_lanes()
    return odr


def _extent(m: IntersectionMap, frame: ExportFrame) -> dict[str, str]:
    """The header's north, south, east and west: the road surface's bounding box (m)."""
    corners = np.vstack(m.road_polygons())
    x, y = frame.xy(corners[:, 0], corners[:, 1])
    return {
        "north": f"{float(y.max()):.3f}",
        "south": f"{float(y.min()):.3f}",
        "east": f"{float(x.max()):.3f}",
        "west": f"{float(x.min()):.3f}",
    }


def road_network(
    m: IntersectionMap,
    *,
    name: str,
    site: Site | None = None,
    routes: Iterable[Movement] = (),
    created: datetime | None = None,
) -> bytes:
    """The map as an OpenDRIVE file (UTF-8 XML), georeferenced by ``site`` if given.

    ``created`` is the header's date (left out when None), so the same input gives the same
    bytes.  ExportError for a route the map cannot carry."""
    frame = ExportFrame.of(site)
    root = _network(m, frame, name, routes).get_element()
    header = root.find("header")
    assert header is not None  # scenariogeneration always writes one
    header.attrib.pop("date", None)
    if created is not None:
        header.set("date", created.isoformat(timespec="seconds"))
    header.attrib.update(_extent(m, frame))
    header.set("vendor", "Troublemaker")
    if frame.geo_reference is not None:
        geo = header.find("geoReference")
        if geo is None:
            geo = ET.SubElement(header, "geoReference")
        geo.text = frame.geo_reference
    return to_xml(root)


def to_xml(root: ET.Element) -> bytes:
    """An element tree as an indented UTF-8 XML document."""
    ET.indent(root, space="  ")
    document: bytes = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    return document + b"\n"
