"""Driving back to a start pose after a run: along the participant's own route, one at a time
through each conflict area.

The safe path is the route the participant has just driven, in reverse gear (or forwards if
the goal lies ahead): it is known to be drivable and clear of the road edges, and it needs no
turning manoeuvre on a test track.  Two participants driving back can still meet where their
routes cross, so each conflict area (``world.SharedZone``) is held by one participant at a time:
a participant waits before the area until the other has left it.  Speed: at most
``DRIVE_BACK_SPEED_MPS``, braking at ``DRIVE_BACK_DECEL_MPS2`` to stop at the goal.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from sim.errors import CommandRejected
from sim.vehicle import Actuation
from sim.world import World
from solver.geometry import ReferencePath, wrap_angle
from solver.scenario import Pose
from solver.tracking import PathProjector, PidController, PidGains, StanleyController

if TYPE_CHECKING:
    from sim.participant import Participant

DRIVE_BACK_SPEED_MPS = 3.0
DRIVE_BACK_DECEL_MPS2 = 0.8
ARRIVED_M = 0.15
"""Distance along the path at which the goal counts as reached (m)."""
MAX_GOAL_OFFSET_M = 1.0
"""A goal farther than this from the route is not on it: drive-back refused (m)."""
MAX_GOAL_HEADING_RAD = 0.35
MAX_START_OFFSET_M = 2.5
_CREEP_MPS = 0.3
_REQUEST_AHEAD_M = 15.0
"""A zone is requested this far before its edge: more than the stopping distance at speed."""
_OVERRUN_M = 3.0
"""The drive-back path continues this far past the goal, so Stanley has a path to the end."""


class DriveBack:
    """One planned drive-back; ``actuation`` each step until ``arrived``."""

    def __init__(
        self,
        *,
        path: ReferencePath,
        s_start_m: float,
        end_m: float,
        backwards: bool,
        stanley: StanleyController,
        speed_mps: float,
        decel_max_mps2: float,
    ) -> None:
        self.path = path
        self.s_start_m = s_start_m
        """Route arc length at the start of ``path`` (m)."""
        self.end_m = end_m
        """Arc length along ``path`` of the goal (m)."""
        self.backwards = backwards
        self.stanley = stanley
        self.speed_mps = speed_mps
        self.projector = PathProjector(path)
        self.pid = PidController(
            PidGains(output_min_mps2=-decel_max_mps2, output_max_mps2=DRIVE_BACK_DECEL_MPS2)
        )
        self.detail = "driving back"
        self._remaining_m = end_m

    @classmethod
    def plan(cls, p: Participant, goal: Pose) -> DriveBack:
        """Raises CommandRejected when the goal or the participant is not on its route."""
        route = p.route
        s_goal, l_goal = (float(v) for v in route.to_frenet(goal.x_m, goal.y_m))
        heading = abs(float(wrap_angle(goal.yaw_rad - float(route.yaw_at(s_goal)))))
        if abs(l_goal) > MAX_GOAL_OFFSET_M or heading > MAX_GOAL_HEADING_RAD:
            raise CommandRejected(
                f"{p.pid}: the reset pose is {abs(l_goal):.1f} m / {heading:.2f} rad off its route;"
                " it can only drive back along its route: reset with place=true"
            )
        s_now, l_now = p.route_position()
        if abs(l_now) > MAX_START_OFFSET_M:
            raise CommandRejected(
                f"{p.pid} is {abs(l_now):.1f} m off its route and cannot drive back along it:"
                " reset with place=true"
            )
        backwards = s_now > s_goal
        direction = -1.0 if backwards else 1.0
        # From just behind the vehicle to a little past the goal, in the direction of travel.
        s_from = s_now - direction * 1.0
        s_to = s_goal + direction * _OVERRUN_M
        n = max(2, math.ceil(abs(s_to - s_from) / 0.25) + 1)
        xy = route.to_cartesian(np.linspace(s_from, s_to, n), np.zeros(n))
        speed = min(DRIVE_BACK_SPEED_MPS, p.params.reverse_speed_max_mps if backwards else 1e9)
        return cls(
            path=ReferencePath.from_points(xy),
            s_start_m=s_from,
            end_m=abs(s_goal - s_from),
            backwards=backwards,
            stanley=StanleyController(p.stanley.gains),
            speed_mps=speed,
            decel_max_mps2=p.params.decel_max_mps2,
        )

    def _route_s(self, u_m: float) -> float:
        return self.s_start_m + (-u_m if self.backwards else u_m)

    def actuation(self, p: Participant, dt_s: float, world: World) -> Actuation:
        st = p.state
        u, _ = self.projector.project(st.x_m, st.y_m)
        self._remaining_m = self.end_m - u
        stop_in = self._remaining_m
        self.detail = "driving back"
        s_route = self._route_s(u)
        front = p.params.length_m / 2
        for index, lo, hi in world.zones_of(p.pid):
            # Distance (along the travel direction) to the zone's near edge, and whether it
            # is already behind.
            if self.backwards:
                to_zone, passed = s_route - front - hi, s_route + front < lo
            else:
                to_zone, passed = lo - (s_route + front), s_route - front > hi
            goal_before_zone = self._remaining_m < to_zone
            if passed or goal_before_zone:
                world.release(index, p.pid)
                continue
            if to_zone > _REQUEST_AHEAD_M:
                continue  # ask for the zone only when about to need it
            blocker = world.request(index, p.pid)
            if blocker is not None:
                stop_in = min(stop_in, to_zone)
                self.detail = f"driving back; waiting for {blocker} to clear the conflict area"
        speed = abs(st.speed_mps)
        # Braking profile to the stopping point, planned a drive-lag early; while on it the
        # profile's deceleration is fed forward (the PID alone lags behind a ramp).
        planned = stop_in - speed * p.params.tau_accel_s
        v_cmd = min(self.speed_mps, math.sqrt(2 * DRIVE_BACK_DECEL_MPS2 * max(planned, 0.0)))
        a_ff = -DRIVE_BACK_DECEL_MPS2 if v_cmd < self.speed_mps else 0.0
        v_cmd = max(v_cmd, _CREEP_MPS)  # the last centimetres at a crawl, not a standstill
        steer = self.stanley.steer(
            self.path,
            x_m=st.x_m,
            y_m=st.y_m,
            yaw_rad=st.yaw_rad,
            speed_mps=speed,
            reverse=self.backwards,
        ).steer_rad
        if stop_in < ARRIVED_M / 2:
            self.pid.reset()
            return Actuation(-2 * DRIVE_BACK_DECEL_MPS2, steer, reverse=self.backwards)
        accel = self.pid.update(error=v_cmd - speed, dt_s=dt_s, feedforward=a_ff)
        return Actuation(accel, steer, reverse=self.backwards)

    def arrived(self, p: Participant) -> bool:
        return self._remaining_m < ARRIVED_M and p.at_rest
