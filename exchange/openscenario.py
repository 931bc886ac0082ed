"""An executed run as an ASAM OpenSCENARIO 1.2 scenario, written with scenariogeneration.

The file replays what happened: every participant is an entity whose reference point is its
geometric centre (the point the field reports, docs/protocol.md), teleported to its first
recorded pose and then driven by a ``FollowTrajectoryAction`` over a polyline of every recorded
pose, each vertex at its recorded time (``Timing`` absolute, scale 1, offset 0: seconds since
the run's start; ``followingMode`` position).  The run's concrete parameters are the
``ParameterDeclarations`` (nothing in the replay reads them: they say which concrete scenario
this was); the method and the scenario are two string parameters; what the run measured is in
the file header's properties.  The road network is the map's OpenDRIVE file (exchange.opendrive),
referenced by its file name, so the two go together.  Positions and headings are in the export
frame (exchange.frame): the map frame, or the site's east-north frame.
"""

from __future__ import annotations

import re

import numpy as np
from scenariogeneration import xosc

from exchange.errors import ExportError
from exchange.frame import ExportFrame
from exchange.opendrive import to_xml
from exchange.recording import RecordedParticipant, RecordedRun

OSC_MINOR = 2
AUTHOR = "Troublemaker"
_PARAMETER_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# Generic limits for the entity definitions: the scenario files carry none, and a replay in
# position mode does not use them.
_CAR_LIMITS = {"max_speed": 40.0, "max_acceleration": 6.0, "max_deceleration": 10.0}
_PEDESTRIAN_MASS_KG = 75.0


def _parameters(run: RecordedRun) -> xosc.ParameterDeclarations:
    declarations = xosc.ParameterDeclarations()
    strings = {"scenario": run.scenario.key, "method": run.method}
    for name in sorted(run.params):
        if not _PARAMETER_NAME.match(name) or name in strings:
            raise ExportError(f"run {run.name}: {name!r} cannot be an OpenSCENARIO parameter")
        value = float(run.params[name])
        if not np.isfinite(value):
            raise ExportError(f"run {run.name}: parameter {name} = {value} is not finite")
        declarations.add_parameter(xosc.Parameter(name, xosc.ParameterType.double, repr(value)))
    for name, text in strings.items():
        declarations.add_parameter(xosc.Parameter(name, xosc.ParameterType.string, text))
    return declarations


def _entity(p: RecordedParticipant) -> xosc.Vehicle | xosc.Pedestrian:
    box = xosc.BoundingBox(p.width_m, p.length_m, p.height_m, 0.0, 0.0, p.height_m / 2)
    entity: xosc.Vehicle | xosc.Pedestrian
    if p.category == "pedestrian":
        entity = xosc.Pedestrian(p.id, _PEDESTRIAN_MASS_KG, xosc.PedestrianCategory.pedestrian, box)
    else:
        # The axles at ±wheelbase/2 from the centre: equal overhangs, as nothing says otherwise.
        half = (p.wheelbase_m or 0.6 * p.length_m) / 2
        track = 0.85 * p.width_m
        entity = xosc.Vehicle(
            p.id,
            xosc.VehicleCategory.car,
            box,
            xosc.Axle(0.6, 0.6, track, half, 0.3),
            xosc.Axle(0.0, 0.6, track, -half, 0.3),
            **_CAR_LIMITS,
        )
    entity.add_property("troublemaker:role", p.role)
    return entity


def _trajectory(p: RecordedParticipant, frame: ExportFrame) -> xosc.Trajectory:
    t = p.track
    x, y = frame.xy(t.x_m, t.y_m)
    yaw = frame.yaw(t.yaw_rad)
    positions = [
        xosc.WorldPosition(float(xi), float(yi), 0.0, float(hi), 0.0, 0.0)
        for xi, yi, hi in zip(x, y, yaw, strict=True)
    ]
    trajectory = xosc.Trajectory(f"{p.id}_recorded", False)
    trajectory.add_shape(xosc.Polyline([float(v) for v in t.t_s], positions))
    return trajectory


def _at_start(name: str) -> xosc.ValueTrigger:
    return xosc.ValueTrigger(
        name,
        0.0,
        xosc.ConditionEdge.none,
        xosc.SimulationTimeCondition(0.0, xosc.Rule.greaterOrEqual),
    )


def _storyboard(run: RecordedRun, frame: ExportFrame) -> xosc.StoryBoard:
    init = xosc.Init()
    act = xosc.Act("replay", _at_start("replay_start"))
    for p in run.participants:
        first = p.track
        x, y = frame.xy(first.x_m[0], first.y_m[0])
        pose = xosc.WorldPosition(float(x), float(y), 0.0, float(frame.yaw(first.yaw_rad[0])))
        init.add_init_action(p.id, xosc.TeleportAction(pose))
        event = xosc.Event(f"{p.id}_follows_record", xosc.Priority.override)
        event.add_action(
            f"{p.id}_trajectory",
            xosc.FollowTrajectoryAction(
                _trajectory(p, frame),
                xosc.FollowingMode.position,
                xosc.ReferenceContext.absolute,
                1.0,
                0.0,
                initialDistanceOffset=0.0,
            ),
        )
        event.add_trigger(_at_start(f"{p.id}_start"))
        maneuver = xosc.Maneuver(f"{p.id}_maneuver")
        maneuver.add_event(event)
        group = xosc.ManeuverGroup(f"{p.id}_group")
        group.add_actor(p.id)
        group.add_maneuver(maneuver)
        act.add_maneuver_group(group)
    end_s = max(float(p.track.t_s[-1]) for p in run.participants)
    stop = xosc.ValueTrigger(
        "recording_ends",
        0.0,
        xosc.ConditionEdge.rising,
        xosc.SimulationTimeCondition(end_s, xosc.Rule.greaterThan),
        "stop",
    )
    board = xosc.StoryBoard(init, stop)
    story = xosc.Story(run.name)
    story.add_act(act)
    board.add_story(story)
    return board


def _header_properties(run: RecordedRun) -> xosc.Properties | None:
    known = run.outcome.properties()
    if not known:
        return None
    properties = xosc.Properties()
    for name, value in known.items():
        properties.add_property(f"troublemaker:{name}", value)
    return properties


def scenario_file(run: RecordedRun, *, road_file: str) -> bytes:
    """The run as an OpenSCENARIO 1.2 file (UTF-8 XML) whose road network is ``road_file``
    (a path relative to the scenario file).  ExportError for a parameter OpenSCENARIO cannot
    declare (its name is not an identifier, or its value not finite)."""
    frame = ExportFrame.of(run.site)
    entities = xosc.Entities()
    for p in run.participants:
        entities.add_scenario_object(p.id, _entity(p))
    description = (
        f"{run.scenario.name} ({run.scenario.key}), {run.method}: run {run.name} as recorded"
        + ("" if run.site is None else f" on {run.site.name}")
    )
    scenario = xosc.Scenario(
        description,
        AUTHOR,
        _parameters(run),
        entities,
        _storyboard(run, frame),
        xosc.RoadNetwork(roadfile=road_file),
        xosc.Catalog(),
        osc_minor_version=OSC_MINOR,
        creation_date=run.started_at,
        header_properties=_header_properties(run),
    )
    return to_xml(scenario.get_element())
