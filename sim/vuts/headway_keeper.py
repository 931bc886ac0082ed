"""A VUT that keeps a time headway behind crossing traffic, as it does behind a leader: it
never enters the conflict area less than ``headway_s`` (2.0 s) after a target has left it, and
goes before a target only when it can leave the area ``headway_s`` before the target enters.

Instead of a stop/go decision it *paces* its approach: when it has to pass behind, it plans to
reach the area at the target's exit time plus the headway and drives the speed that gets it
there then (v = distance / time, never above its set speed), so it glides up to the area and
often does not stop at all.  When the target stands (no exit time) it stops 1 m before the
area.  Reaction time 0.3 s."""

from __future__ import annotations

import math

from sim.vut import DriverCommand, Observation
from sim.vuts.kit import (
    Delayed,
    curve_speed,
    own_distances,
    route_end_accel,
    speed_accel,
    stop_accel,
    time_to_cover,
    timing,
)


class HeadwayKeeper:
    default_cruise_speed_mps = 8.0
    headway_s = 2.0
    reaction_s = 0.3
    accel_mps2 = 1.5
    decel_mps2 = 3.0
    decide_within_m = 50.0

    def __init__(self) -> None:
        self.reset()

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        self._out: Delayed[DriverCommand] = Delayed(
            self.reaction_s, DriverCommand(0.0, decision="waiting to react")
        )
        self._left_at: dict[str, float] = {}
        self._before: set[str] = set()

    def step(self, obs: Observation) -> DriverCommand:
        return self._out.push(obs.t_s, self._decide(obs))

    def _decide(self, obs: Observation) -> DriverCommand:
        v = max(obs.own.speed_mps, 0.0)
        v_goal = min(obs.cruise_speed_mps, curve_speed(obs.route, obs.own_s_m))
        accel = min(
            speed_accel(v, v_goal, accel_mps2=self.accel_mps2, decel_mps2=self.decel_mps2),
            route_end_accel(obs),
        )
        decision = "cruising"
        for tid, target in obs.targets.items():
            d_in, d_out = own_distances(obs, target)
            if d_out < 0.0 or d_in > self.decide_within_m:
                continue
            tt = timing(obs, target)
            if tt.passed:
                left = self._left_at.setdefault(tid, obs.t_s)
                wait_s = self.headway_s - (obs.t_s - left)
                if wait_s <= 0.0 or d_in < 0.0:
                    continue
                # Arrive no earlier than the headway after the target left.
                v_pace = max(d_in - 1.0, 0.0) / wait_s
                decision = f"keeping {self.headway_s:.0f} s behind {tid}"
                accel = min(accel, self._pace(v, v_pace, d_in))
                continue
            if d_in < 0.0 or (tid in self._before and d_in < 3.0):
                decision = f"committed before {tid}"
                continue
            clear_s = time_to_cover(d_out + obs.own.length_m / 2, v, v_goal, self.accel_mps2)
            if not tt.inside and tt.to_in_s >= clear_s + self.headway_s:
                self._before.add(tid)
                decision = f"going before {tid}"
                continue
            self._before.discard(tid)
            decision = f"pacing behind {tid}"
            if math.isinf(tt.to_out_s):
                accel = min(accel, stop_accel(v, d_in - 1.0, decel_max_mps2=self.decel_mps2))
                continue
            v_pace = max(d_in - 1.0, 0.0) / (tt.to_out_s + self.headway_s)
            accel = min(accel, self._pace(v, v_pace, d_in))
        return DriverCommand(accel, decision=decision)

    def _pace(self, v: float, v_pace: float, d_in: float) -> float:
        """Towards the pacing speed, and a stop 1 m before the area if it is that slow."""
        a = speed_accel(v, v_pace, accel_mps2=self.accel_mps2, decel_mps2=self.decel_mps2)
        if v_pace < 0.5:
            a = min(a, stop_accel(v, d_in - 1.0, decel_max_mps2=self.decel_mps2))
        return a
