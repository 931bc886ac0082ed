"""The one trajectory type: its sampling, its points on the map with the lateral offset applied,
the shifted fallback, and the speed profile on the lane centre."""

from __future__ import annotations

import numpy as np
import pytest

from solver.geometry import ReferencePath
from solver.trajectory import Trajectory, TrajectoryError, speed_profile

EAST = ReferencePath.from_points(np.array([[0.0, 0.0], [100.0, 0.0]]))
_ANGLES = np.linspace(0.0, np.pi / 2, 200)
ARC = ReferencePath.from_points(
    np.column_stack([20.0 * np.sin(_ANGLES), 20.0 - 20.0 * np.cos(_ANGLES)])
)
"""A left turn of radius 20 m, starting east at the origin."""


def _along(path_s0: float, v: float, l: np.ndarray, dt: float = 0.1) -> Trajectory:
    n = len(l)
    return Trajectory(
        t0_s=5.0,
        dt_s=dt,
        s=path_s0 + v * dt * np.arange(n),
        l=l,
        v=np.full(n, v),
        a=np.zeros(n),
    )


def test_points_are_due_every_dt_from_t0_and_read_only() -> None:
    traj = _along(0.0, 2.0, np.zeros(4))
    assert traj.t == pytest.approx([5.0, 5.1, 5.2, 5.3])
    assert (traj.t0_s, traj.dt_s) == (5.0, 0.1)
    with pytest.raises(ValueError):
        traj.l[0] = 1.0
    with pytest.raises(TrajectoryError, match="l has 3 points, s 4"):
        Trajectory(t0_s=0.0, dt_s=0.1, s=np.zeros(4), l=np.zeros(3), v=np.zeros(4), a=np.zeros(4))


def test_on_the_path_the_points_are_the_paths() -> None:
    traj = _along(3.0, 2.0, np.zeros(10))
    x, y, yaw = traj.cartesian(ARC)
    assert np.allclose(np.column_stack([x, y]), ARC.point_at(traj.s))
    assert np.allclose(yaw, ARC.yaw_at(traj.s))


def test_a_lateral_offset_moves_the_points_to_the_left_of_the_path() -> None:
    traj = _along(3.0, 2.0, np.full(10, 0.4))
    x, y, yaw = traj.cartesian(EAST)
    assert np.allclose(y, 0.4) and np.allclose(x, traj.s)
    assert np.allclose(yaw, 0.0)  # a constant offset: parallel to the path
    # On a curve too: the points project back onto the path at (s, l).
    x, y, _ = _along(3.0, 2.0, np.full(10, -0.3)).cartesian(ARC)
    s, l = ARC.to_frenet(x, y)
    assert np.allclose(s, traj.s, atol=5e-3) and np.allclose(l, -0.3, atol=1e-3)


def test_the_heading_turns_with_the_drift_across_the_path() -> None:
    # Back from 0.4 m left to the centre at 0.1 m/s across, 2 m/s along: heading atan(-0.05).
    traj = _along(3.0, 2.0, 0.4 - 0.1 * 0.1 * np.arange(10))
    _, _, yaw = traj.cartesian(EAST)
    assert np.allclose(yaw, np.arctan2(-0.1, 2.0))
    # At a standstill a chassis cannot turn towards an offset: the heading stays the path's.
    standing = _along(3.0, 0.0, 0.4 - 0.01 * np.arange(10))
    assert np.allclose(standing.cartesian(EAST)[2], 0.0)


def test_shifted_keeps_the_sampling_and_holds_the_last_offset() -> None:
    traj = _along(0.0, 2.0, np.linspace(0.4, 0.1, 10))
    later = traj.shifted(5.3)
    assert later.t0_s == 5.3 and later.dt_s == traj.dt_s and len(later.t) == 10
    assert later.l[:7] == pytest.approx(traj.l[3:])
    assert later.l[7:] == pytest.approx(0.1)
    assert later.s[0] == pytest.approx(traj.s[3]) and np.all(np.diff(later.v) <= 0.0)


def test_the_speed_profile_runs_on_the_lane_centre() -> None:
    traj = speed_profile(
        t0_s=2.0,
        s0_m=10.0,
        v0_mps=0.0,
        v_goal_mps=3.0,
        accel_max_mps2=1.5,
        decel_max_mps2=3.0,
        dt_s=0.1,
        steps=31,
    )
    assert traj.t0_s == 2.0 and traj.dt_s == 0.1 and np.all(traj.l == 0.0)
    assert traj.v[-1] == pytest.approx(3.0) and traj.a[0] == pytest.approx(1.5)
