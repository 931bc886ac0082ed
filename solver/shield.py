"""The safety shield: the last check on every trajectory a target is sent (issue 14, item 4).

Whatever made the trajectory — the game and its motion planner, a fallback (the previous plan
shifted, the compliant plan after δ), the baseline's trigger or a standoff's action — a target
never enters the conflict area while the VUT *could* be in it.  Pure: states and a trajectory
in, a trajectory out, time is an argument.

**What the VUT could do** (``ShieldConfig``): nothing is known of its driver, so the shield
takes the earlier of two VUTs.  One goes on as it is, at its measured acceleration (if
positive) up to its set speed, and never brakes: it may have decided to go and not look again.
The other *reacts*: for ``vut_reaction_s`` after now (plus its state's age) it may speed up at
``vut_accel_mps2`` (or its measured acceleration, if higher) towards its set speed, then brakes
at ``vut_brake_mps2``, a comfortable deceleration.  Its *reach* is the earliest time either
brings it within ``vut_margin_m`` of its entry of the area.  Braking no harder than
``vut_brake_mps2`` from now, its *latest exit* is when it is surely out again (never, if such
braking could stop it before it is out).

**When entering is safe.**  The trajectory crosses the guarded line (``stop_margin_m`` before
its entry) at t_in and leaves the area at t_out (extrapolated at its final speed past its end).
Entering is safe when the VUT's latest exit comes ``clear_margin_s`` before t_in (it has left,
or cannot but leave first), or when the VUT is before the area and its reach comes
``clear_margin_s`` after t_out, or never.  Otherwise the VUT could be in the area with it.

**What the shield sends** (``Shield.apply``):

- *pass* — the trajectory does not cross the guarded line (and its end can still stop behind
  it), or entering is safe: sent unchanged.
- *stop* — entering is not safe and the target can still stop before the area: the trajectory
  is followed as long as a stop behind the guarded line at ``target_brake_mps2`` remains
  possible (counting the target's lag and its braking's build-up, ``target_lag_s`` and
  ``target_jerk_mps3``, from the acceleration it executes), then it brakes, jerk-limited.  If
  that is too late already, it brakes now at the target's own limit
  (``TrajectoryLimits.a_min_mps2``), behind the line or at least before the entry.
- *commit* — the target cannot stop before the area within its limits any more (or is in it):
  it clears the area as fast as its limits allow (full acceleration up to its top speed).
  Standing or braking inside the VUT's path would keep it there longest; once it cannot stay
  out, the shortest occupancy is the least exposure (docs/method.md §11 argues the rule).

The invariant this keeps: every trajectory that leaves the cloud, executed to its end, has the
target enter the area only when entering was safe at the time it was sent, or when it was
already committed.  Since every cycle's trajectory passes the shield, a target that is not
committed can always still stop before the area.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from solver.geometry import FloatArray
from solver.trajectory import Trajectory, TrajectoryLimits, validate

ShieldAction = Literal["pass", "stop", "commit"]

_MOVING_MPS = 0.05
"""A trajectory ending slower than this stands where it ends (m/s)."""


class ShieldError(ValueError):
    """A shield parameter or input outside its domain."""


@dataclass(frozen=True)
class ShieldConfig:
    """The shield's assumptions about the VUT and its margins (SI units)."""

    vut_reaction_s: float = 1.0
    """How long the VUT may take to react to the target (s): a driver's perception-reaction
    time to an unexpected event is 1-1.5 s (Green 2000), an ADS's cycle plus actuation ~0.5 s."""
    vut_accel_mps2: float = 2.0
    """The most the VUT is assumed to accelerate before it reacts (m/s²; its measured
    acceleration if higher): a brisk start of a passenger car."""
    vut_brake_mps2: float = 3.0
    """The deceleration the VUT is assumed to brake at once it reacts (m/s²): comfortable,
    well below a car's 6-9 m/s², so the shield does not count on an emergency stop."""
    vut_speed_max_mps: float = 8.0
    """The VUT is not assumed to accelerate beyond this speed while it reacts (m/s; nor beyond
    its measured speed, if higher): its set speed, which the run gives it (``RunLoop`` puts the
    run's ``vut_cruise_speed_mps`` here).  An ADS or a driver at its set speed holds it."""
    vut_margin_m: float = 0.5
    """The VUT counts as in the area this far before its entry (m): its lateral offset and
    heading, which its occupancy interval (on its path) does not see."""
    clear_margin_s: float = 0.3
    """The target must have left the area at least this long before the VUT could reach it (s):
    the target's tracking error along its path at 3 m/s is ~0.1 m (0.03 s), its state's age
    at 20 Hz up to 0.05 s, plus room."""
    stop_margin_m: float = 1.0
    """The guarded line is this far before the target's entry (m): a target that is not allowed
    in stops behind it, and crossing it counts as entering.  Covers the chassis's overshoot of
    a planned stop (~0.1-0.2 m) and a turning VUT's footprint outside its corridor: its heading
    lags its path by up to ~0.13 rad in the turn, which puts a corner 0.3 m beyond (measured in
    lockstep: a target stopped 0.15 m before its entry still touched the turning VUT)."""
    target_brake_mps2: float = 2.0
    """The deceleration a planned stop uses (m/s²): comfortable for the target, below its
    limit, so that braking later at up to the limit stays possible."""
    target_jerk_mps3: float = 3.0
    """How fast the target's braking builds up (m/s³): a stop is planned, and its distance
    counted, with the deceleration ramped at this rate from the current acceleration.  Below the
    simulated chassis's 4 m/s³ (sim/chassis.py): a trajectory that steps from +2 to -3 m/s²
    is not what the target does (measured: 1 m/s² in the first 0.6 s, a 0.4 m overshoot)."""
    target_lag_s: float = 0.3
    """The target's drive responds this late (s, the chassis's 0.3 s): a stop's distance counts
    this long at the current speed and acceleration before braking begins."""

    def __post_init__(self) -> None:
        values = (
            self.vut_reaction_s,
            self.vut_accel_mps2,
            self.vut_brake_mps2,
            self.vut_speed_max_mps,
            self.vut_margin_m,
            self.clear_margin_s,
            self.stop_margin_m,
            self.target_brake_mps2,
            self.target_jerk_mps3,
            self.target_lag_s,
        )
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            raise ShieldError(f"shield: every parameter must be finite and >= 0, got {self}")
        if (
            self.vut_brake_mps2 <= 0.0
            or self.target_brake_mps2 <= 0.0
            or (self.target_jerk_mps3 <= 0.0)
        ):
            raise ShieldError("shield: braking decelerations must be positive")


@dataclass(frozen=True)
class VutState:
    """The VUT as last measured, relative to its occupancy of the conflict area (its own path)."""

    t_s: float
    """When this state was measured (the caller's clock)."""
    s_m: float
    speed_mps: float
    s_in_m: float
    """Arc length at which its footprint enters the area."""
    s_out_m: float
    """Arc length at which its footprint has left the area."""
    accel_mps2: float = 0.0
    """Its measured acceleration (m/s²)."""

    def __post_init__(self) -> None:
        if not all(
            math.isfinite(v)
            for v in (self.t_s, self.s_m, self.speed_mps, self.s_in_m, self.s_out_m)
        ):
            raise ShieldError(f"shield: non-finite VUT state {self}")

    @property
    def passed(self) -> bool:
        return self.s_m >= self.s_out_m


@dataclass(frozen=True)
class Area:
    """The target's occupancy of the conflict area: arc lengths on its own path (m)."""

    s_in_m: float
    s_out_m: float


@dataclass(frozen=True)
class ShieldResult:
    trajectory: Trajectory
    action: ShieldAction
    reason: str | None = None
    """Why the trajectory was replaced (None for "pass")."""
    entry_s: float | None = None
    """When the trajectory given to the shield entered the area (its clock), if it did."""
    vut_reach_s: float | None = None
    """When the VUT's worst case reaches the area (its clock); None if never or not needed."""
    departs_s: float | None = None
    """When the trajectory sent departs from the one given (its clock; None for "pass")."""


def vut_reach_time(vut: VutState, t_s: float, cfg: ShieldConfig) -> float:
    """The earliest time at which the VUT could come within ``vut_margin_m`` of its entry:
    the earlier of a VUT that goes on as it is (``vut_arrival_time``: it may have decided to
    go and not react at all) and one that may speed up before it reacts
    (``vut_reaction_reach``)."""
    return min(vut_arrival_time(vut, cfg), vut_reaction_reach(vut, t_s, cfg))


def vut_arrival_time(vut: VutState, cfg: ShieldConfig) -> float:
    """When the VUT comes within ``vut_margin_m`` of its entry if it goes on as it is: at its
    measured acceleration (if positive; no braking assumed) up to its set speed; ``vut.t_s`` if
    it is there already, ``inf`` if it stands."""
    d = vut.s_in_m - cfg.vut_margin_m - vut.s_m
    if d <= 0.0:
        return vut.t_s
    v0, a = max(vut.speed_mps, 0.0), max(vut.accel_mps2, 0.0)
    if a < 1e-6:  # a sensor's noise, not an acceleration (and no division by it)
        return vut.t_s + d / v0 if v0 > 0.0 else math.inf
    v_cap = max(cfg.vut_speed_max_mps, v0)
    t_cap = (v_cap - v0) / a
    d_cap = v0 * t_cap + 0.5 * a * t_cap * t_cap
    if d <= d_cap:
        return vut.t_s + (-v0 + math.sqrt(v0 * v0 + 2.0 * a * d)) / a
    return vut.t_s + t_cap + (d - d_cap) / v_cap


def vut_reaction_reach(vut: VutState, t_s: float, cfg: ShieldConfig) -> float:
    """The earliest time (the caller's clock) at which the VUT's worst case comes within
    ``vut_margin_m`` of its entry: it accelerates until ``vut_reaction_s`` after ``t_s``, then
    brakes at ``vut_brake_mps2``.  ``inf`` if it stops short; ``vut.t_s`` if it is already there.
    """
    d = vut.s_in_m - cfg.vut_margin_m - vut.s_m
    if d <= 0.0:
        return vut.t_s
    v0 = max(vut.speed_mps, 0.0)
    a = max(cfg.vut_accel_mps2, vut.accel_mps2)
    v_cap = max(cfg.vut_speed_max_mps, v0)
    react = max(t_s - vut.t_s, 0.0) + cfg.vut_reaction_s
    # Phase 1: accelerating (up to the cap) for `react` seconds.
    t_cap = (v_cap - v0) / a if a > 0.0 else math.inf
    t_acc = min(react, t_cap)
    d_acc = v0 * t_acc + 0.5 * a * t_acc * t_acc
    if d_acc >= d:
        if a > 0.0:
            return vut.t_s + (-v0 + math.sqrt(v0 * v0 + 2.0 * a * d)) / a
        return vut.t_s + d / v0
    v1 = v0 + a * t_acc
    d_hold = v1 * (react - t_acc)
    if d_acc + d_hold >= d:
        return vut.t_s + t_acc + (d - d_acc) / v1
    # Phase 2: braking.
    rest = d - d_acc - d_hold
    b = cfg.vut_brake_mps2
    disc = v1 * v1 - 2.0 * b * rest
    if disc < 0.0:
        return math.inf
    return vut.t_s + react + (v1 - math.sqrt(disc)) / b


def vut_latest_exit(vut: VutState, cfg: ShieldConfig) -> float:
    """The latest time (the caller's clock) at which the VUT has left the area, ``vut_margin_m``
    beyond its exit, if it brakes no harder than ``vut_brake_mps2`` from its latest state on;
    ``inf`` if braking at that rate could stop it before it is out (in the area or before it),
    ``-inf`` if it has left."""
    if vut.passed:
        return -math.inf
    rest = vut.s_out_m + cfg.vut_margin_m - vut.s_m
    v, b = max(vut.speed_mps, 0.0), cfg.vut_brake_mps2
    disc = v * v - 2.0 * b * rest
    if disc <= 0.0:
        return math.inf
    return vut.t_s + (v - math.sqrt(disc)) / b


def stop_distance(v: FloatArray, a: FloatArray, brake: float, cfg: ShieldConfig) -> FloatArray:
    """Distance to rest from speed ``v`` and acceleration ``a`` (arrays, m/s and m/s²): the
    target's lag at its current speed and acceleration (a rising speed counted, a falling one
    not), then its deceleration ramped at ``target_jerk_mps3`` from there to ``brake``."""
    v, a = np.maximum(np.asarray(v, dtype=float), 0.0), np.asarray(a, dtype=float)
    lag = cfg.target_lag_s
    a_up = np.maximum(a, 0.0)
    d = v * lag + 0.5 * a_up * lag * lag
    v = v + a_up * lag
    a_r = np.minimum(a, np.maximum(a, -brake))
    j = cfg.target_jerk_mps3
    t1 = np.maximum(a_r + brake, 0.0) / j
    # Speed during the ramp v + a_r t - j t²/2: does it reach 0 within it?
    disc = a_r * a_r + 2.0 * j * v
    t0 = (a_r + np.sqrt(np.maximum(disc, 0.0))) / j
    t_ramp = np.minimum(t1, t0)
    d_ramp = v * t_ramp + 0.5 * a_r * t_ramp**2 - j * t_ramp**3 / 6.0
    v1 = np.maximum(v + a_r * t_ramp - 0.5 * j * t_ramp**2, 0.0)
    return np.asarray(d + d_ramp + v1 * v1 / (2.0 * brake))


def _crossing(traj: Trajectory, mark: float, *, strict: bool = False) -> float:
    """When the trajectory's s first reaches ``mark`` (its clock; with ``strict``, first goes
    beyond it by more than a micrometre: a stop exactly at the mark does not cross it); past its
    end at its final speed; inf if it stands short of it."""
    s, t = traj.s, traj.t
    if strict:
        mark += 1e-6
    if s[0] >= mark:
        return float(t[0])
    k = int(np.argmax(s >= mark))
    if s[k] >= mark:
        s0, s1 = s[k - 1], s[k]
        return float(t[k - 1] + (mark - s0) / max(s1 - s0, 1e-12) * (t[k] - t[k - 1]))
    v_end = float(traj.v[-1])
    if v_end < _MOVING_MPS:
        return math.inf
    return float(t[-1] + (mark - s[-1]) / v_end)


class Shield:
    """Applies the rule to one target's trajectories (``apply`` every cycle)."""

    def __init__(self, limits: TrajectoryLimits, config: ShieldConfig | None = None) -> None:
        self.limits = limits
        self.config = config or ShieldConfig()
        if self.config.target_brake_mps2 > abs(limits.a_min_mps2) + limits.tol:
            raise ShieldError(
                f"shield: a planned stop at {self.config.target_brake_mps2} m/s² exceeds the "
                f"target's limit of {abs(limits.a_min_mps2)} m/s²"
            )

    def entry_safe(self, entry_s: float, exit_s: float, vut: VutState, t_s: float) -> bool:
        """Whether a target in the area from ``entry_s`` to ``exit_s`` cannot meet the VUT."""
        cfg = self.config
        if vut_latest_exit(vut, cfg) + cfg.clear_margin_s <= entry_s:
            return True  # it has left, or cannot but leave before the target comes
        if vut.s_m >= vut.s_in_m:
            return False
        return vut_reach_time(vut, t_s, cfg) >= exit_s + cfg.clear_margin_s

    def apply(
        self,
        traj: Trajectory,
        area: Area,
        vut: VutState | None,
        t_s: float,
        *,
        a_now_mps2: float | None = None,
    ) -> ShieldResult:
        """The trajectory to send instead of ``traj`` (``traj`` itself when it is safe).

        ``traj`` starts at the target's current state; ``a_now_mps2`` is the acceleration the
        target is executing now (the previous trajectory's; ``traj.a[0]`` if None): a stop
        that begins now ramps from there, not from what the new plan asks.  ``vut`` None (no
        state yet) counts as a VUT that could be anywhere: the target is kept out of the area.
        """
        a0 = float(traj.a[0])
        if a_now_mps2 is not None and math.isfinite(a_now_mps2):
            a0 = float(np.clip(a_now_mps2, self.limits.a_min_mps2, self.limits.a_max_mps2))
        s0, v0 = float(traj.s[0]), float(traj.v[0])
        if s0 >= area.s_out_m:
            return ShieldResult(traj, "pass")
        # The guarded line: a target that stays behind it is out of the VUT's way whatever the
        # VUT's footprint does (its heading off its path, the target's overshoot of a stop).
        guard = area.s_in_m - self.config.stop_margin_m
        entry = _crossing(traj, guard, strict=True)
        brake_max = abs(self.limits.a_min_mps2)
        if not math.isfinite(entry):
            # It never crosses the line, if its end can still stop behind it (past its end the
            # chassis stops; after a lost link, at its own stop deceleration).
            end_s, end_v = float(traj.s[-1]), max(float(traj.v[-1]), 0.0)
            if end_s + end_v * end_v / (2.0 * brake_max) <= guard + self.limits.tol:
                return ShieldResult(traj, "pass")
            entry = float(traj.t[-1])
        exit_ = _crossing(traj, area.s_out_m)
        reach = None
        if vut is not None:
            reach = vut_reach_time(vut, t_s, self.config)
            if self.entry_safe(entry, exit_, vut, t_s):
                return ShieldResult(traj, "pass", entry_s=entry, vut_reach_s=reach)
        why = (
            "no VUT state"
            if vut is None
            else "the VUT is in the area"
            if vut.s_m >= vut.s_in_m
            else f"the VUT could reach the area at {reach:.2f} s"
        )
        stopped = self._stop(traj, area, brake_max, a0) if s0 < area.s_in_m else None
        if stopped is not None:
            departs = stopped.t[int(np.argmax(np.abs(stopped.a - traj.a) > 1e-9))]
            return ShieldResult(
                stopped, "stop", f"stop before the area: {why}", entry, reach, float(departs)
            )
        cleared = self._commit(traj, v0)
        return ShieldResult(
            cleared, "commit", f"committed, clearing: {why}", entry, reach, float(traj.t[0])
        )

    def _stop(self, traj: Trajectory, area: Area, brake_max: float, a0: float) -> Trajectory | None:
        """``traj`` followed while a comfortable stop behind the guarded line remains possible,
        then that stop; else a stop now at up to the limit (behind the line, or before the entry
        itself); None if the target cannot stop before the entry within its limits."""
        cfg, lim = self.config, self.limits
        s = np.asarray(traj.s, dtype=float)
        v, a = np.maximum(np.asarray(traj.v, dtype=float), 0.0), np.array(traj.a, dtype=float)
        a[0] = a0
        guard = area.s_in_m - cfg.stop_margin_m
        ok = s + stop_distance(v, a, cfg.target_brake_mps2, cfg) <= guard
        if ok[0]:
            k = int(np.argmin(ok)) - 1 if not ok.all() else len(ok) - 1
            return self._braking(traj, k, cfg.target_brake_mps2, a0)
        # Too late for a comfortable stop: brake now, at up to the limit.
        for goal in (guard, area.s_in_m):
            if s[0] + float(stop_distance(v[:1], a[:1], brake_max, cfg)[0]) <= goal + lim.tol:
                return self._braking(traj, 0, brake_max, a0)
        return None

    def _braking(self, traj: Trajectory, k: int, brake: float, a0: float) -> Trajectory:
        """Points 0..k of ``traj``, then from point k the deceleration ramped at
        ``target_jerk_mps3`` to ``brake`` until rest (held there), on the same grid; l held."""
        n, dt = len(traj.t), traj.dt_s
        s, v, a = (np.array(x, dtype=float) for x in (traj.s, traj.v, traj.a))
        l = np.array(traj.l, dtype=float)
        j = self.config.target_jerk_mps3
        sub = 10
        h = dt / sub
        a[0] = a0
        s_k, v_k, a_k = s[k], max(v[k], 0.0), min(a[k], self.limits.a_max_mps2)
        for i in range(k, n):
            s[i], v[i] = s_k, v_k
            a_next = max(a_k - j * dt, -brake)
            a[i] = 0.0 if v_k <= 0.0 else a_next
            for _ in range(sub):
                if v_k <= 0.0:
                    v_k = 0.0
                    break
                a_k = max(a_k - j * h, -brake)
                v_new = max(v_k + a_k * h, 0.0)
                s_k += 0.5 * (v_k + v_new) * h
                v_k = v_new
        l[k:] = l[k]
        out = Trajectory(t0_s=traj.t0_s, dt_s=dt, s=s, l=l, v=v, a=a)
        validate(out, self.limits)
        return out

    def _commit(self, traj: Trajectory, v0: float) -> Trajectory:
        """Full acceleration to the top speed from the current state: the shortest time in the
        area the target's limits allow."""
        lim = self.limits
        n, dt = len(traj.t), traj.dt_s
        a_max, v_max = lim.a_max_mps2, lim.v_max_mps
        v_start = float(np.clip(v0, 0.0, v_max))
        tau = dt * np.arange(n, dtype=float)
        t_top = (v_max - v_start) / a_max
        tt = np.minimum(tau, t_top)
        s = traj.s[0] + v_start * tt + 0.5 * a_max * tt * tt + v_max * np.maximum(tau - t_top, 0.0)
        v = np.minimum(v_start + a_max * tau, v_max)
        a = np.where(tau < t_top, a_max, 0.0)
        out = Trajectory(t0_s=traj.t0_s, dt_s=dt, s=s, l=np.array(traj.l, dtype=float), v=v, a=a)
        validate(out, lim)
        return out
