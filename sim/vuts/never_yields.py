"""A VUT that never yields: it drives its set speed through the intersection whatever crosses
its path, with no gap acceptance and no emergency braking for crossing traffic (a badly
configured or "right of way" ADS).  Only curves and the route's end slow it.  Against it the
target has to do all the avoiding: every overlap of the conflict area is one the target failed
to prevent, and any collision is one the VUT drove into (docs/vut-models.md)."""

from __future__ import annotations

from sim.vut import DriverCommand, Observation
from sim.vuts.kit import curve_speed, route_end_accel, speed_accel


class NeverYields:
    default_cruise_speed_mps = 8.0
    accel_mps2 = 2.0
    decel_mps2 = 3.0

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        """Nothing to forget: the model has no state."""

    def step(self, obs: Observation) -> DriverCommand:
        v = obs.own.speed_mps
        v_goal = min(obs.cruise_speed_mps, curve_speed(obs.route, obs.own_s_m))
        accel = speed_accel(v, v_goal, accel_mps2=self.accel_mps2, decel_mps2=self.decel_mps2)
        return DriverCommand(min(accel, route_end_accel(obs)), decision="driving through")
