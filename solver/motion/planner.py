"""SL/ST sampling motion planner and the safe-output gate.

ST (longitudinal): quartic s(t) candidates from the current [s, v, a] to end speeds sampled
around the game's state points at a few horizon times, held at constant speed afterwards; the
cost is the time-weighted squared distance to the game's s(t) plus jerk; a candidate is kept only
inside the limits and if it keeps the target clear of the conflict area around the VUT's
predicted passage.
SL (lateral): l(s) candidates that decay exponentially back to the lane centre over sampled
distances, along the chosen s(t): a vehicle moves across its lane only while it moves along it
(at a standstill the plan holds its offset), and an exponential in s is the same curve
whichever point it is replanned from, so the target, replanned every cycle from where it is,
drives one plan back to its lane (a shape that starts flat, such as a quintic, would start
anew every cycle and never leave the offset).
All candidates are evaluated at once (arrays over candidates x time) on the output grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.game.types import ConflictGeometry, GamePlan
from solver.risk import FloatArray
from solver.trajectory import Trajectory, TrajectoryError, TrajectoryLimits, validate

_DV_SAMPLES = np.array([-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0])
_T_FRACTIONS = (0.1, 0.2, 0.4, 0.7, 1.0)
_WEIGHT_DECAY_S = 1.5
"""Distance to the game's s(t) counts with weight exp(-t/1.5 s): the near future is executed,
the far one replanned."""
_LATERAL_DECAY_M = np.array([3.0, 5.0, 8.0])
"""Distances over which a lateral offset decays by 1/e: at most 9.5° off the path and a
curvature of 0.056 1/m at the start for the largest offset, 0.5 m."""
_CROSSING_WEIGHT = 100.0
"""Cost per s² of missing the game's crossing time of its threshold (m²/s², against the
distance term): the crossing time is the game's decision, and the decaying weight on s(t) alone
let a smoother candidate arrive 0.1 s late, every time, which the measured PET showed."""


def _crossing_times(s: FloatArray, v: FloatArray, t: FloatArray, theta: float) -> FloatArray:
    """Per candidate, when s(t) first reaches ``theta`` (interpolated between grid points; past
    the grid's end at the final speed, inf if standing short of it; 0 if already beyond)."""
    reached = s >= theta
    k = np.argmax(reached, axis=1)
    any_reached = reached[np.arange(len(s)), k]
    k0 = np.maximum(k - 1, 0)
    rows = np.arange(len(s))
    s_a, s_b = s[rows, k0], s[rows, k]
    frac = np.where(s_b > s_a, (theta - s_a) / np.maximum(s_b - s_a, 1e-12), 0.0)
    t_in = np.where(k == 0, 0.0, t[k0] + np.clip(frac, 0.0, 1.0) * (t[k] - t[k0]))
    v_end = v[:, -1]
    after = np.where(v_end > 1e-3, t[-1] + (theta - s[:, -1]) / np.maximum(v_end, 1e-3), np.inf)
    return np.asarray(np.where(any_reached, t_in, after))


def _quartics(
    s0: float, v0: float, a0: float, v_end: FloatArray, T: FloatArray, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """s, v, a (candidates x time) of the quartics with s(0)=s0, v(0)=v0, a(0)=a0, v(T)=v_end,
    a(T)=0, at constant speed after T.  ``v_end`` and ``T`` are per candidate (column vectors)."""
    c3 = (3.0 * (v_end - v0) - 2.0 * a0 * T) / (3.0 * T**2)
    c4 = (a0 * T - 2.0 * (v_end - v0)) / (4.0 * T**3)
    tt = np.minimum(t[None, :], T)
    s = s0 + v0 * tt + 0.5 * a0 * tt**2 + c3 * tt**3 + c4 * tt**4
    v = v0 + a0 * tt + 3.0 * c3 * tt**2 + 4.0 * c4 * tt**3
    a = a0 + 6.0 * c3 * tt + 12.0 * c4 * tt**2
    after = t[None, :] > T
    s = np.where(after, s + v_end * (t[None, :] - T), s)
    a = np.where(after, 0.0, a)
    return s, v, a


def game_track(game: GamePlan, t_rel: FloatArray, column: int) -> FloatArray:
    """The game's leader s (column 0) or l (column 2) at times t_rel (s from game.t_s): exact
    for its double integrator (constant acceleration within each step)."""
    dt = game.dt_s
    n = game.leader_controls.shape[0]
    k = np.clip(np.floor(t_rel / dt).astype(int), 0, n - 1)
    tau = t_rel - k * dt
    x = game.leader_states[k, column]
    xd = game.leader_states[k, column + 1]
    u = game.leader_controls[k, column // 2]
    return np.asarray(x + xd * tau + 0.5 * u * tau * tau)


def _game_profile(game: GamePlan, t_rel: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The game's leader plan on the output grid (constant acceleration within each step)."""
    dt, n = game.dt_s, game.leader_controls.shape[0]
    k = np.clip(np.floor(t_rel / dt).astype(int), 0, n - 1)
    u = game.leader_controls[k, 0]
    v = game.leader_states[k, 1] + u * (t_rel - k * dt)
    return game_track(game, t_rel, 0), v, u


def _stop_profile(
    s0: float, v0: float, decel: float, t_rel: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Braking at ``decel`` (> 0) to a standstill, then holding."""
    t_stop = max(v0, 0.0) / decel
    tt = np.minimum(t_rel, t_stop)
    return (
        s0 + v0 * tt - 0.5 * decel * tt * tt,
        np.maximum(v0 - decel * tt, 0.0),
        np.where(t_rel < t_stop, -decel, 0.0),
    )


class MotionPlanner:
    """Turns a ``GamePlan`` into a validated ``Trajectory`` (raises ``TrajectoryError``).

    ``output_dt_s`` is the spacing of the trajectory's points (the game's dt if None); it spans
    the game's horizon.  A candidate keeps the target ``clearance_m`` out of the conflict area
    from ``clearance_s`` before until ``clearance_s`` after the VUT's predicted passage (its
    occupancy, from the game's prediction of the VUT).
    """

    def __init__(
        self,
        limits: TrajectoryLimits,
        *,
        jerk_weight: float = 0.01,
        output_dt_s: float | None = None,
        clearance_m: float = 1.0,
        clearance_s: float = 1.0,
    ) -> None:
        self.limits = limits
        self._jerk_weight = jerk_weight
        self._output_dt_s = output_dt_s
        self._clearance_m, self._clearance_s = clearance_m, clearance_s

    def plan(
        self, game: GamePlan, geometry: ConflictGeometry, *, a0_mps2: float = 0.0
    ) -> Trajectory:
        n = game.leader_states.shape[0] - 1
        horizon = n * game.dt_s
        dt = self._output_dt_s or game.dt_s
        t_rel: FloatArray = dt * np.arange(round(horizon / dt) + 1, dtype=float)
        s0, v0 = game.leader_states[0, 0], game.leader_states[0, 1]
        s_game = game_track(game, t_rel, 0)
        lim = self.limits
        ends, T = [], []
        for frac in _T_FRACTIONS:
            k_end = max(1, round(frac * n))
            ends.append(np.clip(game.leader_states[k_end, 1] + _DV_SAMPLES, 0.0, lim.v_max_mps))
            T.append(np.full(len(_DV_SAMPLES), k_end * game.dt_s))
        v_end, T_end = np.concatenate(ends)[:, None], np.concatenate(T)[:, None]
        s, v, a = _quartics(s0, v0, a0_mps2, v_end, T_end, t_rel)
        # Three more that exist whatever the sampling misses: the game's own plan (within the
        # limits by construction, but with steps in acceleration), and braking to a standstill.
        rows = [
            _game_profile(game, t_rel),
            *(_stop_profile(s0, v0, f * abs(lim.a_min_mps2), t_rel) for f in (0.5, 1.0)),
        ]
        s = np.vstack([s, *(r[0] for r in rows)])
        v = np.vstack([v, *(r[1] for r in rows)])
        a = np.vstack([a, *(r[2] for r in rows)])
        tol = lim.tol
        ok = (
            np.all(v >= -tol, axis=1)
            & np.all(v <= lim.v_max_mps + tol, axis=1)
            & np.all(a >= lim.a_min_mps2 - tol, axis=1)
            & np.all(a <= lim.a_max_mps2 + tol, axis=1)
        )
        window = self._vut_window(game, geometry)
        if window is not None:
            margin, wait = self._clearance_m, self._clearance_s
            in_area = (s >= geometry.leader_in_m - margin) & (s <= geometry.leader_out_m)
            during = (t_rel >= window[0] - wait) & (t_rel <= window[1] + wait)
            # Already in the area when the passage begins: it may only leave it.
            inside_now = geometry.leader_in_m - margin <= s0 <= geometry.leader_out_m
            ok &= ~np.any(in_area & during[None, :], axis=1) | inside_now
        if not ok.any():
            raise TrajectoryError(
                f"motion planner at t = {game.t_s:.2f} s: no feasible ST candidate"
            )
        jerk = np.diff(a, axis=1) / dt
        weight = np.exp(-t_rel / _WEIGHT_DECAY_S)
        weight /= weight.sum()
        cost = (s - s_game) ** 2 @ weight + self._jerk_weight * np.mean(jerk**2, axis=1)
        T_game = game.chosen.leader_crossing_s
        if np.isfinite(T_game) and 0.0 < T_game <= horizon:
            theta = geometry.leader_out_m if game.strategy == "rush" else geometry.leader_in_m
            miss = _crossing_times(s, v, t_rel, theta) - T_game
            cost = cost + _CROSSING_WEIGHT * np.minimum(miss**2, 1e6)
        best = int(np.argmin(np.where(ok, cost, np.inf)))
        l = self._lateral(game, t_rel, s[best])
        # Candidates pass within the tolerance; what is sent is exactly inside (speeds >= 0).
        v_sent = np.clip(v[best], 0.0, lim.v_max_mps)
        traj = Trajectory(t0_s=game.t_s, dt_s=dt, s=s[best], l=l, v=v_sent, a=a[best])
        validate(traj, lim)
        return traj

    def stop(self, t_s: float, s_m: float, v_mps: float, *, horizon_s: float = 3.0) -> Trajectory:
        """Braking to a standstill at half the deceleration limit, then holding (validated)."""
        dt = self._output_dt_s or 0.1
        t_rel: FloatArray = dt * np.arange(round(horizon_s / dt) + 1, dtype=float)
        decel = 0.5 * abs(self.limits.a_min_mps2)
        v0 = float(np.clip(v_mps, 0.0, self.limits.v_max_mps))
        s, v, a = _stop_profile(s_m, v0, decel, t_rel)
        traj = Trajectory(t0_s=t_s, dt_s=dt, s=s, l=np.zeros_like(t_rel), v=v, a=a)
        validate(traj, self.limits)
        return traj

    def _lateral(self, game: GamePlan, t_rel: FloatArray, s: FloatArray) -> FloatArray:
        """l along the chosen s(t), the candidate closest to the game's l(t)."""
        travelled = np.maximum(s - s[0], 0.0)
        l = game.leader_states[0, 2] * np.exp(-travelled[None, :] / _LATERAL_DECAY_M[:, None])
        inside = np.max(np.abs(l), axis=1) <= self.limits.l_max_m + self.limits.tol
        if not inside.any():
            raise TrajectoryError(
                f"motion planner at t = {game.t_s:.2f} s: no lateral candidate in lane"
            )
        l_game = game_track(game, t_rel, 2)
        cost = np.mean((l - l_game) ** 2, axis=1) + 0.01 / _LATERAL_DECAY_M
        return np.asarray(l[int(np.argmin(np.where(inside, cost, np.inf)))])

    @staticmethod
    def _vut_window(game: GamePlan, geo: ConflictGeometry) -> tuple[float, float] | None:
        """When the VUT's predicted passage occupies the area (relative t, s).

        None if it does not within the horizon.
        """
        s_f = game.follower_states[:, 0]
        inside = (s_f >= geo.follower_in_m) & (s_f <= geo.follower_out_m)
        if not inside.any():
            return None
        idx = np.flatnonzero(inside)
        return float(idx[0] * game.dt_s), float(idx[-1] * game.dt_s)


@dataclass(frozen=True)
class SafeOutputResult:
    trajectory: Trajectory
    fallback: bool
    """True when the previous trajectory, shifted, was sent instead of a new one."""
    reason: str | None


class SafeOutput:
    """The last gate before the wire: only validated trajectories leave.

    ``accept`` takes the cycle's game plan (or None after a solver failure or timeout); on any
    failure it sends the previous trajectory shifted to t_s and counts the event (before any valid
    plan, a stop from the target's current state when that is given).
    """

    def __init__(self, motion: MotionPlanner) -> None:
        self._motion = motion
        self._last: Trajectory | None = None
        self.fallbacks = 0

    def reset(self) -> None:
        self._last, self.fallbacks = None, 0

    def override(self, traj: Trajectory) -> Trajectory:
        """Send ``traj`` instead of this cycle's plan (a standoff's hold or creep,
        solver.standoff), validated; it becomes what a later failure falls back to, so that a
        failed solve never revives a plan the override replaced."""
        validate(traj, self._motion.limits)
        self._last = traj
        return traj

    def accept(
        self,
        game: GamePlan | None,
        geometry: ConflictGeometry,
        t_s: float,
        reason: str | None = None,
        *,
        a0_mps2: float = 0.0,
        s_now_m: float | None = None,
        v_now_mps: float = 0.0,
    ) -> SafeOutputResult:
        if game is not None:
            try:
                traj = self._motion.plan(game, geometry, a0_mps2=a0_mps2)
                self._last = traj
                return SafeOutputResult(traj, fallback=False, reason=None)
            except TrajectoryError as err:
                reason = str(err)
        if self._last is None:
            if s_now_m is None:
                raise TrajectoryError(
                    f"safe output at t = {t_s:.2f} s: no valid plan yet ({reason})"
                )
            self._last = self._motion.stop(t_s, s_now_m, v_now_mps)
        shifted = self._last.shifted(t_s)
        validate(shifted, self._motion.limits)
        self._last = shifted
        self.fallbacks += 1
        return SafeOutputResult(shifted, fallback=True, reason=reason or "solver failure")
