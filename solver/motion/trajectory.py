"""The trajectory sent to a target, and its validation against the target's limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.risk import FloatArray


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
    """Points of the target's trajectory in its own Frenet frame, sampled every dt.

    ``t`` (s, the caller's clock), ``s`` (m), ``l`` (m), ``v`` = s_dot (m/s), ``a`` = s_ddot (m/s²),
    all of equal length.  Arrays are read-only.
    """

    t: FloatArray
    s: FloatArray
    l: FloatArray
    v: FloatArray
    a: FloatArray

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in ("s", "l", "v", "a"):
            if len(getattr(self, name)) != n:
                raise TrajectoryError(
                    f"trajectory: {name} has {len(getattr(self, name))} points, t {n}"
                )
        for arr in (self.t, self.s, self.l, self.v, self.a):
            arr.setflags(write=False)

    def shifted(self, t_s: float) -> Trajectory:
        """The part from t_s on, the tail held at standstill-consistent constant speed."""
        k = int(np.searchsorted(self.t, t_s - 1e-9))
        k = min(k, len(self.t) - 1)
        n, dt = len(self.t), float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0
        t = np.asarray(t_s + dt * np.arange(n), dtype=np.float64)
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
        return Trajectory(t=t, s=s, l=l, v=v, a=a)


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
