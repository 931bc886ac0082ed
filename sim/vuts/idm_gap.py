"""A delayed-reaction IDM driver with stochastic gap acceptance.

Longitudinal: the Intelligent Driver Model (Treiber et al., 2000), a = 1.5 m/s^2, b = 2.0 m/s^2,
T = 1.5 s, s0 = 2 m, delta = 4, whose output reaches the plant after a reaction time drawn per
run from 0.5-0.9 s.  Crossing traffic: when the VUT rejects the gap in front of a target it
treats the area's entrance as a standing leader (a virtual vehicle 1 m before the area) and
the IDM brings it to a stop there; once the target is through, the leader disappears.

Gap acceptance is random the way drivers are: each run, for each target, a critical lag is
drawn from a log-normal distribution (median 4.0 s, sigma 0.3: 90 % between 2.7 and 5.9 s).
The lag is the target's time to the area counted from the VUT's own arrival there (at its
current speed, or from rest at the IDM's acceleration); the gap is accepted when the lag is
at least the critical one, and a decision is kept until it fails by 0.3 s.  Once within 3 m of
the area on an accepted gap the VUT is committed."""

from __future__ import annotations

import math

import numpy as np

from sim.vut import DriverCommand, Observation
from sim.vuts.kit import Delayed, curve_speed, own_distances, route_end_accel, timing

A_MPS2 = 1.5
B_MPS2 = 2.0
HEADWAY_S = 1.5
S0_M = 2.0
DELTA = 4.0
HYSTERESIS_S = 0.3


def idm(v: float, v0: float, gap_m: float | None, dv_mps: float) -> float:
    free = 1.0 - (v / max(v0, 0.1)) ** DELTA
    if gap_m is None:
        return A_MPS2 * free
    s_star = S0_M + max(0.0, v * HEADWAY_S + v * dv_mps / (2.0 * math.sqrt(A_MPS2 * B_MPS2)))
    return A_MPS2 * (free - (s_star / max(gap_m, 0.1)) ** 2)


class IdmGapAcceptor:
    default_cruise_speed_mps = 8.0
    reaction_range_s = (0.5, 0.9)
    critical_lag_median_s = 4.0
    critical_lag_sigma = 0.3
    decide_within_m = 40.0
    commit_within_m = 3.0

    def __init__(self) -> None:
        self.reset()

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        self._rng = np.random.default_rng(seed)
        self.reaction_s = float(self._rng.uniform(*self.reaction_range_s))
        self._out: Delayed[DriverCommand] = Delayed(
            self.reaction_s, DriverCommand(0.0, decision="waiting to react")
        )
        self.critical_lag_s: dict[str, float] = {}
        self._accepted: dict[str, bool] = {}

    def _critical(self, tid: str) -> float:
        if tid not in self.critical_lag_s:
            self.critical_lag_s[tid] = float(
                self.critical_lag_median_s * math.exp(self.critical_lag_sigma * self._rng.normal())
            )
        return self.critical_lag_s[tid]

    def step(self, obs: Observation) -> DriverCommand:
        return self._out.push(obs.t_s, self._decide(obs))

    def _decide(self, obs: Observation) -> DriverCommand:
        v = max(obs.own.speed_mps, 0.0)
        v0 = min(obs.cruise_speed_mps, curve_speed(obs.route, obs.own_s_m, decel_mps2=B_MPS2))
        accel, decision = idm(v, v0, None, 0.0), "cruising"
        accel = min(accel, route_end_accel(obs))
        for tid, target in obs.targets.items():
            d_in, d_out = own_distances(obs, target)
            tt = timing(obs, target)
            if tt.passed or d_out < 0.0 or d_in > self.decide_within_m:
                continue
            if d_in < 0.0 or (self._accepted.get(tid) and d_in < self.commit_within_m):
                decision = f"committed before {tid}"
                continue
            arrive_s = d_in / v if v > 1.0 else math.sqrt(2.0 * max(d_in, 0.0) / A_MPS2)
            lag = tt.to_in_s - arrive_s
            need = self._critical(tid)
            before = self._accepted.get(tid)
            accepted = not tt.inside and lag >= need - (HYSTERESIS_S if before else 0.0)
            self._accepted[tid] = accepted
            if accepted:
                decision = f"going before {tid}"
                continue
            a_stop = idm(v, v0, d_in - 1.0 + S0_M, v)  # at rest s0 from the leader: 1 m
            if a_stop < accel:
                accel, decision = a_stop, f"yielding to {tid}"
        return DriverCommand(float(np.clip(accel, -5.0, A_MPS2)), decision=decision)
