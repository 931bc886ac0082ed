"""The bicycle plant: actuator limits and lags hold, brakes stop at zero."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import vehicle
from sim.chassis import TARGET_CHASSIS
from sim.vehicle import VehicleError, VehicleParams, VehicleState

P = TARGET_CHASSIS


def run(state, seconds, **cmd):
    out = [state]
    for _ in range(int(seconds / 0.01)):
        out.append(vehicle.step(P, out[-1], dt_s=0.01, **cmd))
    return out


def test_acceleration_and_jerk_limits():
    states = run(VehicleState(0, 0, 0), 5.0, accel_cmd_mps2=10.0, steer_cmd_rad=0.0)
    a = np.array([s.accel_mps2 for s in states])
    assert a.max() <= P.accel_max_mps2 + 1e-9
    assert (np.diff(a) / 0.01).max() <= P.jerk_max_mps3 + 1e-6
    assert states[-1].speed_mps > 5.0


def test_braking_stops_at_zero_and_holds():
    states = run(VehicleState(0, 0, 0, speed_mps=5.0), 4.0, accel_cmd_mps2=-10.0, steer_cmd_rad=0.0)
    v = np.array([s.speed_mps for s in states])
    assert v.min() == 0.0 and states[-1].speed_mps == 0.0 and states[-1].accel_mps2 == 0.0
    assert min(s.accel_mps2 for s in states) >= -P.decel_max_mps2 - 1e-9


def test_emergency_braking_is_harder_and_faster():
    normal = run(VehicleState(0, 0, 0, speed_mps=8.0), 1.0, accel_cmd_mps2=-20.0, steer_cmd_rad=0.0)
    hard = run(
        VehicleState(0, 0, 0, speed_mps=8.0),
        1.0,
        accel_cmd_mps2=-20.0,
        steer_cmd_rad=0.0,
        emergency=True,
    )
    assert hard[-1].speed_mps < normal[-1].speed_mps
    # within the first-order lag of the emergency limit after a second, never beyond it
    assert -P.decel_emergency_mps2 - 1e-9 <= min(s.accel_mps2 for s in hard) < -5.5


def test_steering_rate_and_angle_limits_and_turn_radius():
    states = run(VehicleState(0, 0, 0, speed_mps=3.0), 6.0, accel_cmd_mps2=0.0, steer_cmd_rad=1.0)
    d = np.array([s.steer_rad for s in states])
    assert d.max() <= P.steer_max_rad + 1e-9
    assert (np.diff(d) / 0.01).max() <= P.steer_rate_max_radps + 1e-6
    # at full lock the yaw rate is v cos(beta) tan(delta) / L
    s = states[-1]
    beta = math.atan(0.5 * math.tan(P.steer_max_rad))
    yaw_rate = (states[-1].yaw_rad - states[-2].yaw_rad) / 0.01
    assert yaw_rate == pytest.approx(
        s.speed_mps * math.cos(beta) * math.tan(s.steer_rad) / 2.3, rel=1e-3
    )


def test_reverse_gear_moves_backwards_at_limited_speed():
    states = run(VehicleState(0, 0, 0), 6.0, accel_cmd_mps2=2.0, steer_cmd_rad=0.0, reverse=True)
    assert states[-1].speed_mps == pytest.approx(-P.reverse_speed_max_mps)
    assert states[-1].x_m < -5.0


def test_implausible_parameters_are_refused():
    with pytest.raises(VehicleError):
        VehicleParams(**{**P.__dict__, "wheelbase_m": 5.0})
    with pytest.raises(VehicleError):
        VehicleParams(**{**P.__dict__, "decel_emergency_mps2": 1.0})
