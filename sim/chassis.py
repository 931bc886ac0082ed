"""The object target's motion chassis: tracks the cloud's time-stamped trajectories (paper Sec. IV).

Plant: the kinematic bicycle of ``sim.vehicle`` with the target's size from Table I (3.65 x
1.55 m) and a 2.3 m wheelbase.  Tracking: point k of the latest accepted TrajectoryMsg is due at
``t0 + k dt``; the reference is interpolated linearly in time.  Longitudinal: PID on speed with
the reference acceleration as feed-forward and a station (along-track) correction, because the
cloud's PET accuracy is a matter of *when* the target is where, not only how fast it goes.
Lateral: Stanley on the trajectory's polyline, whose points carry the plan's lateral offset
from the lane centre (docs/protocol.md), so the chassis follows that too.  Watchdog: while
running, no accepted trajectory for 300 ms (armed by ``start``) trips a controlled stop.

Chassis parameters (``TARGET_CHASSIS``).  The paper gives the size only; the rest are typical of
the low, electrically driven platforms that carry soft targets, argued rather than measured:

- ``accel_max 2.0 m/s^2``: torque-limited hub or axle motors on a ~1 t platform; enough to go
  from rest to 8 m/s in 4 s, more than the left-turn scenario asks (the paper's target cruises
  at 3 m/s).
- ``decel_max 4.0 m/s^2`` for planned braking (the planner's a_min) and ``decel_emergency
  6.0 m/s^2`` for an e-stop: small solid tyres under a shell reach roughly 0.6 g, below a car.
- ``jerk_max 4 m/s^3`` (drive-by-wire smoothing), ``jerk_emergency 15 m/s^3``: full brake
  pressure within ~0.4 s.
- ``tau_accel 0.3 s``: the vehicle-level response of drive + brakes to a CAN command at 100 Hz.
- ``steer_max 0.55 rad`` (31.5 deg, minimum radius 3.7 m), ``steer_rate 0.8 rad/s``,
  ``tau_steer 0.1 s``: a steer-by-wire front axle; the tightest turn here (radius 10.4 m) needs
  0.22 rad.
- ``speed_max 16.7 m/s`` (60 km/h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mqtt_bridge.protocol import ControlMsg, TrajectoryMsg
from sim.errors import CommandRejected
from sim.participant import Participant
from sim.vehicle import Actuation, VehicleParams
from sim.world import World
from solver.geometry import FloatArray, ReferencePath
from solver.scenario import Pose
from solver.tracking import PathProjector, PidController, PidGains, clip

TARGET_CHASSIS = VehicleParams(
    length_m=3.65,
    width_m=1.55,
    wheelbase_m=2.3,
    accel_max_mps2=2.0,
    decel_max_mps2=4.0,
    decel_emergency_mps2=6.0,
    jerk_max_mps3=4.0,
    jerk_emergency_mps3=15.0,
    steer_max_rad=0.55,
    steer_rate_max_radps=0.8,
    tau_accel_s=0.3,
    tau_steer_s=0.1,
    speed_max_mps=16.7,
)

WATCHDOG_TIMEOUT_S = 0.3
STOP_DECEL_MPS2 = 3.0
# Along-track correction: extra speed per metre behind the reference (1/s), and its cap (m/s).
STATION_GAIN_PER_S = 0.6
STATION_CORRECTION_MAX_MPS = 2.0
# Safety checks on an incoming trajectory.
MAX_START_OFFSET_M = 5.0
"""A trajectory whose point due now is farther than this from the chassis is refused."""
MAX_STALENESS_S = 0.5
"""A trajectory whose last point is older than this is refused (clock skew or a stale queue)."""
_MIN_PATH_LENGTH_M = 0.3


@dataclass(frozen=True)
class Reference:
    """The trajectory interpolated at one instant."""

    x_m: float
    y_m: float
    speed_mps: float
    accel_mps2: float
    s_m: float
    """Arc length of the reference point along the trajectory's polyline (m)."""


class ActiveTrajectory:
    """A validated TrajectoryMsg, prepared for interpolation in time and tracking in space."""

    def __init__(self, msg: TrajectoryMsg) -> None:
        pts = msg.points
        self.msg = msg
        self.t_s: FloatArray = msg.t0 + msg.dt_s * np.arange(len(pts), dtype=float)
        self.xy: FloatArray = np.array([[p.x_m, p.y_m] for p in pts], dtype=float)
        self.speed: FloatArray = np.array([p.speed_mps for p in pts], dtype=float)
        self.accel: FloatArray = np.array([p.accel_mps2 for p in pts], dtype=float)
        chord = np.linalg.norm(np.diff(self.xy, axis=0), axis=1)
        self.arc: FloatArray = np.r_[0.0, np.cumsum(chord)]
        self.path: ReferencePath | None = (
            ReferencePath.from_points(self.xy) if self.arc[-1] >= _MIN_PATH_LENGTH_M else None
        )
        self.projector = PathProjector(self.path) if self.path is not None else None

    @property
    def t_end_s(self) -> float:
        return float(self.t_s[-1])

    def at(self, t_s: float) -> Reference:
        """The reference at time t: clamped to the first point before t0, held at the last
        point (at rest) after the end."""
        if t_s >= self.t_end_s:
            x, y = self.xy[-1]
            return Reference(float(x), float(y), 0.0, 0.0, float(self.arc[-1]))
        x = float(np.interp(t_s, self.t_s, self.xy[:, 0]))
        y = float(np.interp(t_s, self.t_s, self.xy[:, 1]))
        return Reference(
            x_m=x,
            y_m=y,
            speed_mps=float(np.interp(t_s, self.t_s, self.speed)),
            accel_mps2=float(np.interp(t_s, self.t_s, self.accel)),
            s_m=float(np.interp(t_s, self.t_s, self.arc)),
        )


class ObjectTarget(Participant):
    """An object target: runs the cloud's trajectories, guarded by a watchdog."""

    role = "object target"

    def __init__(
        self,
        *,
        pid: str,
        route: ReferencePath,
        start_pose: Pose,
        params: VehicleParams = TARGET_CHASSIS,
        watchdog_timeout_s: float = WATCHDOG_TIMEOUT_S,
    ) -> None:
        super().__init__(
            pid=pid,
            params=params,
            route=route,
            start_pose=start_pose,
            stop_decel_mps2=STOP_DECEL_MPS2,
        )
        self.watchdog_timeout_s = watchdog_timeout_s
        self.pid_speed = PidController(
            PidGains(output_min_mps2=-params.decel_max_mps2, output_max_mps2=params.accel_max_mps2)
        )
        self.trajectory: ActiveTrajectory | None = None
        self._last_valid_s = 0.0

    def _on_start(self, msg: ControlMsg, now_s: float) -> None:
        self.trajectory = None
        self.pid_speed.reset()
        self._last_valid_s = now_s  # the watchdog is armed by start

    def _on_reset_begin(self) -> None:
        self.trajectory = None

    def on_trajectory(self, msg: TrajectoryMsg, now_s: float) -> str | None:
        if self.mode != "running":
            raise CommandRejected(
                f"{self.pid} takes trajectories only while running (now {self.mode})"
            )
        if msg.run_id is not None and self.run_id is not None and msg.run_id != self.run_id:
            raise CommandRejected(
                f"trajectory for run {msg.run_id}, but {self.pid} runs run {self.run_id}"
            )
        t_end = msg.t0 + msg.dt_s * (len(msg.points) - 1)
        if t_end < now_s - MAX_STALENESS_S:
            raise CommandRejected(
                f"trajectory ended {now_s - t_end:.2f} s ago (clock skew or a stale queue?)"
            )
        if self.trajectory is not None and msg.t0 < self.trajectory.msg.t0:
            raise CommandRejected(
                f"trajectory t0 {msg.t0:.3f} is older than the one in use "
                f"({self.trajectory.msg.t0:.3f}): out of order"
            )
        candidate = ActiveTrajectory(msg)
        ref = candidate.at(now_s)
        offset = math.hypot(ref.x_m - self.state.x_m, ref.y_m - self.state.y_m)
        if offset > MAX_START_OFFSET_M:
            raise CommandRejected(
                f"trajectory is {offset:.1f} m from {self.pid} now (limit {MAX_START_OFFSET_M} m)"
            )
        self.trajectory = candidate
        self._last_valid_s = now_s
        return None

    def _stop_reference(self) -> ReferencePath:
        if self.trajectory is not None and self.trajectory.path is not None:
            return self.trajectory.path
        return self.route

    def _drive(self, now_s: float, dt_s: float, world: World) -> Actuation:
        if now_s - self._last_valid_s > self.watchdog_timeout_s:
            self.mode, self.watchdog = "stopping", "tripped"
            what = "no trajectory since start" if self.trajectory is None else "no valid trajectory"
            self.detail = (
                f"{self.pid}: {what} for {1000 * self.watchdog_timeout_s:.0f} ms while running;"
                " controlled stop"
            )
            return self._actuation(now_s, dt_s, world)
        traj = self.trajectory
        if traj is None:
            return self._hold()
        ref = traj.at(now_s)
        st = self.state
        steer = st.steer_rad
        s_own = ref.s_m
        if traj.path is not None and traj.projector is not None:
            steer = self.stanley.steer(
                traj.path, x_m=st.x_m, y_m=st.y_m, yaw_rad=st.yaw_rad, speed_mps=st.speed_mps
            ).steer_rad
            s_own, _ = traj.projector.project(st.x_m, st.y_m)
        correction = clip(
            STATION_GAIN_PER_S * (ref.s_m - s_own),
            -STATION_CORRECTION_MAX_MPS,
            STATION_CORRECTION_MAX_MPS,
        )
        v_cmd = max(0.0, ref.speed_mps + correction)
        if v_cmd < 0.05 and self.at_rest:
            self.pid_speed.reset()
            return self._hold()
        # Feed-forward previewed by the drive's lag, so the applied acceleration, not the
        # command, lines up with the reference (no overshoot at the end of a ramp).
        a_ff = traj.at(now_s + self.params.tau_accel_s).accel_mps2
        accel = self.pid_speed.update(error=v_cmd - st.speed_mps, dt_s=dt_s, feedforward=a_ff)
        return Actuation(accel, steer)
