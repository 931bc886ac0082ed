"""Kinematic bicycle with first-order actuators and limits: the plant of every simulated vehicle.

The reference point is the geometric centre (what StateMsg reports), with the axles symmetric
about it, so the slip angle at the centre is beta = atan(tan(delta) / 2) (Rajamani, *Vehicle
Dynamics and Control*, 2nd ed., Sec. 2.2, with l_r = L/2).  At the speeds of these tests
(< 15 m/s) and lateral accelerations below 3 m/s^2 a kinematic model is adequate: tyre slip
angles stay well under a degree.

Actuators: the acceleration and the steering angle follow their commands with first-order lags
(time constants ``tau_accel_s``, ``tau_steer_s``) and are rate-limited (jerk, steering rate) and
range-limited.  Speed never changes sign by itself: braking stops at zero; reverse is a gear
the caller selects (``reverse=True``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from solver.tracking import clip


class VehicleError(ValueError):
    """Vehicle parameters that cannot describe a vehicle."""


@dataclass(frozen=True)
class VehicleParams:
    length_m: float
    width_m: float
    wheelbase_m: float
    accel_max_mps2: float
    """Largest traction acceleration (m/s^2)."""
    decel_max_mps2: float
    """Largest braking deceleration the controllers may ask for (positive, m/s^2)."""
    decel_emergency_mps2: float
    """Deceleration of an emergency stop (positive, m/s^2); >= decel_max."""
    jerk_max_mps3: float
    """Rate limit of the acceleration in normal driving (m/s^3)."""
    jerk_emergency_mps3: float
    """Rate limit while emergency braking: brake pressure build-up, not comfort (m/s^3)."""
    steer_max_rad: float
    steer_rate_max_radps: float
    tau_accel_s: float
    tau_steer_s: float
    speed_max_mps: float
    reverse_speed_max_mps: float = 2.0

    def __post_init__(self) -> None:
        positive = (
            self.length_m,
            self.width_m,
            self.wheelbase_m,
            self.accel_max_mps2,
            self.decel_max_mps2,
            self.jerk_max_mps3,
            self.jerk_emergency_mps3,
            self.steer_max_rad,
            self.steer_rate_max_radps,
            self.tau_accel_s,
            self.tau_steer_s,
            self.speed_max_mps,
        )
        if min(positive) <= 0.0:
            raise VehicleError("vehicle dimensions, limits and time constants must be positive")
        if self.wheelbase_m >= self.length_m:
            raise VehicleError(f"wheelbase {self.wheelbase_m} m must be shorter than the vehicle")
        if self.decel_emergency_mps2 < self.decel_max_mps2:
            raise VehicleError("emergency deceleration must be at least the normal maximum")

    @property
    def min_turn_radius_m(self) -> float:
        return self.wheelbase_m / math.tan(self.steer_max_rad)


@dataclass(frozen=True)
class VehicleState:
    """Pose at the geometric centre and the actuator states."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float = 0.0
    """Signed speed along the body (m/s); negative when reversing."""
    accel_mps2: float = 0.0
    """Longitudinal acceleration actually applied (m/s^2)."""
    steer_rad: float = 0.0

    def at_rest(self) -> VehicleState:
        return replace(self, speed_mps=0.0, accel_mps2=0.0)


@dataclass(frozen=True)
class Actuation:
    """What a controller asks of the vehicle for one step."""

    accel_mps2: float
    steer_rad: float
    emergency: bool = False
    reverse: bool = False


_MAX_SUBSTEP_S = 0.01


def step(
    params: VehicleParams,
    state: VehicleState,
    *,
    accel_cmd_mps2: float,
    steer_cmd_rad: float,
    dt_s: float,
    emergency: bool = False,
    reverse: bool = False,
) -> VehicleState:
    """Advance the vehicle by ``dt_s`` (integrated in sub-steps of at most 10 ms).

    ``accel_cmd_mps2`` is along the direction of travel of the selected gear: positive speeds
    the vehicle up, negative brakes it (towards zero, never through it).
    """
    n = max(1, math.ceil(dt_s / _MAX_SUBSTEP_S - 1e-9))
    h = dt_s / n
    decel_limit = params.decel_emergency_mps2 if emergency else params.decel_max_mps2
    jerk = params.jerk_emergency_mps3 if emergency else params.jerk_max_mps3
    v_limit = params.reverse_speed_max_mps if reverse else params.speed_max_mps
    a_cmd = clip(accel_cmd_mps2, -decel_limit, params.accel_max_mps2)
    d_cmd = clip(steer_cmd_rad, -params.steer_max_rad, params.steer_max_rad)
    x, y, yaw = state.x_m, state.y_m, state.yaw_rad
    sign = -1.0 if reverse else 1.0
    # Speed magnitude in the selected gear.  Gears change at rest: a speed of the other sign
    # (a caller that switched gear while rolling) counts as rest.
    v = max(state.speed_mps * sign, 0.0)
    a = state.accel_mps2 * sign
    delta = state.steer_rad
    for _ in range(n):
        a_dot = clip((a_cmd - a) / params.tau_accel_s, -jerk, jerk)
        a += a_dot * h
        d_dot = (d_cmd - delta) / params.tau_steer_s
        d_dot = clip(d_dot, -params.steer_rate_max_radps, params.steer_rate_max_radps)
        delta += d_dot * h
        v_new = min(v + a * h, v_limit)
        if v_new <= 0.0:
            # Brakes hold the vehicle at rest; they do not push it backwards.
            v_new, a = 0.0, max(a, 0.0)
        v_mid = 0.5 * (v + v_new) * sign
        beta = math.atan(0.5 * math.tan(delta))
        x += v_mid * math.cos(yaw + beta) * h
        y += v_mid * math.sin(yaw + beta) * h
        yaw += v_mid * math.cos(beta) * math.tan(delta) / params.wheelbase_m * h
        v = v_new
    return VehicleState(
        x_m=x, y_m=y, yaw_rad=yaw, speed_mps=v * sign, accel_mps2=a * sign, steer_rad=delta
    )
