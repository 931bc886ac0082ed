"""A run as an MCAP file in Foxglove's well-known schemas (protobuf), for Foxglove Studio,
Lichtblick or any MCAP tool, written with the maintained ``mcap`` / ``mcap-protobuf-support``
libraries and the schemas of ``foxglove-schemas-protobuf``.

Channels (map frame ``map``: x east, y north, z up, m; one frame per participant, named by
its id):

- ``/map`` (``foxglove.SceneUpdate``, once at the run's start): road surfaces as triangle
  lists, lane markings, every participant's reference path and each target's conflict area
  as lines;
- ``/vehicles`` (``foxglove.SceneUpdate``, once): a box of each vehicle's size in its own
  frame, so the 3D panel moves it with ``/tf``;
- ``/tf`` (``foxglove.FrameTransform``, per state): ``map`` -> participant;
- ``/<id>/pose`` (``foxglove.PoseInFrame``, per state), and ``/<id>/fix``
  (``foxglove.LocationFix``, per state) when the run was on a site (docs/site.md);
- ``/<id>/speed_mps``, ``/<id>/accel_mps2``, ``/<id>/latency_ms``
  (``google.protobuf.DoubleValue``, per state: the Plot panel plots ``.value``);
- ``/planner/<target>/plan`` (``foxglove.PosesInFrame``, per planner cycle): the planned path,
  each pose heading along it; ``/planner/<target>/predicted_pet_s`` and ``.../cycle_ms``
  (``google.protobuf.DoubleValue``); ``/planner/strategy`` (``foxglove.Log``).

Times: a state's log and publish time are its ``t_sent`` (the field's clock, as the recorder
stores it); a planner message's are its ``t`` (the worker's clock); the scene's the run's start.
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from viewers.rerun_log import RunTelemetryLike
from viewers.scene_geometry import dashes, polygon_mesh

if TYPE_CHECKING:
    from solver.scenario import Scenario
    from solver.site import Site

PROFILE = ""  # no ROS: Foxglove's own (protobuf) schemas
ROLE_COLOURS = {"vut": (0.9, 0.31, 0.24), "target": (0.24, 0.51, 0.9)}
VEHICLE_HEIGHT_M = 1.5


def _ns(t: float) -> int:
    return round(t * 1e9)


def _stamp(t: float) -> Any:
    from google.protobuf.timestamp_pb2 import Timestamp

    ns = _ns(t)
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _yaw_quaternion(yaw_rad: float) -> Any:
    from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion

    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def _colour(rgb: Sequence[float], a: float = 1.0) -> Any:
    from foxglove_schemas_protobuf.Color_pb2 import Color

    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _line(points: np.ndarray, rgb: Sequence[float], thickness_m: float, z: float) -> Any:
    from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
    from foxglove_schemas_protobuf.Point3_pb2 import Point3

    return LinePrimitive(
        type=LinePrimitive.LINE_STRIP,
        thickness=thickness_m,
        points=[Point3(x=float(x), y=float(y), z=z) for x, y in np.asarray(points)[:, :2]],
        color=_colour(rgb),
    )


def map_scene(scenario: Scenario, t: float) -> Any:
    """The static map as one ``foxglove.SceneUpdate`` (entities live forever)."""
    from foxglove_schemas_protobuf.Point3_pb2 import Point3
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from foxglove_schemas_protobuf.TriangleListPrimitive_pb2 import TriangleListPrimitive

    stamp = _stamp(t)

    def entity(id_: str, **primitives: Any) -> Any:
        return SceneEntity(timestamp=stamp, frame_id="map", id=id_, frame_locked=True, **primitives)

    entities = []
    for k, polygon in enumerate(scenario.map.road_polygons()):
        vertices, faces = polygon_mesh(polygon, -0.02)
        road = TriangleListPrimitive(
            points=[Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in vertices],
            indices=[int(i) for i in faces.ravel()],
            color=_colour((0.35, 0.35, 0.37)),
        )
        entities.append(entity(f"road/{k}", triangles=[road]))
    white = (0.92, 0.92, 0.92)
    lanes: list[Any] = []
    for points, style in scenario.map.lane_markings():
        parts = [points] if style == "solid" else dashes(points)
        lanes.extend(_line(np.asarray(p), white, 0.12, 0.01) for p in parts)
    entities.append(entity("lanes", lines=lanes))
    for spec in scenario.participants:
        path = _line(scenario.path(spec.id).xy, ROLE_COLOURS[spec.role], 0.1, 0.02)
        entities.append(entity(f"paths/{spec.id}", lines=[path]))
    for target in scenario.targets:
        polygon = np.asarray(scenario.conflict(target.id).polygon, dtype=float)
        outline = _line(np.vstack([polygon, polygon[:1]]), (0.98, 0.75, 0.16), 0.2, 0.03)
        entities.append(entity(f"conflict/{target.id}", lines=[outline]))
    return SceneUpdate(entities=entities)


def vehicle_scene(scenario: Scenario, t: float) -> Any:
    """A box per participant in its own frame (moved by ``/tf``)."""
    from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
    from foxglove_schemas_protobuf.Pose_pb2 import Pose
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    entities = []
    for spec in scenario.participants:
        box = CubePrimitive(
            pose=Pose(
                position=Vector3(x=0, y=0, z=VEHICLE_HEIGHT_M / 2), orientation=_yaw_quaternion(0)
            ),
            size=Vector3(x=spec.size.length_m, y=spec.size.width_m, z=VEHICLE_HEIGHT_M),
            color=_colour(ROLE_COLOURS[spec.role]),
        )
        entities.append(
            SceneEntity(
                timestamp=_stamp(t), frame_id=spec.id, id=spec.id, frame_locked=True, cubes=[box]
            )
        )
    return SceneUpdate(entities=entities)


def write_run_mcap(
    telemetry: RunTelemetryLike,
    scenario: Scenario,
    path: Path,
    *,
    planner: Iterable[Mapping[str, Any]] = (),
    site: Site | None = None,
) -> Path:
    """Write the run's ``.mcap`` to ``path`` (complete or not at all) and return ``path``.

    ``planner``: the planner messages as stored (``commands.payload``, kind ``planner``), as
    for ``write_run_recording``.  ``site``: the run's site, for ``LocationFix`` channels."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from foxglove_schemas_protobuf.Pose_pb2 import Pose
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
    from google.protobuf.wrappers_pb2 import DoubleValue
    from mcap_protobuf.writer import Writer

    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.partial")
    t0 = telemetry.t_start
    if t0 is None:
        starts = [s.t[0] for s in telemetry.participants.values() if len(s.t)]
        t0 = min(starts) if starts else 0.0
    with partial.open("wb") as out:
        writer = Writer(out)
        at = _ns(t0)
        writer.write_message("/map", map_scene(scenario, t0), log_time=at, publish_time=at)
        writer.write_message("/vehicles", vehicle_scene(scenario, t0), log_time=at, publish_time=at)
        for pid, series in telemetry.participants.items():
            lat = lon = alt = None
            if site is not None and len(series.t):
                lat, lon, alt = site.to_wgs84(series.x, series.y)
            for k, t in enumerate(series.t):
                ns, stamp = _ns(t), _stamp(t)
                x, y, yaw = float(series.x[k]), float(series.y[k]), float(series.yaw_rad[k])
                position = Vector3(x=x, y=y, z=0.0)
                rotation = _yaw_quaternion(yaw)
                messages: list[tuple[str, Any]] = [
                    (
                        "/tf",
                        FrameTransform(
                            timestamp=stamp,
                            parent_frame_id="map",
                            child_frame_id=pid,
                            translation=position,
                            rotation=rotation,
                        ),
                    ),
                    (
                        f"/{pid}/pose",
                        PoseInFrame(
                            timestamp=stamp,
                            frame_id="map",
                            pose=Pose(position=position, orientation=rotation),
                        ),
                    ),
                    (f"/{pid}/speed_mps", DoubleValue(value=float(series.speed_mps[k]))),
                    (f"/{pid}/accel_mps2", DoubleValue(value=float(series.accel_mps2[k]))),
                    (f"/{pid}/latency_ms", DoubleValue(value=(series.t_recv[k] - t) * 1e3)),
                ]
                if lat is not None and lon is not None and alt is not None:
                    messages.append((f"/{pid}/fix", _fix(stamp, pid, lat[k], lon[k], alt[k])))
                for topic, message in messages:
                    writer.write_message(topic, message, log_time=ns, publish_time=ns)
        for frame in planner:
            target, t = str(frame["participant"]), float(frame["t"])
            ns, stamp = _ns(t), _stamp(t)
            plan = np.asarray(frame.get("plan_xy") or [], dtype=float).reshape(-1, 2)
            writer.write_message(
                f"/planner/{target}/plan",
                PosesInFrame(timestamp=stamp, frame_id="map", poses=_poses_along(plan)),
                log_time=ns,
                publish_time=ns,
            )
            for name in ("predicted_pet_s", "cycle_ms"):
                value = frame.get(name)
                if value is not None and math.isfinite(value):
                    writer.write_message(
                        f"/planner/{target}/{name}",
                        DoubleValue(value=float(value)),
                        log_time=ns,
                        publish_time=ns,
                    )
            if frame.get("strategy"):
                log = Log(
                    timestamp=stamp,
                    level=Log.INFO,
                    message=f"{target}: {frame['strategy']}",
                    name="planner",
                )
                writer.write_message("/planner/strategy", log, log_time=ns, publish_time=ns)
        writer.finish()
    partial.replace(path)
    return path


def _fix(stamp: Any, pid: str, lat: float, lon: float, alt: float) -> Any:
    from foxglove_schemas_protobuf.LocationFix_pb2 import LocationFix

    # No heading: the map's yaw is against the site's x axis, whose bearing the site sets
    # (docs/site.md); the pose channels carry the heading in the map frame.
    return LocationFix(
        timestamp=stamp,
        frame_id=pid,
        latitude=float(lat),
        longitude=float(lon),
        altitude=float(alt),
        position_covariance_type=LocationFix.UNKNOWN,
    )


def _poses_along(plan: np.ndarray) -> list[Any]:
    """The plan's points as poses, each heading to the next point (the last keeps the one
    before)."""
    from foxglove_schemas_protobuf.Pose_pb2 import Pose
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    if len(plan) == 0:
        return []
    steps = np.diff(plan, axis=0)
    headings = np.arctan2(steps[:, 1], steps[:, 0]) if len(steps) else np.zeros(0)
    headings = np.append(headings, headings[-1] if len(headings) else 0.0)
    return [
        Pose(position=Vector3(x=float(x), y=float(y), z=0.0), orientation=_yaw_quaternion(float(a)))
        for (x, y), a in zip(plan, headings, strict=True)
    ]
