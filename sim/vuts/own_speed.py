"""A VUT that drives at its own speed, not the set speed: each run it picks a speed between
4.5 and 6.0 m/s (seeded) and keeps it whatever ``cruise_speed_mps`` says, as an ADS with its
own speed policy does.  A planner that predicts the VUT at the set speed mistimes it.

Gap acceptance is simple and immediate (no reaction delay): within 30 m of the area it goes
first when the target would arrive at least ``margin_s`` after the VUT has left the area at its
own speed, else it stops 1 m before the area and waits until the target has passed, or until
the gap from a standstill is as large.  A decision to go is kept once it is within 3 m of the
area (committed)."""

from __future__ import annotations

import math

import numpy as np

from sim.vut import DriverCommand, Observation
from sim.vuts.kit import (
    curve_speed,
    own_distances,
    route_end_accel,
    speed_accel,
    stop_accel,
    time_to_cover,
    timing,
)


class OwnSpeedDriver:
    default_cruise_speed_mps = 8.0
    speed_range_mps = (4.5, 6.0)
    margin_s = 2.0
    accel_mps2 = 1.5
    decel_mps2 = 4.0
    decide_within_m = 30.0
    commit_within_m = 3.0

    def __init__(self) -> None:
        self.reset()

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.own_speed_mps = float(rng.uniform(*self.speed_range_mps))
        self._committed: set[str] = set()

    def step(self, obs: Observation) -> DriverCommand:
        v = max(obs.own.speed_mps, 0.0)
        v_goal = min(self.own_speed_mps, curve_speed(obs.route, obs.own_s_m))
        accel = speed_accel(v, v_goal, accel_mps2=self.accel_mps2, decel_mps2=self.decel_mps2)
        accel = min(accel, route_end_accel(obs))
        decision = "driving at its own speed"
        for tid, target in obs.targets.items():
            d_in, d_out = own_distances(obs, target)
            tt = timing(obs, target)
            if tt.passed or d_out < 0.0 or d_in > self.decide_within_m:
                continue
            if tid in self._committed:
                decision = f"going before {tid}"
                continue
            clear_s = time_to_cover(d_out + obs.own.length_m / 2, v, v_goal, self.accel_mps2)
            if tt.to_in_s >= clear_s + self.margin_s and not tt.inside:
                decision = f"going before {tid}"
                if d_in < self.commit_within_m:
                    self._committed.add(tid)
                continue
            if d_in < 0.0:  # already in the area: clearing it is the way out
                decision = f"clearing the area before {tid}"
                continue
            stop = stop_accel(v, d_in - 1.0, decel_max_mps2=self.decel_mps2)
            if stop < accel:
                accel, decision = stop, f"yielding to {tid}"
        return DriverCommand(accel if math.isfinite(accel) else 0.0, decision=decision)
