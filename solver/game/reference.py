"""What the VUT model tracks: its reference x_ref^F (paper Eq. 14), from its route.

A VUT does not cruise through a left turn at its set speed.  The reference is the route's speed
profile: the set speed, capped by a comfortable lateral acceleration on the route's curvature,
v <= sqrt(a_lat/|κ|), with the braking to those caps anticipated at a comfortable deceleration
(a backward pass), and reached from the current speed at a comfortable acceleration (forward).
The time-based reference s_ref,k, v_ref,k of the follower's QP follows from it, re-anchored at the
current state every cycle, and so does the extrapolation of the VUT model beyond the horizon.
Without a route the reference is the set speed, reached likewise from the current speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.game.types import GameConfig, GameError
from solver.risk import FloatArray

_MIN_SPEED_MPS = 0.05
"""Speeds below this count as standing (a profile's travel time would diverge)."""


@dataclass(frozen=True)
class RouteSpeed:
    """The VUT model's speed limit along its own path: arc-length grid (m) and limit (m/s)."""

    s_m: FloatArray
    v_max_mps: FloatArray

    def __post_init__(self) -> None:
        if len(self.s_m) < 2 or len(self.s_m) != len(self.v_max_mps):
            raise GameError("route speed: need matching grids of at least two points")
        if np.any(np.diff(self.s_m) <= 0.0) or np.any(self.v_max_mps <= 0.0):
            raise GameError("route speed: arc length must increase and limits be positive")

    @classmethod
    def build(
        cls, s_m: FloatArray, curvature: FloatArray, *, cruise_mps: float, config: GameConfig
    ) -> RouteSpeed:
        """From a route's curvature samples (1/m) at arc lengths s (m)."""
        s = np.asarray(s_m, dtype=float)
        kappa = np.maximum(np.abs(np.asarray(curvature, dtype=float)), 1e-6)
        v = np.minimum(
            max(cruise_mps, _MIN_SPEED_MPS), np.sqrt(config.follower_lat_accel_mps2 / kappa)
        )
        decel = config.follower_comfort_decel_mps2
        ds = np.diff(s)
        for i in range(len(v) - 2, -1, -1):  # anticipate the braking for what comes next
            v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * decel * ds[i]))
        return cls(s_m=s, v_max_mps=v)

    def profile(
        self, s0_m: float, v0_mps: float, accel_mps2: float, s_end_m: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(s, v, t) along the route from (s0, v0) to s_end: the limit, reached from v0 at
        ``accel`` (and braking down to it at once when faster).  t starts at 0."""
        inner = (self.s_m > s0_m) & (self.s_m < s_end_m)
        s = np.concatenate([[s0_m], self.s_m[inner], [s_end_m]])
        limit = np.interp(s, self.s_m, self.v_max_mps)
        v = np.minimum(limit, np.sqrt(max(v0_mps, 0.0) ** 2 + 2.0 * accel_mps2 * (s - s0_m)))
        v[0] = max(v0_mps, 0.0)
        # Constant acceleration within each segment: dt = 2 ds / (v_i + v_{i+1}).
        pace = np.maximum(v[:-1] + v[1:], 2.0 * _MIN_SPEED_MPS)
        t = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(s) / pace)])
        return s, v, t


@dataclass(frozen=True)
class FollowerReference:
    """s_ref, v_ref at t_1..t_N for the follower's QP, and the model's motion after the horizon."""

    s_m: FloatArray
    v_mps: FloatArray
    route: RouteSpeed | None
    cruise_mps: float
    accel_mps2: float

    @classmethod
    def build(
        cls,
        *,
        s0_m: float,
        v0_mps: float,
        cruise_mps: float,
        config: GameConfig,
        route: RouteSpeed | None = None,
    ) -> FollowerReference:
        n, dt = config.horizon, config.dt_s
        t: FloatArray = dt * np.arange(1, n + 1, dtype=float)
        accel = config.follower_comfort_accel_mps2
        if route is None:
            # The set speed, reached from v0 at the comfortable acceleration (or deceleration).
            v0 = max(v0_mps, 0.0)
            rate = accel if v0 <= cruise_mps else -config.follower_comfort_decel_mps2
            t_reach = (cruise_mps - v0) / rate
            tt = np.minimum(t, t_reach)
            s = s0_m + v0 * tt + 0.5 * rate * tt * tt + cruise_mps * (t - tt)
            return cls(s, v0 + rate * tt, None, cruise_mps, accel)
        reach = s0_m + (max(v0_mps, cruise_mps) + accel * t[-1]) * t[-1] + 1.0
        s, v, tt = route.profile(s0_m, v0_mps, accel, reach)
        if tt[-1] < t[-1]:  # the route ends inside the horizon: stand at its end
            s, v, tt = np.append(s, s[-1]), np.append(v, 0.0), np.append(tt, t[-1])
        return cls(np.interp(t, tt, s), np.interp(t, tt, v), route, cruise_mps, accel)

    def time_after(self, s_m: float, v_mps: float, theta_m: float) -> float:
        """Time (s) the model needs from (s, v) at the horizon's end to reach θ."""
        if theta_m <= s_m:
            return 0.0
        if self.route is None:
            v_cap = max(self.cruise_mps, _MIN_SPEED_MPS)
            return _cover_time(theta_m - s_m, v_mps, self.accel_mps2, v_cap)
        _, _, t = self.route.profile(s_m, v_mps, self.accel_mps2, theta_m)
        return float(t[-1])


def _cover_time(distance_m: float, v_mps: float, accel_mps2: float, v_cap_mps: float) -> float:
    """Time to cover ``distance_m`` from speed v accelerating at ``accel`` up to ``v_cap``, then
    at constant speed (s); a speed already above the cap is held."""
    v = max(v_mps, 0.0)
    if v >= v_cap_mps:
        return distance_m / max(v, _MIN_SPEED_MPS)
    d_acc = (v_cap_mps**2 - v * v) / (2.0 * accel_mps2)
    if distance_m <= d_acc:
        return float(2.0 * distance_m / (v + np.sqrt(v * v + 2.0 * accel_mps2 * distance_m)))
    return (v_cap_mps - v) / accel_mps2 + (distance_m - d_acc) / v_cap_mps
