"""Trajectories along a reference path: a speed profile turned into time-stamped points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.geometry import FloatArray, ReferencePath


@dataclass(frozen=True)
class PathTrajectory:
    """Points k = 0..n-1 due at ``t0_s + k * dt_s`` along a path (s in m on that path)."""

    t0_s: float
    dt_s: float
    s_m: FloatArray
    speed_mps: FloatArray
    accel_mps2: FloatArray

    def cartesian(self, path: ReferencePath) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(x, y, yaw) of every point."""
        xy = path.to_cartesian(self.s_m, np.zeros_like(self.s_m))
        return xy[:, 0], xy[:, 1], np.asarray(path.yaw_at(self.s_m))


def speed_profile(
    *,
    t0_s: float,
    s0_m: float,
    v0_mps: float,
    v_goal_mps: float,
    accel_max_mps2: float,
    decel_max_mps2: float,
    dt_s: float,
    steps: int,
) -> PathTrajectory:
    """Reach ``v_goal_mps`` from ``v0_mps`` at bounded acceleration, then hold it."""
    if steps < 1 or dt_s <= 0.0:
        raise ValueError("a trajectory needs at least one step of positive length")
    s = np.empty(steps)
    v = np.empty(steps)
    a = np.empty(steps)
    s_k, v_k = s0_m, max(v0_mps, 0.0)
    for k in range(steps):
        a_k = float(np.clip((v_goal_mps - v_k) / dt_s, -decel_max_mps2, accel_max_mps2))
        s[k], v[k], a[k] = s_k, v_k, a_k
        v_next = max(v_k + a_k * dt_s, 0.0)
        s_k += 0.5 * (v_k + v_next) * dt_s
        v_k = v_next
    return PathTrajectory(t0_s=t0_s, dt_s=dt_s, s_m=s, speed_mps=v, accel_mps2=a)
