"""A stop-and-creep VUT: it treats the intersection as a stop sign.  It always comes to a full
stop at a stop line 3 m before the conflict area, with or without traffic, stands there for at
least ``stand_s`` (1 s), creeps forward at ``creep_speed_mps`` (1.2 m/s) to a peek position
0.3 m before the area, and from there goes (at its comfort acceleration) only when the target
has passed or would enter the area at least ``margin_s`` (1.5 s) after the VUT has cleared it
from a standstill.  Once it goes it is committed.  Phases: approach, standing, creeping,
peeking, going."""

from __future__ import annotations

import math

from sim.vut import DriverCommand, Observation
from sim.vuts.kit import (
    curve_speed,
    own_distances,
    route_end_accel,
    speed_accel,
    stop_accel,
    timing,
)

STOPPED_MPS = 0.05


class StopAndCreep:
    default_cruise_speed_mps = 8.0
    stop_line_m = 3.0
    peek_m = 0.3
    stand_s = 1.0
    creep_speed_mps = 1.2
    margin_s = 1.5
    accel_mps2 = 2.0
    decel_mps2 = 3.0

    def __init__(self) -> None:
        self.reset()

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        self.phase = "approach"
        self._stood_since: float | None = None

    def step(self, obs: Observation) -> DriverCommand:
        v = max(obs.own.speed_mps, 0.0)
        v_goal = min(obs.cruise_speed_mps, curve_speed(obs.route, obs.own_s_m))
        cruise = min(
            speed_accel(v, v_goal, accel_mps2=self.accel_mps2, decel_mps2=self.decel_mps2),
            route_end_accel(obs),
        )
        if not obs.targets or self.phase == "going":
            return DriverCommand(cruise, decision=self.phase if obs.targets else "cruising")
        # The area nearest ahead (the zoo's scenarios have one per target).
        d_in = min(own_distances(obs, t)[0] for t in obs.targets.values())
        if self.phase == "approach":
            to_line = d_in - self.stop_line_m
            if v < STOPPED_MPS and to_line < 0.5:
                self.phase, self._stood_since = "standing", obs.t_s
            else:
                need = stop_accel(v, to_line, decel_max_mps2=self.decel_mps2)
                # Brake for the line once a comfortable stop needs it, else drive on.
                a = need if need < -0.8 or to_line < 8.0 else cruise
                return DriverCommand(min(a, cruise), decision="approaching the stop line")
        if self.phase == "standing":
            assert self._stood_since is not None
            if obs.t_s - self._stood_since < self.stand_s:
                return DriverCommand(-1.0, decision="standing at the stop line")
            self.phase = "creeping"
        if self.phase in ("creeping", "peeking"):
            if self._clear(obs):
                self.phase = "going"
                return DriverCommand(self.accel_mps2, decision="going")
            to_peek = d_in - self.peek_m
            if to_peek <= 0.1 and v < STOPPED_MPS:
                self.phase = "peeking"
                return DriverCommand(-1.0, decision="peeking")
            creep = speed_accel(v, self.creep_speed_mps, accel_mps2=1.0, decel_mps2=2.0)
            stop = stop_accel(v, to_peek, decel_max_mps2=self.decel_mps2)
            return DriverCommand(min(creep, stop if stop < -0.2 else math.inf), decision="creeping")
        return DriverCommand(cruise, decision=self.phase)

    def _clear(self, obs: Observation) -> bool:
        for target in obs.targets.values():
            tt = timing(obs, target)
            if tt.passed:
                continue
            _, d_out = own_distances(obs, target)
            if d_out < 0.0:
                continue
            distance = d_out + obs.own.length_m / 2
            clear_s = math.sqrt(2.0 * max(distance, 0.0) / self.accel_mps2)
            if tt.inside or tt.to_in_s < clear_s + self.margin_s:
                return False
        return True
