"""A late, cautious reactor (the first VUT of issue 14): it decides on what it saw 0.6-1.2 s
ago (drawn per run), slows to an approach speed of about 2.5 m/s before the conflict area
whenever a target has yet to pass it, and goes first only with a large margin; otherwise it
stops before the area and waits until the target's rear has left it.

Rules, within ``approach_within_m`` of the area with a target that has not passed:

- approach at ``approach_speed_mps`` (2.5 m/s, comfortably braking to it);
- go first when the target would enter the area at least ``margin_s`` (3.5 s) after the VUT
  has left it at the approach speed; the decision is kept once within 2 m of the area;
- else stop 1 m before the area and wait until the target's rear is out of it.

Every go / wait judgement takes effect ``reaction_s`` after the observation it was made on (its
speed control is not delayed): a target
that slows hard makes it go a second later, one that speeds up again after it went finds it
committed."""

from __future__ import annotations

import numpy as np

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


class LateReactor:
    default_cruise_speed_mps = 8.0
    reaction_range_s = (0.6, 1.2)
    approach_speed_mps = 2.5
    approach_within_m = 25.0
    margin_s = 3.5
    accel_mps2 = 1.5
    decel_mps2 = 3.5
    commit_within_m = 2.0

    def __init__(self) -> None:
        self.reset()

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.reaction_s = float(rng.uniform(*self.reaction_range_s))
        # Until its first judgement is due it has none and drives on (the area is far then).
        self._judgement: Delayed[dict[str, bool]] = Delayed(self.reaction_s, {})
        self._going: set[str] = set()

    def step(self, obs: Observation) -> DriverCommand:
        # The judgement is late, the driving is not: speed control acts on the current state
        # (a delayed speed loop would oscillate), the go / wait decisions on the delayed ones.
        judged = self._judgement.push(obs.t_s, self._judge(obs))
        return self._act(obs, judged)

    def _judge(self, obs: Observation) -> dict[str, bool]:
        """Per target that has yet to pass: go first (True) or wait for it (False)."""
        v = max(obs.own.speed_mps, 0.0)
        out: dict[str, bool] = {}
        for tid, target in obs.targets.items():
            d_in, d_out = own_distances(obs, target)
            tt = timing(obs, target)
            if tt.passed or d_out < 0.0:
                continue
            if d_in < 0.0 or (tid in self._going and d_in < self.commit_within_m):
                out[tid] = True  # committed
                continue
            clear_s = time_to_cover(
                d_out + obs.own.length_m / 2, v, max(self.approach_speed_mps, v), self.accel_mps2
            )
            go = not tt.inside and tt.to_in_s >= clear_s + self.margin_s
            (self._going.add if go else self._going.discard)(tid)
            out[tid] = go
        return out

    def _act(self, obs: Observation, judged: dict[str, bool]) -> DriverCommand:
        v = max(obs.own.speed_mps, 0.0)
        v_goal = min(obs.cruise_speed_mps, curve_speed(obs.route, obs.own_s_m))
        decision = "cruising"
        accel = min(
            speed_accel(v, v_goal, accel_mps2=self.accel_mps2, decel_mps2=self.decel_mps2),
            route_end_accel(obs),
        )
        for tid, go in judged.items():
            target = obs.targets.get(tid)
            if target is None:
                continue
            d_in, d_out = own_distances(obs, target)
            if d_out < 0.0 or d_in > self.approach_within_m + v * v / (2 * self.decel_mps2):
                continue
            if d_in < 0.0:
                decision = f"committed before {tid}"
                continue
            if go:
                decision = f"going before {tid}"
                # Slow to the approach speed, but do not crawl through a gap it took.
                v_app = max(self.approach_speed_mps, min(v, v_goal))
            else:
                decision = f"waiting for {tid} to clear"
                v_app = self.approach_speed_mps
                accel = min(accel, stop_accel(v, d_in - 1.0, decel_max_mps2=self.decel_mps2))
            # Approaching: no faster than v_app at the area, braking comfortably to it.
            v_cap = float(np.sqrt(v_app**2 + 2.0 * 1.5 * max(d_in - 3.0, 0.0)))
            accel = min(
                accel, speed_accel(v, v_cap, accel_mps2=self.accel_mps2, decel_mps2=self.decel_mps2)
            )
        return DriverCommand(accel, decision=decision)
