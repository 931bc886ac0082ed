"""A live 3D scene of the field in viser: road surface and lane lines, the conflict areas, every
vehicle to scale, and the planner's trajectories, in a browser.

Map frame as everywhere (x east, y north, z up, m).  The scene pulls from a live feed — the
API's ``LiveHub`` or anything with ``links()`` (participant → object with ``.state``, a
``StateMsg`` or None) and ``last_planner`` — at a fixed rate, so its cost does not grow with the
message rate; the loop warns when it misses its deadline.

Bound to 127.0.0.1 by default (viser itself would listen on 0.0.0.0); put it behind the backend
to reach it from elsewhere.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from mqtt_bridge.fastcodec import StateWire
from mqtt_bridge.protocol import PlannerMsg, StateMsg
from viewers.scene_geometry import dashes, flat, polygon_mesh

if TYPE_CHECKING:
    import viser

    from solver.scenario import Scenario

log = logging.getLogger(__name__)

VEHICLE_HEIGHT_M = 1.5
DEFAULT_SIZE_M = (4.5, 1.8)
"""Length and width (m) for a participant the scenario does not name."""
COLOURS = {"vut": (230, 80, 60), "target": (60, 130, 230), None: (160, 160, 160)}
ROAD = (70, 70, 75)
LANE = (235, 235, 235)
CONFLICT = (250, 190, 40)
PLAN = (120, 200, 255)


class _HasState(Protocol):
    @property
    def state(self) -> StateMsg | StateWire | None: ...


class LiveFeed(Protocol):
    """What the scene reads (``LiveHub`` has both)."""

    last_planner: PlannerMsg | None

    def links(self) -> Mapping[str, _HasState]: ...


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """Rotation about z by ``yaw_rad`` as (w, x, y, z)."""
    return (math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2))


def _segments(polyline: np.ndarray, z: float) -> np.ndarray:
    """A polyline (n x 2) as line segments (n-1 x 2 x 3) at height ``z``."""
    pts = flat(polyline, z)
    return np.stack([pts[:-1], pts[1:]], axis=1)


class FieldScene:
    """The viser server and its scene.  ``refresh()`` draws the feed once; ``start()`` keeps
    drawing at ``update_hz`` on a thread until ``close()``."""

    def __init__(
        self,
        scenario: Scenario,
        feed: LiveFeed,
        *,
        host: str = "127.0.0.1",
        port: int = 8081,
        update_hz: float = 20.0,
    ) -> None:
        import viser

        self.scenario, self.feed = scenario, feed
        self.host, self.port = host, port
        self.update_hz = update_hz
        self.server = viser.ViserServer(
            host=host, port=port, label="Troublemaker field", verbose=False
        )
        self.server.scene.set_up_direction("+z")
        # Looking down on the intersection from the south, the whole map in view.
        reach = scenario.map.arm_length_m + max(scenario.map.box_half_x, scenario.map.box_half_y)
        camera = self.server.initial_camera
        camera.position = (0.0, -0.9 * reach, 1.1 * reach)
        camera.look_at = (0.0, 0.0, 0.0)
        camera.up = (0.0, 0.0, 1.0)
        self._roles = {p.id: p.role for p in scenario.participants}
        self._sizes = {p.id: (p.size.length_m, p.size.width_m) for p in scenario.participants}
        self.vehicles: dict[str, viser.BoxHandle] = {}
        self.plans: dict[str, tuple[Any, PlannerMsg]] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.missed_deadlines = 0
        self._draw_static()

    @property
    def url(self) -> str:
        # viser moves to the next free port when the one asked for is taken.
        return f"http://{self.server.get_host()}:{self.server.get_port()}/"

    # -- drawing ---------------------------------------------------------------------------
    def _draw_static(self) -> None:
        scene = self.server.scene
        field_map = self.scenario.map
        for k, polygon in enumerate(field_map.road_polygons()):
            vertices, faces = polygon_mesh(polygon, 0.0)
            scene.add_mesh_simple(
                f"/map/road/{k}", vertices, faces, color=ROAD, side="double", flat_shading=True
            )
        solid = [
            _segments(pts, 0.02) for pts, style in field_map.lane_markings() if style == "solid"
        ]
        dashed = [
            _segments(dash, 0.02)
            for pts, style in field_map.lane_markings()
            if style == "dashed"
            for dash in dashes(pts)
        ]
        scene.add_line_segments("/map/lanes/solid", np.concatenate(solid), LANE, thickness=0.15)
        if dashed:
            scene.add_line_segments(
                "/map/lanes/dashed", np.concatenate(dashed), LANE, thickness=0.12
            )
        for target in self.scenario.targets:
            polygon = np.asarray(self.scenario.conflict(target.id).polygon, dtype=float)
            vertices, faces = polygon_mesh(polygon, 0.03)
            scene.add_mesh_simple(
                f"/conflict/{target.id}/area",
                vertices,
                faces,
                color=CONFLICT,
                opacity=0.5,
                side="double",
            )
            outline = np.vstack([polygon, polygon[:1]])
            scene.add_line_segments(
                f"/conflict/{target.id}/outline", _segments(outline, 0.04), CONFLICT, thickness=0.1
            )
        for spec in self.scenario.participants:
            scene.add_line_segments(
                f"/paths/{spec.id}",
                _segments(self.scenario.path(spec.id).xy, 0.03),
                COLOURS[spec.role],
                thickness=0.05,
            )

    def _vehicle(self, participant: str) -> viser.BoxHandle:
        handle = self.vehicles.get(participant)
        if handle is None:
            length, width = self._sizes.get(participant, DEFAULT_SIZE_M)
            handle = self.server.scene.add_box(
                f"/vehicles/{participant}",
                color=COLOURS[self._roles.get(participant)],
                dimensions=(length, width, VEHICLE_HEIGHT_M),
                visible=False,
            )
            self.server.scene.add_label(
                f"/vehicles/{participant}/label",
                participant,
                position=(0.0, 0.0, VEHICLE_HEIGHT_M),
            )
            self.vehicles[participant] = handle
        return handle

    def refresh(self) -> None:
        """Draw the feed's latest states and planner output once."""
        for participant, link in self.feed.links().items():
            state = link.state
            if state is None:
                continue
            handle = self._vehicle(participant)
            handle.position = (state.x_m, state.y_m, VEHICLE_HEIGHT_M / 2)
            handle.wxyz = yaw_quaternion(state.yaw_rad)
            handle.visible = True
        planner = self.feed.last_planner
        if planner is not None and len(planner.plan_xy) >= 2:
            drawn = self.plans.get(planner.participant)
            if drawn is None or drawn[1] is not planner:
                plan = self.server.scene.add_line_segments(
                    f"/plans/{planner.participant}",
                    _segments(np.asarray(planner.plan_xy, dtype=float), 0.1),
                    PLAN,
                    thickness=0.25,
                )
                self.plans[planner.participant] = (plan, planner)

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> FieldScene:
        self._thread = threading.Thread(target=self._loop, daemon=True, name="viser-scene")
        self._thread.start()
        return self

    def _loop(self) -> None:
        period = 1.0 / self.update_hz
        due = time.monotonic()
        while not self._stop.is_set():
            self.refresh()
            due += period
            late = time.monotonic() - due
            if late > period:
                self.missed_deadlines += 1
                log.warning("viser scene is %.0f ms behind its %.0f Hz", late * 1e3, self.update_hz)
                due = time.monotonic()
            self._stop.wait(max(0.0, due - time.monotonic()))

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.server.stop()


def serve_field_scene(
    scenario: Scenario,
    feed: LiveFeed,
    *,
    host: str = "127.0.0.1",
    port: int = 8081,
    update_hz: float = 20.0,
) -> FieldScene:
    """Start the live scene of ``scenario``'s field drawn from ``feed`` (e.g. the API's
    ``LiveHub``) on ``http://host:port/``; returns it running (``close()`` to stop)."""
    return FieldScene(scenario, feed, host=host, port=port, update_hz=update_hz).start()
