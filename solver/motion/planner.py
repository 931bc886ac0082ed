"""SL/ST sampling motion planner and the safe-output gate.

ST (longitudinal): quartic s(t) candidates from the current [s, v, a] to end speeds sampled
around the game's state points at a few horizon times, held at constant speed afterwards; the
cost is the squared distance to the game's s(t) plus jerk; a candidate is kept only inside the
limits and if the target is never in the conflict area while the VUT's predicted passage is.
SL (lateral): quintic l(t) candidates back to the lane centre over sampled durations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.game.types import ConflictGeometry, GamePlan
from solver.motion.trajectory import Trajectory, TrajectoryError, TrajectoryLimits, validate
from solver.risk import FloatArray

_DV_SAMPLES = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
_T_FRACTIONS = (0.4, 0.7, 1.0)
_TL_SAMPLES_S = (1.5, 2.5, 4.0)


def _quartic(
    s0: float, v0: float, a0: float, v_end: float, T: float, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """s, v, a of the quartic with s(0)=s0, v(0)=v0, a(0)=a0, v(T)=v_end, a(T)=0.

    Constant speed after T.
    """
    c3 = (3.0 * (v_end - v0) - 2.0 * a0 * T) / (3.0 * T**2)
    c4 = (a0 * T - 2.0 * (v_end - v0)) / (4.0 * T**3)
    tt = np.minimum(t, T)
    s = s0 + v0 * tt + 0.5 * a0 * tt**2 + c3 * tt**3 + c4 * tt**4
    v = v0 + a0 * tt + 3 * c3 * tt**2 + 4 * c4 * tt**3
    a = a0 + 6 * c3 * tt + 12 * c4 * tt**2
    after = t > T
    s = np.where(after, s + v_end * (t - T), s)
    a = np.where(after, 0.0, a)
    return s, v, a


def _quintic_to_zero(l0: float, ld0: float, T: float, t: FloatArray) -> FloatArray:
    """l(t) of the quintic from (l0, ld0, 0) to (0, 0, 0) at T, zero afterwards."""
    tt = np.minimum(t, T) / T
    # Hermite basis for position and velocity with zero end conditions and zero accelerations.
    h0 = 1 - 10 * tt**3 + 15 * tt**4 - 6 * tt**5
    h1 = (tt - 6 * tt**3 + 8 * tt**4 - 3 * tt**5) * T
    return np.where(t >= T, 0.0, l0 * h0 + ld0 * h1)


class MotionPlanner:
    """Turns a ``GamePlan`` into a validated ``Trajectory`` (raises ``TrajectoryError``)."""

    def __init__(self, limits: TrajectoryLimits, *, jerk_weight: float = 0.05) -> None:
        self.limits = limits
        self._jerk_weight = jerk_weight

    def plan(
        self, game: GamePlan, geometry: ConflictGeometry, *, a0_mps2: float = 0.0
    ) -> Trajectory:
        n = game.leader_states.shape[0] - 1
        dt = game.dt_s
        t_rel = dt * np.arange(n + 1)
        s0, v0 = game.leader_states[0, 0], game.leader_states[0, 1]
        s_game = game.leader_states[:, 0]
        vut_in = self._vut_window(game, geometry, t_rel)
        best, best_cost = None, np.inf
        lim = self.limits
        for frac in _T_FRACTIONS:
            k_end = max(1, round(frac * n))
            T = k_end * dt
            for dv in _DV_SAMPLES:
                v_end = float(np.clip(game.leader_states[k_end, 1] + dv, 0.0, lim.v_max_mps))
                s, v, a = _quartic(s0, v0, a0_mps2, v_end, T, t_rel)
                if np.any(v < -lim.tol) or np.any(v > lim.v_max_mps + lim.tol):
                    continue
                if np.any(a < lim.a_min_mps2 - lim.tol) or np.any(a > lim.a_max_mps2 + lim.tol):
                    continue
                if vut_in is not None and self._collides(s, t_rel, vut_in, geometry):
                    continue
                jerk = np.diff(a) / dt
                cost = float(np.mean((s - s_game) ** 2) + self._jerk_weight * np.mean(jerk**2))
                if cost < best_cost:
                    best, best_cost = (s, v, a), cost
        if best is None:
            raise TrajectoryError(
                f"motion planner at t = {game.t_s:.2f} s: no feasible ST candidate"
            )
        l = self._lateral(game, t_rel)
        traj = Trajectory(t=game.t_s + t_rel, s=best[0], l=l, v=best[1], a=best[2])
        validate(traj, lim)
        return traj

    def _lateral(self, game: GamePlan, t_rel: FloatArray) -> FloatArray:
        l0, ld0 = game.leader_states[0, 2], game.leader_states[0, 3]
        best, best_cost = None, np.inf
        for T in _TL_SAMPLES_S:
            l = _quintic_to_zero(l0, ld0, T, t_rel)
            if np.max(np.abs(l)) > self.limits.l_max_m + self.limits.tol:
                continue
            cost = float(np.mean((l - game.leader_states[:, 2]) ** 2)) + 0.01 / T
            if cost < best_cost:
                best, best_cost = l, cost
        if best is None:
            raise TrajectoryError(
                f"motion planner at t = {game.t_s:.2f} s: no lateral candidate in lane"
            )
        return best

    @staticmethod
    def _vut_window(
        game: GamePlan, geo: ConflictGeometry, t_rel: FloatArray
    ) -> tuple[float, float] | None:
        """When the VUT's predicted passage occupies the area (relative t, s).

        None if it does not within the horizon.
        """
        s_f = game.follower_states[:, 0]
        inside = (s_f >= geo.follower_in_m) & (s_f <= geo.follower_out_m)
        if not inside.any():
            return None
        idx = np.flatnonzero(inside)
        return float(t_rel[idx[0]]), float(t_rel[idx[-1]])

    @staticmethod
    def _collides(
        s: FloatArray, t_rel: FloatArray, window: tuple[float, float], geo: ConflictGeometry
    ) -> bool:
        in_area = (s >= geo.leader_in_m) & (s <= geo.leader_out_m)
        during = (t_rel >= window[0]) & (t_rel <= window[1])
        return bool(np.any(in_area & during))


@dataclass(frozen=True)
class SafeOutputResult:
    trajectory: Trajectory
    fallback: bool
    """True when the previous trajectory, shifted, was sent instead of a new one."""
    reason: str | None


class SafeOutput:
    """The last gate before the wire: only validated trajectories leave.

    ``accept`` takes the cycle's game plan (or None after a solver failure or timeout); on any
    failure it sends the previous trajectory shifted to t_s and counts the event.
    """

    def __init__(self, motion: MotionPlanner) -> None:
        self._motion = motion
        self._last: Trajectory | None = None
        self.fallbacks = 0

    def reset(self) -> None:
        self._last, self.fallbacks = None, 0

    def accept(
        self,
        game: GamePlan | None,
        geometry: ConflictGeometry,
        t_s: float,
        reason: str | None = None,
    ) -> SafeOutputResult:
        if game is not None:
            try:
                traj = self._motion.plan(game, geometry)
                self._last = traj
                return SafeOutputResult(traj, fallback=False, reason=None)
            except TrajectoryError as err:
                reason = str(err)
        if self._last is None:
            raise TrajectoryError(f"safe output at t = {t_s:.2f} s: no valid plan yet ({reason})")
        shifted = self._last.shifted(t_s)
        validate(shifted, self._motion.limits)
        self._last = shifted
        self.fallbacks += 1
        return SafeOutputResult(shifted, fallback=True, reason=reason or "solver failure")
