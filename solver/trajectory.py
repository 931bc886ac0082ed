"""The one trajectory type: what the cloud plans for a target and sends it, in the target's Frenet
frame on its reference path; its validation against the target's limits; and the speed profile
that the baseline and the standoff send (on the lane centre)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from solver.geometry import FloatArray, ReferencePath

MOVING_MPS = 0.1
"""Below this speed along the path a point's heading is the path's: a chassis at a standstill
cannot turn towards a lateral offset (m/s)."""


class TrajectoryError(ValueError):
    """A trajectory that must not be sent; the message names the first violated limit."""


@dataclass(frozen=True)
class TrajectoryLimits:
    """What every trajectory sent to the target must respect (SI units)."""

    a_min_mps2: float = -3.0
    a_max_mps2: float = 3.0
    v_max_mps: float = 8.0
    l_max_m: float = 0.5
    """|l| bound: lane half-width minus half the target's width."""
    tol: float = 1e-6


@dataclass(frozen=True)
class Trajectory:
    """Points k = 0..n-1 of the target's trajectory in its own Frenet frame, due at
    ``t0_s + k * dt_s`` (s, the caller's clock): the sampling the wire sends.

    ``s`` (m), ``l`` (m, left of the path positive), ``v`` = s_dot (m/s), ``a`` = s_ddot (m/s²),
    all of equal length, and ``t``, their time stamps.  Arrays are read-only.
    """

    t0_s: float
    dt_s: float
    s: FloatArray
    l: FloatArray
    v: FloatArray
    a: FloatArray
    t: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.s)
        for name in ("l", "v", "a"):
            if len(getattr(self, name)) != n:
                raise TrajectoryError(
                    f"trajectory: {name} has {len(getattr(self, name))} points, s {n}"
                )
        object.__setattr__(self, "t", self.t0_s + self.dt_s * np.arange(n, dtype=float))
        for arr in (self.t, self.s, self.l, self.v, self.a):
            arr.setflags(write=False)

    def cartesian(self, path: ReferencePath) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(x, y, yaw) of every point on ``path``, the lateral offset applied.

        The yaw is the path's turned by the point's drift across it, atan(l_dot / (v (1 - κ l))),
        the heading of a vehicle that follows the points; at a standstill (v < ``MOVING_MPS``)
        the path's own.
        """
        xy = path.to_cartesian(self.s, self.l)
        yaw = np.asarray(path.yaw_at(self.s), dtype=float)
        if len(self.t) > 1 and np.any(self.l != 0.0):
            l_dot = np.gradient(self.l, self.t)
            along = self.v * (1.0 - path.curvature_at(self.s) * self.l)
            drift = np.arctan2(l_dot, np.maximum(along, MOVING_MPS))
            yaw = yaw + np.where(along >= MOVING_MPS, drift, 0.0)
        return xy[:, 0], xy[:, 1], yaw

    def shifted(self, t_s: float) -> Trajectory:
        """The part from t_s on, the tail held at standstill-consistent constant speed."""
        k = int(np.searchsorted(self.t, t_s - 1e-9))
        k = min(k, len(self.t) - 1)
        n, dt = len(self.t), self.dt_s
        s, l, v, a = (np.asarray(x[k:], dtype=float) for x in (self.s, self.l, self.v, self.a))
        pad = n - len(s)
        if pad:
            # Beyond the old plan: brake to standstill at the last speed, within a_min.
            v_last = v[-1]
            extra_v = np.maximum(v_last - 3.0 * dt * np.arange(1, pad + 1), 0.0)
            extra_s = s[-1] + np.cumsum(dt * 0.5 * (np.r_[v_last, extra_v[:-1]] + extra_v))
            s, v = np.r_[s, extra_s], np.r_[v, extra_v]
            l = np.r_[l, np.full(pad, l[-1])]
            a = np.r_[a, np.diff(np.r_[v_last, extra_v]) / dt]
        return Trajectory(t0_s=t_s, dt_s=dt, s=s, l=l, v=v, a=a)


def validate(traj: Trajectory, limits: TrajectoryLimits) -> None:
    """Raise ``TrajectoryError`` unless |a|, 0 <= v <= v_max, |l| <= l_max and finite everywhere."""
    tol = limits.tol
    arrays = {"t": traj.t, "s": traj.s, "l": traj.l, "v": traj.v, "a": traj.a}
    for name, arr in arrays.items():
        if not np.all(np.isfinite(arr)):
            raise TrajectoryError(f"trajectory: non-finite {name}")
    checks = (
        ("acceleration below a_min", traj.a < limits.a_min_mps2 - tol, traj.a),
        ("acceleration above a_max", traj.a > limits.a_max_mps2 + tol, traj.a),
        ("negative speed", traj.v < -tol, traj.v),
        ("speed above v_max", traj.v > limits.v_max_mps + tol, traj.v),
        ("outside its lane", np.abs(traj.l) > limits.l_max_m + tol, traj.l),
    )
    for what, bad, arr in checks:
        if np.any(bad):
            k = int(np.argmax(bad))
            raise TrajectoryError(f"trajectory: {what} at t = {traj.t[k]:.2f} s ({arr[k]:.3f})")
    if len(traj.t) > 1 and np.any(np.diff(traj.t) <= 0):
        raise TrajectoryError("trajectory: time stamps not increasing")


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
) -> Trajectory:
    """Reach ``v_goal_mps`` from ``v0_mps`` at bounded acceleration, then hold it, on the lane
    centre (l = 0)."""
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
    return Trajectory(t0_s=t0_s, dt_s=dt_s, s=s, l=np.zeros(steps), v=v, a=a)
