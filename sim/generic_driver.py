"""The built-in VUT driver: "generic driving behaviour" (paper Remark 3) in three profiles.

What it does each step, for every conflict zone ahead (a crossing of its route by another
vehicle's predicted path), then for the road:

0. **Deciding only when it matters.**  A zone gets a decision once the VUT is within
   ``decision_horizon_s`` of its waiting position (or close enough that a comfortable stop
   needs to begin); before that it simply drives.  A driver 10 s out does not commit to yielding
   to a car that has only just started to move: gaps are judged on the approach to the line,
   against where the others are then (Claros et al. measure the lag from the turner's arrival).
1. **Gap acceptance.**  The *lag* is the other vehicle's time to reach the zone, counted from
   the moment the VUT reaches its waiting position just before the zone.  The gap is accepted
   ("going before") when ``lag >= critical_gap_s`` **and** the other arrives at least
   ``min_clear_margin_s`` after the VUT has cleared the zone.  The first rule is how critical
   headways are measured in the field (Claros et al., TRR 2675(10), 2021: mean 4.87 s over
   2,500 permissive left turns); the field value already contains the turner's own clearing
   time, so the rule does not subtract it again.  The second is a physical floor no profile
   undercuts.  It also passes *behind* a vehicle that will have left the zone
   ``min_clear_margin_s`` before it arrives.  Otherwise it yields: IDM braking towards a
   virtual stop at the waiting position, and waiting there until a gap is accepted or the
   other has passed.  A decision is kept until its test fails by ``_HYSTERESIS_S``.
2. **Changing its mind.**  When a gap it took closes (the other speeds up), it yields if it
   can still stop comfortably; if not, and the occupancies are predicted to overlap, it brakes
   as hard as it can (AEB, latched to a standstill) if it can still stop before the zone,
   counting its reaction and brake build-up; past that point it is committed and drives on.
3. **Emergency braking** also when, going before or behind, its occupancy at constant speed
   overlaps the other's within ``aeb_horizon_s`` and it can still stop.
4. **Car-following** (IDM, Treiber et al., 2000) behind a vehicle ahead on its route, and a
   stop at the end of the route.
5. **Cruise** to the set speed under a curvature speed limit ``v <= sqrt(a_lat / |kappa|)``,
   anticipated by braking in time.

The output passes a reaction delay (``reaction_time_s``: the command computed at t - tau acts
at t) and a jerk limiter (except in emergency braking).  The others are predicted along
straight lines from their current heading, at constant acceleration for ``_CA_HORIZON_S`` and
constant speed after: the VUT knows the map and its own route, not the others' intentions.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from sim.vut import AgentView, DriverCommand, Observation
from solver.geometry import FloatArray, ReferencePath, wrap_angle
from solver.tracking import PathProjector, clip


@dataclass(frozen=True)
class DriverProfile:
    name: str
    cruise_speed_mps: float
    critical_gap_s: float
    """Smallest accepted lag, from reaching the waiting position to the other's arrival (s)."""
    min_clear_margin_s: float
    """Smallest accepted time between clearing the zone and the other's arrival (s)."""
    accel_mps2: float
    """IDM maximum (desired) acceleration a (m/s^2)."""
    comfort_decel_mps2: float
    """IDM comfortable deceleration b; also used to anticipate curves (m/s^2)."""
    max_decel_mps2: float
    """Hardest braking short of an emergency (m/s^2)."""
    time_headway_s: float
    standstill_gap_m: float
    lateral_accel_max_mps2: float
    jerk_max_mps3: float
    reaction_time_s: float
    wait_margin_m: float
    """Distance kept between the waiting position and the conflict zone (m)."""
    aeb_horizon_s: float
    """How far ahead an occupancy overlap counts as imminent (s)."""
    decision_horizon_s: float
    """Time to the waiting position within which it judges a zone's gap (s)."""
    emergency_decel_mps2: float = 9.0


_PROFILES = {
    "cautious": DriverProfile(
        name="cautious",
        cruise_speed_mps=7.0,
        critical_gap_s=6.0,
        min_clear_margin_s=2.0,
        accel_mps2=1.5,
        comfort_decel_mps2=2.0,
        max_decel_mps2=4.0,
        time_headway_s=1.8,
        standstill_gap_m=3.0,
        lateral_accel_max_mps2=2.0,
        jerk_max_mps3=2.0,
        reaction_time_s=0.4,
        wait_margin_m=1.5,
        aeb_horizon_s=3.0,
        decision_horizon_s=6.0,
    ),
    "nominal": DriverProfile(
        name="nominal",
        cruise_speed_mps=8.0,
        critical_gap_s=4.9,
        min_clear_margin_s=1.5,
        accel_mps2=2.0,
        comfort_decel_mps2=2.5,
        max_decel_mps2=5.0,
        time_headway_s=1.5,
        standstill_gap_m=2.0,
        lateral_accel_max_mps2=2.5,
        jerk_max_mps3=2.5,
        reaction_time_s=0.3,
        wait_margin_m=1.0,
        aeb_horizon_s=2.5,
        decision_horizon_s=5.0,
    ),
    "assertive": DriverProfile(
        name="assertive",
        cruise_speed_mps=9.0,
        critical_gap_s=3.5,
        min_clear_margin_s=1.0,
        accel_mps2=2.5,
        comfort_decel_mps2=3.0,
        max_decel_mps2=5.5,
        time_headway_s=1.1,
        standstill_gap_m=1.5,
        lateral_accel_max_mps2=3.0,
        jerk_max_mps3=3.5,
        reaction_time_s=0.25,
        wait_margin_m=0.5,
        aeb_horizon_s=2.0,
        decision_horizon_s=4.0,
    ),
}

_IDM_DELTA = 4.0
_HYSTERESIS_S = 0.5
_LOOKAHEAD_M = 80.0
_MIN_CROSSING_SIN = 0.3
_MOVING_MPS = 0.3
_AEB_OVERLAP_MARGIN_S = 0.3
_ROUTE_END_MARGIN_M = 5.0
_NOTICEABLE_MPS2 = 0.1
_CURVE_ONSET = 0.4
_PLANT_LAG_S = 0.3
_CA_HORIZON_S = 2.0
_ACCELERATING_MPS2 = 0.3


def profile(name: str) -> DriverProfile:
    try:
        return _PROFILES[name]
    except KeyError:
        raise ValueError(
            f"unknown driver profile {name!r}; known: {', '.join(_PROFILES)}"
        ) from None


@dataclass(frozen=True)
class ConflictZone:
    """Where the VUT's route crosses another vehicle's predicted path, and when."""

    other: str
    s_in_m: float
    """Own arc length at which the VUT's footprint enters the other's corridor (m)."""
    s_out_m: float
    t_other_in_s: float
    """Other's time to enter the zone from now (s); 0 when already in; inf when not coming."""
    t_other_out_s: float


def crossing_zone(
    route: ReferencePath, own: AgentView, own_s_m: float, other: AgentView
) -> ConflictZone | None:
    """The first crossing ahead of the VUT of ``other``'s straight-line corridor, or None."""
    keep = (route.s >= own_s_m - own.length_m) & (route.s <= own_s_m + _LOOKAHEAD_M)
    pts, s, yaw = route.xy[keep], route.s[keep], route.yaw[keep]
    if len(s) < 2:
        return None
    h = np.array([math.cos(other.yaw_rad), math.sin(other.yaw_rad)])
    rel = pts - np.array([other.x_m, other.y_m])
    u = rel @ h
    d = rel @ np.array([-h[1], h[0]])
    theta = yaw - other.yaw_rad
    sin_t, cos_t = np.abs(np.sin(theta)), np.abs(np.cos(theta))
    half_perp = own.length_m / 2 * sin_t + own.width_m / 2 * cos_t
    half_par = own.length_m / 2 * cos_t + own.width_m / 2 * sin_t
    inside = (np.abs(d) < other.width_m / 2 + half_perp) & (u + half_par > -other.length_m / 2)
    idx = np.flatnonzero(inside)
    if len(idx) == 0:
        return None
    # The first contiguous run of samples inside the corridor.
    breaks = np.flatnonzero(np.diff(idx) > 1)
    run = idx[: breaks[0] + 1] if len(breaks) else idx
    if float(np.max(sin_t[run])) < _MIN_CROSSING_SIN:
        return None  # same or opposite direction: car-following, not a crossing
    s_in, s_out = float(s[run[0]]), float(s[run[-1]])
    if s_out <= own_s_m:
        return None
    # The other is in the zone while its footprint touches the VUT's corridor (the route
    # buffered by half the VUT's width, as solver.conflict): per route sample a disc of radius
    # r, touched by the other's rectangle while |u_i - u_c| < L/2 + sqrt(r^2 - dd^2).
    r = own.width_m / 2
    near = (np.abs(s - 0.5 * (s_in + s_out)) < 0.5 * (s_out - s_in) + own.length_m + 5.0) & (
        np.abs(d) < other.width_m / 2 + r
    )
    dd = np.maximum(np.abs(d[near]) - other.width_m / 2, 0.0)
    reach = other.length_m / 2 + np.sqrt(np.maximum(r * r - dd * dd, 0.0))
    u_lo = float(np.min(u[near] - reach))
    u_hi = float(np.max(u[near] + reach))
    if u_hi <= 0.0:
        return None  # the other has passed the crossing
    v, a = max(other.speed_mps, 0.0), other.accel_mps2
    t_in = 0.0 if u_lo <= 0.0 else arrival_time(u_lo, v, a)
    return ConflictZone(other.id, s_in, s_out, t_in, arrival_time(u_hi, v, a))


def arrival_time(distance_m: float, speed_mps: float, accel_mps2: float) -> float:
    """When a vehicle covers ``distance_m``: constant acceleration for up to _CA_HORIZON_S,
    constant speed after; inf if it stops (or stands) short of it (s)."""
    v, a = max(speed_mps, 0.0), accel_mps2
    if v < _MOVING_MPS and a < _ACCELERATING_MPS2:
        return math.inf
    t_ca = _CA_HORIZON_S if a >= 0.0 else min(_CA_HORIZON_S, v / -a)
    d_ca = v * t_ca + 0.5 * a * t_ca**2
    if distance_m > d_ca:
        v_end = v + a * t_ca
        return t_ca + (distance_m - d_ca) / v_end if v_end > _MOVING_MPS else math.inf
    if abs(a) < 1e-6:
        return distance_m / v
    disc = v * v + 2 * a * distance_m
    return (-v + math.sqrt(max(disc, 0.0))) / a


def time_to_cover(
    distance_m: float, v0_mps: float, v_max_mps: float, accel_mps2: float, decel_mps2: float
) -> float:
    """Time to travel ``distance_m`` from speed v0 with a speed cap v_max (s): accelerating at
    ``accel`` up to the cap, or braking at ``decel`` down to it when faster."""
    if distance_m <= 0.0:
        return 0.0
    v0 = max(v0_mps, 0.0)
    rate = accel_mps2 if v0 < v_max_mps else -decel_mps2
    d_change = (v_max_mps**2 - v0**2) / (2 * rate)
    if distance_m <= d_change:
        return (-v0 + math.sqrt(max(v0**2 + 2 * rate * distance_m, 0.0))) / rate
    return (v_max_mps - v0) / rate + (distance_m - d_change) / v_max_mps


def idm_accel(
    p: DriverProfile, *, v: float, v0: float, gap_m: float | None, dv_mps: float = 0.0
) -> float:
    """Intelligent Driver Model acceleration; ``gap_m`` None means free road."""
    free = 1.0 - (v / max(v0, 0.1)) ** _IDM_DELTA
    if gap_m is None:
        return p.accel_mps2 * free
    s_star = p.standstill_gap_m + max(
        0.0,
        v * p.time_headway_s + v * dv_mps / (2 * math.sqrt(p.accel_mps2 * p.comfort_decel_mps2)),
    )
    return p.accel_mps2 * (free - (s_star / max(gap_m, 0.1)) ** 2)


class GenericDriver:
    """The built-in driver model; see the module docstring."""

    def __init__(self, p: DriverProfile) -> None:
        self.profile = p
        self.default_cruise_speed_mps = p.cruise_speed_mps
        self._curve_speed: dict[int, FloatArray] = {}
        self.reset()

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        """Forget the previous run; the model is deterministic, so ``seed`` and ``run`` go
        unused."""
        self._decision: dict[str, str] = {}
        self._emergency_for: str | None = None
        self._queue: deque[tuple[float, DriverCommand]] = deque()
        self._out_accel = 0.0
        self._out: DriverCommand = DriverCommand(0.0, decision="waiting to react")
        self._projectors: dict[str, PathProjector] = {}

    # -- the step --------------------------------------------------------------------------
    def step(self, obs: Observation) -> DriverCommand:
        self._queue.append((obs.t_s, self._decide(obs)))
        while self._queue and self._queue[0][0] <= obs.t_s - self.profile.reaction_time_s + 1e-9:
            self._out = self._queue.popleft()[1]
        cmd = self._out
        if cmd.emergency:
            self._out_accel = cmd.accel_mps2
            return cmd
        if obs.own.speed_mps < _MOVING_MPS and self._out_accel < 0.0:
            # At rest a negative command is the brake holding the car, not a deceleration the
            # drive must unwind: moving off starts from 0 (else a 9 m/s² AEB stop would take
            # 5 s at the jerk limit before the car could creep).
            self._out_accel = 0.0
        step = self.profile.jerk_max_mps3 * obs.dt_s
        self._out_accel = clip(cmd.accel_mps2, self._out_accel - step, self._out_accel + step)
        return DriverCommand(self._out_accel, decision=cmd.decision)

    def _decide(self, obs: Observation) -> DriverCommand:
        p = self.profile
        s, v = obs.own_s_m, max(obs.own.speed_mps, 0.0)
        v0 = min(obs.cruise_speed_mps, self._curve_limit(obs.route, s, s))
        a_free = idm_accel(p, v=v, v0=v0, gap_m=None)
        accel, decision = a_free, "cruising"

        def constrain(a: float, why: str) -> None:
            nonlocal accel, decision
            # A constraint names the decision only when it really holds the VUT back.
            if a < accel and a < a_free - _NOTICEABLE_MPS2:
                accel, decision = a, why
            accel = min(accel, a)

        a_curve = self._curve_braking(obs.route, s, v)
        if a_curve is not None:
            constrain(a_curve, "slowing for the curve")
        leader = self._leader(obs)
        if leader is not None:
            gap, dv, who = leader
            constrain(idm_accel(p, v=v, v0=v0, gap_m=gap, dv_mps=dv), f"following {who}")
        end_gap = obs.route.length_m - _ROUTE_END_MARGIN_M - s + p.standstill_gap_m
        constrain(idm_accel(p, v=v, v0=v0, gap_m=end_gap, dv_mps=v), "stopping at the route's end")

        zones = [z for o in obs.others.values() if (z := crossing_zone(obs.route, obs.own, s, o))]
        live = {z.other for z in zones}
        self._decision = {k: d for k, d in self._decision.items() if k in live}
        if self._emergency_for not in live:
            self._emergency_for = None
        for z in zones:
            if z.other not in self._decision and not self._in_decision_range(obs, z):
                continue
            choice = self._conflict_choice(obs, z)
            if choice == "emergency":
                return DriverCommand(
                    -p.emergency_decel_mps2,
                    emergency=True,
                    decision=f"emergency braking for {z.other}",
                )
            if choice == "yield":
                s_wait = z.s_in_m - p.wait_margin_m
                a_wait = idm_accel(p, v=v, v0=v0, gap_m=s_wait - s + p.standstill_gap_m, dv_mps=v)
                accel, decision = min(accel, a_wait), f"yielding to {z.other}"
            elif decision == "cruising":
                decision = {
                    "before": f"going before {z.other}",
                    "behind": f"passing behind {z.other}",
                    "committed": f"committed before {z.other}",
                }[choice]
        return DriverCommand(clip(accel, -p.max_decel_mps2, p.accel_mps2), decision=decision)

    # -- pieces ----------------------------------------------------------------------------
    def _curve_speeds(self, route: ReferencePath) -> FloatArray:
        """Curvature speed limit sqrt(a_lat / |kappa|) at every route sample (m/s), cached."""
        v_curve = self._curve_speed.get(id(route))
        if v_curve is None:
            kappa = np.maximum(np.abs(route.curvature), 1e-4)
            v_curve = np.sqrt(self.profile.lateral_accel_max_mps2 / kappa)
            self._curve_speed = {id(route): v_curve}
        return v_curve

    def _curve_limit(self, route: ReferencePath, s_from_m: float, s_to_m: float) -> float:
        """Lowest curvature speed limit between two arc lengths (m/s)."""
        v_curve = self._curve_speeds(route)
        lo, hi = np.searchsorted(route.s, [s_from_m, s_to_m])
        if hi <= lo:
            return float(np.interp(s_from_m, route.s, v_curve))
        return float(np.min(v_curve[lo:hi]))

    def _curve_braking(self, route: ReferencePath, s_m: float, v: float) -> float | None:
        """Deceleration needed to enter the curves ahead at their limit (m/s^2), or None.

        It starts braking once that exceeds ``_CURVE_ONSET`` of the comfortable deceleration,
        and plans to be at the limit a reaction-and-lag distance early, because the command
        only shows in the speed after the reaction delay and the powertrain's lag.
        """
        p = self.profile
        v_curve = self._curve_speeds(route)
        lo, hi = np.searchsorted(route.s, [s_m, s_m + _LOOKAHEAD_M])
        vc, dist = v_curve[lo:hi], route.s[lo:hi] - s_m
        faster = vc < v
        if not faster.any():
            return None
        lead = v * (p.reaction_time_s + _PLANT_LAG_S)
        need = (vc[faster] ** 2 - v**2) / (2 * np.maximum(dist[faster] - lead, 1.0))
        a_req = float(np.min(need))
        return a_req if a_req < -_CURVE_ONSET * p.comfort_decel_mps2 else None

    def _leader(self, obs: Observation) -> tuple[float, float, str] | None:
        """(gap m, approach speed m/s, id) of the nearest vehicle ahead in the VUT's lane."""
        best: tuple[float, float, str] | None = None
        for o in obs.others.values():
            proj = self._projectors.get(o.id)
            if proj is None or proj.path is not obs.route:
                proj = self._projectors[o.id] = PathProjector(obs.route)
            s_o, l_o = proj.project(o.x_m, o.y_m)
            dyaw = float(wrap_angle(o.yaw_rad - float(np.interp(s_o, obs.route.s, obs.route.yaw))))
            if s_o <= obs.own_s_m or abs(l_o) > 1.8 or abs(dyaw) > math.pi / 3:
                continue
            gap = s_o - obs.own_s_m - (obs.own.length_m + o.length_m) / 2
            dv = obs.own.speed_mps - o.speed_mps * math.cos(dyaw)
            if best is None or gap < best[0]:
                best = (gap, dv, o.id)
        return best

    def _in_decision_range(self, obs: Observation, z: ConflictZone) -> bool:
        """Close enough to the zone to judge its gap (see the module docstring, rule 0)."""
        p = self.profile
        v = max(obs.own.speed_mps, 0.0)
        to_wait = z.s_in_m - p.wait_margin_m - obs.own_s_m
        if to_wait <= self._stopping_m(v, p.comfort_decel_mps2) + p.standstill_gap_m:
            return True
        return self._own_times(obs, z)[0] <= p.decision_horizon_s

    def _own_times(self, obs: Observation, z: ConflictZone) -> tuple[float, float, float]:
        """Own time (s) to the waiting position, into the zone and out of it, driving on."""
        p = self.profile
        s, v = obs.own_s_m, max(obs.own.speed_mps, 0.0)
        v_pass = max(min(obs.cruise_speed_mps, self._curve_limit(obs.route, s, z.s_out_m)), 1.0)
        a, b = p.accel_mps2, p.comfort_decel_mps2
        return (
            time_to_cover(z.s_in_m - p.wait_margin_m - s, v, v_pass, a, b),
            time_to_cover(z.s_in_m - s, v, v_pass, a, b),
            time_to_cover(z.s_out_m - s, v, v_pass, a, b),
        )

    def _conflict_choice(self, obs: Observation, z: ConflictZone) -> str:
        """ "before", "behind", "yield", "committed" or "emergency" for one zone."""
        p = self.profile
        s, v = obs.own_s_m, max(obs.own.speed_mps, 0.0)
        if self._emergency_for == z.other:
            if v > 0.05:
                return "emergency"  # like AEB: once braking, it brakes to a standstill
            self._emergency_for = None  # at rest: wait for a gap
            self._decision[z.other] = "yield"
        previous = self._decision.get(z.other)
        choice = self._gap_choice(obs, z, previous)
        if previous == "committed" and choice == "before":
            choice = "committed"
        room = z.s_in_m - s
        can_brake = v >= _MOVING_MPS and self._stopping_m(v, p.emergency_decel_mps2) <= room
        if choice == "yield" and v > 0.0:
            s_wait = z.s_in_m - p.wait_margin_m
            decel = p.max_decel_mps2 if previous in (None, "yield") else p.comfort_decel_mps2
            if self._stopping_m(v, decel) > max(s_wait - s, 0.0) + 0.5:
                # It cannot stop at the waiting position as planned.
                if can_brake and (previous == "yield" or self._overlap(obs, z)):
                    choice = "emergency"
                elif previous in ("before", "behind", "committed"):
                    choice = "committed"
                else:
                    choice = "committed" if not self._overlap(obs, z) else "yield"
        elif choice in ("before", "behind") and can_brake:
            t_in = room / v
            if t_in < p.aeb_horizon_s and self._overlap(obs, z):
                choice = "emergency"
        if choice == "emergency":
            self._emergency_for = z.other
        self._decision[z.other] = choice
        return choice

    def _gap_choice(self, obs: Observation, z: ConflictZone, previous: str | None) -> str:
        """The gap-acceptance rules alone: "before", "behind" or "yield"."""
        p = self.profile
        s = obs.own_s_m
        if math.isinf(z.t_other_in_s):
            return "before"
        if previous == "committed":
            return "before"
        t_wait, t_enter, t_clear = self._own_times(obs, z)
        keep_before = _HYSTERESIS_S if previous == "before" else 0.0
        keep_behind = _HYSTERESIS_S if previous == "behind" else 0.0
        lag_ok = (
            s >= z.s_in_m - p.wait_margin_m
            or z.t_other_in_s - t_wait >= p.critical_gap_s - keep_before
        )
        margin_ok = z.t_other_in_s - t_clear >= p.min_clear_margin_s - keep_before
        if lag_ok and margin_ok:
            return "before"
        # Once yielding it waits for the other to pass rather than racing to slip behind it:
        # that is what stops a yield-accelerate-yield oscillation.
        if previous != "yield" and z.t_other_out_s + p.min_clear_margin_s <= t_enter + keep_behind:
            return "behind"
        return "yield"

    def _stopping_m(self, v: float, decel: float) -> float:
        """Distance to a standstill at ``decel``, counting the reaction delay and the brake
        build-up before the deceleration is there (m)."""
        return v * (self.profile.reaction_time_s + _PLANT_LAG_S) + v * v / (2 * decel)

    def _overlap(self, obs: Observation, z: ConflictZone) -> bool:
        """Would the occupancies overlap (within a margin) if the VUT held its speed?"""
        v = max(obs.own.speed_mps, 0.0)
        if v < _MOVING_MPS:
            return False
        t_in = max(z.s_in_m - obs.own_s_m, 0.0) / v
        t_out = (z.s_out_m - obs.own_s_m) / v
        return (t_in < z.t_other_out_s + _AEB_OVERLAP_MARGIN_S) and (
            z.t_other_in_s < t_out + _AEB_OVERLAP_MARGIN_S
        )
