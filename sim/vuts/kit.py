"""What the zoo's models share: a reaction delay, speed control along the route (curves, the
route's end), and where a target is against its conflict area.

Built on ``sim.vut``'s observation alone (and solver geometry), as a model written outside
the project would be.  Units SI; arc lengths along each vehicle's own route.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from sim.vut import Observation, TargetView
from solver.geometry import ReferencePath

T = TypeVar("T")

MOVING_MPS = 0.3
"""Below this a target counts as standing: it will not arrive (s = inf)."""
ROUTE_END_MARGIN_M = 5.0


class Delayed(Generic[T]):
    """A delay line: what went in ``delay_s`` ago comes out (the initial value before that)."""

    def __init__(self, delay_s: float, initial: T) -> None:
        self.delay_s = delay_s
        self._queue: deque[tuple[float, T]] = deque()
        self._out = initial

    def push(self, t_s: float, value: T) -> T:
        self._queue.append((t_s, value))
        while self._queue and self._queue[0][0] <= t_s - self.delay_s + 1e-9:
            self._out = self._queue.popleft()[1]
        return self._out


_CURVE_SPEEDS: dict[int, tuple[ReferencePath, np.ndarray]] = {}


def curve_speed(
    route: ReferencePath,
    s_m: float,
    *,
    lateral_accel_mps2: float = 2.5,
    decel_mps2: float = 2.0,
    lookahead_m: float = 60.0,
) -> float:
    """The highest speed now from which every curve in the next ``lookahead_m`` can be taken at
    ``lateral_accel_mps2``, braking at ``decel_mps2`` (m/s)."""
    cached = _CURVE_SPEEDS.get(id(route))
    if cached is None or cached[0] is not route:
        v_c = np.sqrt(lateral_accel_mps2 / np.maximum(np.abs(route.curvature), 1e-4))
        cached = _CURVE_SPEEDS[id(route)] = (route, v_c)
    lo, hi = np.searchsorted(route.s, [s_m, s_m + lookahead_m])
    if hi <= lo:
        return math.inf
    # Reach each curve's limit 2 m early: the plant's lag.
    d = np.maximum(route.s[lo:hi] - s_m - 2.0, 0.0)
    return float(np.min(np.sqrt(cached[1][lo:hi] ** 2 + 2.0 * decel_mps2 * d)))


def speed_accel(v_mps: float, v_goal_mps: float, *, accel_mps2: float, decel_mps2: float) -> float:
    """A proportional speed controller (gain 1/s), clipped to the comfort limits (m/s^2)."""
    return float(np.clip(1.0 * (v_goal_mps - v_mps), -decel_mps2, accel_mps2))


def stop_accel(v_mps: float, distance_m: float, *, decel_max_mps2: float) -> float:
    """The constant deceleration that stops within ``distance_m`` (m/s^2, <= 0); at or past the
    point, the hardest allowed, or a hold at rest."""
    v = max(v_mps, 0.0)
    if distance_m <= 0.1:
        return -decel_max_mps2 if v > 0.05 else -1.0
    return -min(v * v / (2.0 * distance_m), decel_max_mps2)


def route_end_accel(obs: Observation, *, decel_max_mps2: float = 3.0) -> float:
    """Stop ``ROUTE_END_MARGIN_M`` before the route's end: the deceleration that needs now."""
    left = obs.route.length_m - ROUTE_END_MARGIN_M - obs.own_s_m
    need = stop_accel(obs.own.speed_mps, left, decel_max_mps2=decel_max_mps2)
    return need if need < -0.3 or left < 1.0 else math.inf


@dataclass(frozen=True)
class TargetTiming:
    """One target against its conflict area with the VUT, extrapolated at constant speed."""

    to_in_s: float
    """Until it enters the area (s): 0 when inside or past, inf when standing before it."""
    to_out_s: float
    """Until its rear has left the area (s): 0 when past, inf when standing before or in it."""
    inside: bool
    passed: bool
    distance_to_in_m: float
    """Its centre's distance to where it enters the area (m; < 0 once it did)."""


def timing(obs: Observation, target: TargetView) -> TargetTiming:
    c = target.conflict
    view = obs.others.get(target.id)
    v = 0.0 if view is None else max(view.speed_mps, 0.0)
    d_in = c.target_s_in_m - target.s_m
    d_out = c.target_s_out_m - target.s_m
    passed = d_out < 0.0
    inside = d_in <= 0.0 <= d_out

    def eta(d: float) -> float:
        if d <= 0.0:
            return 0.0
        return d / v if v > MOVING_MPS else math.inf

    return TargetTiming(eta(d_in), eta(d_out), inside, passed, d_in)


def own_distances(obs: Observation, target: TargetView) -> tuple[float, float]:
    """The VUT centre's distance to entering and to having left the area with ``target`` (m)."""
    c = target.conflict
    return c.own_s_in_m - obs.own_s_m, c.own_s_out_m - obs.own_s_m


def time_to_cover(distance_m: float, v0_mps: float, v_mps: float, accel_mps2: float) -> float:
    """Time to drive ``distance_m`` from ``v0`` accelerating at ``accel`` up to ``v`` (or at
    ``v`` when already as fast) (s)."""
    if distance_m <= 0.0:
        return 0.0
    v0 = max(v0_mps, 0.0)
    if v0 >= v_mps:
        return distance_m / max(v0, 0.1)
    d_acc = (v_mps**2 - v0**2) / (2.0 * accel_mps2)
    if distance_m <= d_acc:
        return (-v0 + math.sqrt(v0 * v0 + 2.0 * accel_mps2 * distance_m)) / accel_mps2
    return (v_mps - v0) / accel_mps2 + (distance_m - d_acc) / v_mps
