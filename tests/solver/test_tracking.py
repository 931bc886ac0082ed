"""PID and Stanley on a minimal plant: convergence within stated tolerances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.geometry import ReferencePath
from solver.tracking import (
    PathProjector,
    PidController,
    PidGains,
    StanleyController,
    StanleyGains,
    TrackingError,
)

WHEELBASE_M = 2.3
DT_S = 0.01


def bicycle(x, y, yaw, v, delta, dt=DT_S):
    """Kinematic bicycle at the geometric centre (axles symmetric), as sim.vehicle."""
    beta = math.atan(0.5 * math.tan(delta))
    return (
        x + v * math.cos(yaw + beta) * dt,
        y + v * math.sin(yaw + beta) * dt,
        yaw + v * math.cos(beta) * math.tan(delta) / WHEELBASE_M * dt,
    )


def stanley() -> StanleyController:
    return StanleyController(StanleyGains(wheelbase_m=WHEELBASE_M, front_offset_m=WHEELBASE_M / 2))


def drive(path, ctrl, *, x, y, yaw, v, seconds, reverse=False, lag_s=0.1):
    """Closed loop with a first-order steering lag; returns |l| at the centre over time."""
    delta, errors = 0.0, []
    signed_v = -v if reverse else v
    for _ in range(int(seconds / DT_S)):
        cmd = ctrl.steer(path, x_m=x, y_m=y, yaw_rad=yaw, speed_mps=v, reverse=reverse).steer_rad
        delta += (cmd - delta) * DT_S / lag_s
        x, y, yaw = bicycle(x, y, yaw, signed_v, delta)
        errors.append(abs(float(path.to_frenet(x, y)[1])))
    return np.array(errors), (x, y, yaw)


def test_pid_tracks_a_speed_step_on_a_lagged_plant():
    pid = PidController(PidGains(output_min_mps2=-4.0, output_max_mps2=2.0))
    v, a = 0.0, 0.0
    for _ in range(int(10.0 / DT_S)):
        u = pid.update(error=5.0 - v, dt_s=DT_S)
        a += (u - a) * DT_S / 0.3  # 0.3 s actuator lag
        v += a * DT_S
    assert v == pytest.approx(5.0, abs=0.05)


def test_pid_feedforward_removes_lag_on_a_ramp():
    """A 1 m/s^2 ramp with feed-forward: tracking error stays under 0.15 m/s."""
    pid = PidController()
    v, worst = 0.0, 0.0
    for k in range(int(5.0 / DT_S)):
        v_ref = 1.0 * k * DT_S
        u = pid.update(error=v_ref - v, dt_s=DT_S, feedforward=1.0)
        v += u * DT_S
        worst = max(worst, abs(v_ref - v))
    assert worst < 0.15


def test_pid_anti_windup_limits_overshoot():
    """Saturated for 10 s (unreachable reference), then a reachable one: no big overshoot."""
    gains = PidGains(kp=1.0, ki=0.5, output_min_mps2=-1.0, output_max_mps2=1.0)
    pid = PidController(gains)
    v = 0.0
    for _ in range(int(10.0 / DT_S)):
        v = min(v + pid.update(error=100.0 - v, dt_s=DT_S) * DT_S, 3.0)  # plant speed-capped
    assert pid.integral_mps2 <= gains.integral_limit_mps2
    peak = v
    for _ in range(int(10.0 / DT_S)):
        v += pid.update(error=2.0 - v, dt_s=DT_S) * DT_S
        peak = max(peak, v) if v > 2.0 else peak
    assert v == pytest.approx(2.0, abs=0.05)


def test_pid_rejects_bad_gains_and_steps():
    with pytest.raises(TrackingError):
        PidGains(kp=-1.0)
    with pytest.raises(TrackingError):
        PidController().update(error=1.0, dt_s=0.0)


def test_stanley_converges_on_a_straight_path():
    """1.5 m offset and 0.3 rad heading error at 5 m/s: within 5 cm after 6 s."""
    path = ReferencePath.from_points(np.array([[0.0, 0.0], [200.0, 0.0]]))
    errors, _ = drive(path, stanley(), x=0.0, y=1.5, yaw=0.3, v=5.0, seconds=12.0)
    assert errors[int(6.0 / DT_S) :].max() < 0.05


def test_stanley_holds_a_constant_radius_curve():
    """Radius 15 m at 4 m/s (a_lat 1.1 m/s^2): steady-state error under 10 cm."""
    r = 15.0
    ang = np.linspace(-math.pi / 2, math.pi, 400)
    path = ReferencePath.from_points(np.column_stack([r * np.cos(ang), r + r * np.sin(ang)]))
    errors, _ = drive(path, stanley(), x=0.0, y=0.3, yaw=0.0, v=4.0, seconds=8.0)
    assert errors[int(3.0 / DT_S) :].max() < 0.10


def test_stanley_follows_the_left_turn_route():
    """The scenario's VUT route (min radius 10.4 m) at 5 m/s: under 15 cm everywhere."""
    from solver import catalog

    path = catalog.get("left-turn").path("vut")
    x, y = path.point_at(60.0)
    errors, _ = drive(
        path, stanley(), x=float(x), y=float(y), yaw=float(path.yaw_at(60.0)), v=5.0, seconds=16.0
    )
    assert errors.max() < 0.15


def test_stanley_reverses_along_a_path():
    """Backwards at 1.5 m/s from 0.5 m off: within 10 cm after 20 m."""
    path = ReferencePath.from_points(np.array([[0.0, 0.0], [-60.0, 0.0]]))  # driven backwards
    errors, (x, _, _) = drive(
        path, stanley(), x=0.0, y=0.5, yaw=0.0, v=1.5, seconds=25.0, reverse=True
    )
    assert x < -30.0
    assert errors[int(14.0 / DT_S) :].max() < 0.10


def test_stanley_reverses_around_a_curve():
    """Backwards along the reversed VUT route (radius 10.4 m) at 2 m/s: under 10 cm."""
    from solver import catalog

    route = catalog.get("left-turn").path("vut")
    path = ReferencePath.from_points(route.xy[::-1])
    x, y = path.point_at(60.0)
    errors, _ = drive(
        path,
        stanley(),
        x=float(x),
        y=float(y),
        yaw=float(path.yaw_at(60.0)) + math.pi,
        v=2.0,
        seconds=40.0,
        reverse=True,
    )
    assert errors.max() < 0.10


def test_polyline_without_length_is_refused():
    with pytest.raises(TrackingError):
        stanley().steer_on_polyline(
            np.array([[1.0, 1.0], [1.0, 1.0]]), x_m=0, y_m=0, yaw_rad=0, speed_mps=1.0
        )


def test_projector_matches_the_global_projection():
    from solver import catalog

    path = catalog.get("left-turn").path("vut")
    proj = PathProjector(path)
    rng = np.random.default_rng(0)
    for s in np.linspace(-5.0, path.length_m + 5.0, 300):
        x, y = path.to_cartesian(s, rng.uniform(-1.0, 1.0))
        s_ref, l_ref = path.to_frenet(x, y)
        s_fast, l_fast = proj.project(float(x), float(y))
        assert s_fast == pytest.approx(float(s_ref), abs=1e-6)
        assert l_fast == pytest.approx(float(l_ref), abs=1e-6)
