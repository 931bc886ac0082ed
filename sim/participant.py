"""What every simulated participant shares: its mode machine, commands, stops and resets.

Modes (protocol v1 ``StatusMsg.mode``) and the commands that move between them::

    ready --start--> running --stop--> stopping --(at rest)--> stopped
      ^                 |  \\--estop--> estopped (maximum braking; latched)
      |                 \\--watchdog (target)--> stopping, watchdog="tripped"
      \\----(at pose)---- resetting <--reset-- stopped | estopped | ready

A command that does not fit the current mode is rejected (``CommandRejected``) and changes
nothing.  ``stop`` and ``estop`` are accepted in every mode: a safety command must never be
refused (``stop`` in ``ready`` makes it ``stopped``: it needs a reset before the next start).
``reset`` places the vehicle at the pose (``place``, or the field's ``place_on_reset``) or
drives it back there along its route (``sim.reset``).  Subclasses supply the driving in
``running`` (``_drive``) and the lateral reference used while stopping (``_stop_reference``).
"""

from __future__ import annotations

from typing import Literal

from mqtt_bridge.participant import Status
from mqtt_bridge.protocol import ControlMsg, Mode, TrajectoryMsg
from sim import vehicle
from sim.errors import CommandRejected
from sim.reset import DriveBack
from sim.vehicle import Actuation, VehicleParams, VehicleState
from sim.world import World
from solver.geometry import ReferencePath
from solver.scenario import Pose
from solver.tracking import PathProjector, StanleyController, StanleyGains

AT_REST_MPS = 0.05
_HOLD_BRAKE_MPS2 = 1.0
# A controlled stop fades its deceleration as the speed drops (a = -min(b, 0.3 + 1.5 v)), so
# the vehicle comes to rest without the jerk spike of releasing full braking at v = 0.
_STOP_FADE_PER_S = 1.5
_STOP_FADE_FLOOR_MPS2 = 0.3


class Participant:
    """One simulated vehicle: its plant, mode, and the commands it accepts."""

    role = "participant"

    def __init__(
        self,
        *,
        pid: str,
        params: VehicleParams,
        route: ReferencePath,
        start_pose: Pose,
        stop_decel_mps2: float,
    ) -> None:
        self.pid = pid
        self.params = params
        self.route = route
        self.start_pose = start_pose
        self.stop_decel_mps2 = stop_decel_mps2
        self.stanley = StanleyController(
            StanleyGains(
                wheelbase_m=params.wheelbase_m,
                front_offset_m=params.wheelbase_m / 2,
                steer_max_rad=params.steer_max_rad,
            )
        )
        self.state = VehicleState(start_pose.x_m, start_pose.y_m, start_pose.yaw_rad)
        self.mode: Mode = "ready"
        self.watchdog: Literal["ok", "tripped"] = "ok"
        self.detail: str | None = None
        self.run_id: int | None = None
        self._reset_goal: Pose | None = None
        self.drive_back: DriveBack | None = None
        self.route_projector = PathProjector(route)

    # -- status ----------------------------------------------------------------------------
    def route_position(self) -> tuple[float, float]:
        """(s, l) of the geometric centre on the participant's own route (m)."""
        return self.route_projector.project(self.state.x_m, self.state.y_m)

    @property
    def at_rest(self) -> bool:
        return abs(self.state.speed_mps) < AT_REST_MPS

    def status(self) -> Status:
        return Status(
            mode=self.mode, ready=self.mode == "ready", watchdog=self.watchdog, detail=self.detail
        )

    # -- commands --------------------------------------------------------------------------
    def on_control(self, msg: ControlMsg, now_s: float, *, place_default: bool) -> str | None:
        """Apply a control command; returns a detail for the ack or raises CommandRejected."""
        if msg.action == "estop":
            self.mode, self.detail = "estopped", "e-stop: maximum braking"
            self.drive_back = None
            return None
        if msg.action == "stop":
            if self.mode == "estopped":
                return "already e-stopped; stop does not release an e-stop"
            if self.mode == "stopped":
                return "already stopped"
            self.mode, self.detail = "stopping", "controlled stop"
            self.drive_back = None
            return None
        if msg.action == "reset":
            return self._on_reset(msg, place_default=place_default)
        # start
        if self.mode != "ready":
            hint = {
                "resetting": "wait until it reports ready",
                "running": "it is already running",
                "stopping": "wait until it has stopped, then reset it",
            }.get(self.mode, "reset it to its start pose first")
            raise CommandRejected(f"{self.pid} cannot start while {self.mode}: {hint}")
        self.mode, self.detail, self.watchdog = "running", None, "ok"
        self.run_id = msg.run_id
        self._on_start(msg, now_s)
        return None

    def _on_reset(self, msg: ControlMsg, *, place_default: bool) -> str | None:
        if self.mode in ("running", "stopping") or not self.at_rest:
            raise CommandRejected(
                f"{self.pid} cannot reset while {self.mode} at {abs(self.state.speed_mps):.1f} m/s:"
                " stop it first and reset once it is at rest"
            )
        pose = msg.pose
        goal = Pose(pose.x_m, pose.y_m, pose.yaw_rad) if pose is not None else self.start_pose
        place = msg.place or place_default
        # Plan the drive-back now, so a pose it cannot drive to is refused in the ack.
        drive_back = None if place else DriveBack.plan(self, goal)
        self._reset_goal, self.drive_back = goal, drive_back
        self.mode, self.watchdog, self.run_id = "resetting", "ok", None
        self.detail = "placing at the start pose" if place else "driving back"
        self._on_reset_begin()
        return None

    def on_trajectory(self, msg: TrajectoryMsg, now_s: float) -> str | None:
        raise CommandRejected(f"{self.pid} is a {self.role}: it does not take trajectories")

    # -- hooks -----------------------------------------------------------------------------
    def _on_start(self, msg: ControlMsg, now_s: float) -> None:
        """Called when ``start`` is accepted."""

    def _on_reset_begin(self) -> None:
        """Called when a reset is accepted (forget run state)."""

    def _drive(self, now_s: float, dt_s: float, world: World) -> Actuation:
        raise NotImplementedError

    def _stop_reference(self) -> ReferencePath:
        """The path to keep tracking laterally while braking."""
        return self.route

    # -- stepping --------------------------------------------------------------------------
    def step(self, now_s: float, dt_s: float, world: World) -> None:
        """Advance by ``dt_s``; ``now_s`` is the time at the start of the step."""
        act = self._actuation(now_s, dt_s, world)
        self.state = vehicle.step(
            self.params,
            self.state,
            accel_cmd_mps2=act.accel_mps2,
            steer_cmd_rad=act.steer_rad,
            dt_s=dt_s,
            emergency=act.emergency,
            reverse=act.reverse,
        )
        if self.mode == "stopping" and self.at_rest:
            self.mode = "stopped"
            self.state = self.state.at_rest()

    def _actuation(self, now_s: float, dt_s: float, world: World) -> Actuation:
        if self.mode == "running":
            return self._drive(now_s, dt_s, world)
        if self.mode == "stopping":
            v = abs(self.state.speed_mps)
            decel = min(self.stop_decel_mps2, _STOP_FADE_FLOOR_MPS2 + _STOP_FADE_PER_S * v)
            return Actuation(-decel, self._track(self._stop_reference()), reverse=self._reversing)
        if self.mode == "estopped":
            return Actuation(
                -self.params.decel_emergency_mps2,
                self.state.steer_rad,
                emergency=True,
                reverse=self._reversing,
            )
        if self.mode == "resetting":
            return self._reset_step(dt_s, world)
        return self._hold()

    @property
    def _reversing(self) -> bool:
        return self.state.speed_mps < 0.0

    def _hold(self) -> Actuation:
        return Actuation(-_HOLD_BRAKE_MPS2, self.state.steer_rad, reverse=self._reversing)

    def _track(self, path: ReferencePath) -> float:
        s = self.state
        if self._reversing:
            return self.state.steer_rad
        return self.stanley.steer(
            path, x_m=s.x_m, y_m=s.y_m, yaw_rad=s.yaw_rad, speed_mps=s.speed_mps
        ).steer_rad

    def _reset_step(self, dt_s: float, world: World) -> Actuation:
        if self.drive_back is None:
            self.place(self._reset_goal or self.start_pose)
            return self._hold()
        act = self.drive_back.actuation(self, dt_s, world)
        self.detail = self.drive_back.detail
        if self.drive_back.arrived(self):
            world.release_all(self.pid)
            self.place_done()
        return act

    def place(self, pose: Pose) -> None:
        """Teleport to ``pose`` at rest and report ready."""
        self.state = VehicleState(pose.x_m, pose.y_m, pose.yaw_rad)
        self.place_done()

    def place_done(self) -> None:
        """At the goal: at rest, ready."""
        self.state = self.state.at_rest()
        self.mode, self.detail = "ready", None
        self._reset_goal, self.drive_back = None, None
