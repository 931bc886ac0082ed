"""Value types of the game: states, conflict geometry, configuration and the plan.

All frozen dataclasses, validated at construction.  Frenet coordinates as in the paper (Eq. 3):
s along the participant's own reference path (m), l lateral offset from it (m, left positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from solver.risk import TABLE_I, FloatArray, UtilityWeights

Strategy = Literal["rush", "yield"]
"""The target's strategy σ: "rush" = the target passes the conflict area first (ψ < 0),
"yield" = the target lets the VUT pass first (ψ > 0)."""

STRATEGIES: tuple[Strategy, Strategy] = ("rush", "yield")


class GameError(ValueError):
    """An input to the game outside its domain (a field engineer can read the message)."""


def _finite(name: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise GameError(f"{name}: non-finite value in {values}")


@dataclass(frozen=True)
class FrenetState:
    """x = [s, s_dot, l, l_dot] of one participant on its own reference path (paper Eq. 3)."""

    s_m: float
    s_dot_mps: float
    l_m: float = 0.0
    l_dot_mps: float = 0.0

    def __post_init__(self) -> None:
        _finite("FrenetState", self.s_m, self.s_dot_mps, self.l_m, self.l_dot_mps)

    def as_array(self) -> FloatArray:
        return np.array([self.s_m, self.s_dot_mps, self.l_m, self.l_dot_mps], dtype=float)


@dataclass(frozen=True)
class ConflictGeometry:
    """Where each vehicle occupies the conflict area, in arc length along its own path.

    The follower (the VUT) is in the area while s_F in [follower_in_m, follower_out_m], the leader
    (the target) while s_L in [leader_in_m, leader_out_m].  ``leader_l_max_m`` bounds the target's
    lateral offset |l| (lane half-width minus half the target's width).
    """

    follower_in_m: float
    follower_out_m: float
    leader_in_m: float
    leader_out_m: float
    leader_l_max_m: float = 0.5

    def __post_init__(self) -> None:
        _finite(
            "ConflictGeometry",
            self.follower_in_m,
            self.follower_out_m,
            self.leader_in_m,
            self.leader_out_m,
            self.leader_l_max_m,
        )
        if not self.follower_out_m > self.follower_in_m:
            raise GameError(
                f"conflict geometry: VUT leaves the area at s = {self.follower_out_m} m, "
                f"not after it enters at {self.follower_in_m} m"
            )
        if not self.leader_out_m > self.leader_in_m:
            raise GameError(
                f"conflict geometry: target leaves the area at s = {self.leader_out_m} m, "
                f"not after it enters at {self.leader_in_m} m"
            )
        if self.leader_l_max_m < 0.0:
            raise GameError(f"conflict geometry: leader_l_max_m = {self.leader_l_max_m} < 0")


@dataclass(frozen=True)
class PlayerLimits:
    """Motion limits and reference speed of one player (SI units).

    u in [a_min, a_max] for s_ddot, |l_ddot| <= a_lat_max, s_dot in [0, v_max], |l_dot| <= v_lat_max
    (paper Eq. 13's bounds; the lateral ones are our reading, see docs/method.md).
    """

    a_min_mps2: float = -3.0
    a_max_mps2: float = 3.0
    v_max_mps: float = 8.0
    v_ref_mps: float = 3.0
    a_lat_max_mps2: float = 1.0
    v_lat_max_mps: float = 1.0

    def __post_init__(self) -> None:
        _finite(
            "PlayerLimits",
            self.a_min_mps2,
            self.a_max_mps2,
            self.v_max_mps,
            self.v_ref_mps,
            self.a_lat_max_mps2,
            self.v_lat_max_mps,
        )
        if not (self.a_min_mps2 < 0.0 < self.a_max_mps2):
            raise GameError(
                f"limits: need a_min < 0 < a_max, got {self.a_min_mps2}, {self.a_max_mps2}"
            )
        if not (self.v_max_mps > 0.0 and 0.0 <= self.v_ref_mps <= self.v_max_mps):
            raise GameError(
                f"limits: need 0 <= v_ref <= v_max, got {self.v_ref_mps}, {self.v_max_mps}"
            )
        if self.a_lat_max_mps2 <= 0.0 or self.v_lat_max_mps <= 0.0:
            raise GameError("limits: lateral bounds must be positive")


@dataclass(frozen=True)
class SolverOptions:
    """Numerical settings of the KKT NLP (see docs/method.md for why each is what it is).

    A warm-started cycle runs ``warm_plugin`` (fatrop by default: it exploits the stage structure
    and converges in ~3 iterations from the shifted previous solution).  A cold start (first
    cycle, after a failure, or when the warm start no longer matches the situation) runs IPOPT,
    which is slower but robust from a poor initial guess and honours a wall-time cap.
    """

    warm_plugin: Literal["fatrop", "ipopt"] = "ipopt"
    max_iter_warm: int = 30
    max_iter_cold: int = 200
    max_wall_s: float = 0.05
    """Budget of one warm strategy solve (s); a slower solve counts as failed (timeout)."""
    max_wall_cold_s: float = 1.0
    """Budget of one cold strategy solve (s), enforced by IPOPT itself."""
    tol: float = 1e-6
    fb_epsilon: float = 1e-5
    """Smoothing of the Fischer-Burmeister function: g·μ = fb_epsilon at a solution."""
    mu_init_warm: float = 1e-7
    """Initial barrier parameter of a warm-started solve (only variable bounds carry a barrier)."""
    mu_init_cold: float = 1e-1
    time_smoothing: float = 0.05
    """Width of the smoothed clip in the crossing-time interpolation (fraction of one step)."""
    ramp_width_m: float = 0.5
    """Width of the smoothed max(0, ·) in the follower's safety bound (m)."""
    speed_floor_mps: float = 0.5
    """Speed assumed for crossings extrapolated beyond the horizon at (near) standstill."""
    warm_start_max_jump_m: float = 2.0
    warm_start_max_jump_mps: float = 1.0
    """A warm start whose shifted initial state is further than this from the measured one (either
    vehicle) is discarded for a cold start."""

    def __post_init__(self) -> None:
        if min(self.max_iter_warm, self.max_iter_cold) < 1 or self.tol <= 0.0:
            raise GameError("solver options: iteration limits and tol must be positive")
        if self.max_wall_s <= 0.0 or self.max_wall_cold_s <= 0.0:
            raise GameError("solver options: wall-time budgets must be positive")
        if not (0.0 < self.fb_epsilon < 1e-2):
            raise GameError(f"solver options: fb_epsilon = {self.fb_epsilon} outside (0, 1e-2)")


@dataclass(frozen=True)
class GameConfig:
    """Everything the Stackelberg planner is built from; the NLPs are built once per config."""

    horizon: int = 25
    """N, the number of steps."""
    dt_s: float = 0.2
    weights: UtilityWeights = TABLE_I
    leader: PlayerLimits = field(default_factory=lambda: PlayerLimits(v_max_mps=8.0, v_ref_mps=3.0))
    """The object target (Table I: target velocity 3 m/s)."""
    follower: PlayerLimits = field(
        default_factory=lambda: PlayerLimits(v_max_mps=15.0, v_ref_mps=8.0)
    )
    """The planner's model of the VUT (its reference speed is its cruise speed)."""
    s_safe_m: float = 1.0
    """The follower's safety margin of Eq. 14: it stops s_safe before the area, and is released
    once the leader is s_safe beyond it (and symmetrically when it goes first)."""
    release_gain: float = 5.0
    """Slope of the follower's release ramp once the leader has cleared (dimensionless)."""
    slack_linear: float = 100.0
    slack_quadratic: float = 100.0
    """Penalties on the follower's safety slack (exact penalty + strict convexity)."""
    psi_min_s: float = 0.5
    """Smallest |ψ| a strategy aims for: rush targets min(ψ*, -psi_min), yield max(ψ*, psi_min),
    so each NLP's target is consistent with its passing order (selection uses ψ* itself)."""
    delta_s: float = 10.0
    """Adversarial rationality check δ (Table I): the game ends after this interaction time."""
    switch_margin: float = 0.05
    """Relative cost advantage the other strategy needs to replace the previous cycle's one."""
    solver: SolverOptions = field(default_factory=SolverOptions)

    def __post_init__(self) -> None:
        if not (2 <= self.horizon <= 200):
            raise GameError(f"game config: horizon N = {self.horizon} outside [2, 200]")
        if not (0.01 <= self.dt_s <= 1.0):
            raise GameError(f"game config: dt = {self.dt_s} s outside [0.01, 1]")
        if self.s_safe_m < 0.0 or self.release_gain < 1.0 or self.delta_s <= 0.0:
            raise GameError("game config: need s_safe >= 0, release_gain >= 1, delta > 0")
        if self.psi_min_s < 0.0:
            raise GameError(f"game config: psi_min_s = {self.psi_min_s} < 0")
        if self.slack_linear <= 0.0 or self.slack_quadratic <= 0.0:
            raise GameError("game config: slack penalties must be positive")


@dataclass(frozen=True)
class StrategyStats:
    """How one strategy's NLP went."""

    strategy: Strategy
    status: str
    """Solver return status; ``success`` says whether it is usable."""
    success: bool
    solve_ms: float
    iterations: int
    cost: float
    """The leader's cost J_L at the solution (inf on failure)."""
    selection_cost: float
    """J_L with the hazard measured against the run's ψ* (what the strategies are ranked by)."""
    complementarity: float
    """max |g·μ - ε| over the follower's complementarity pairs, plus negative parts of g and μ."""
    stationarity: float
    """max-norm of the follower's Lagrangian gradient (its KKT residual)."""
    psi_s: float
    """Predicted signed PET of this strategy's solution (s)."""


@dataclass(frozen=True)
class GamePlan:
    """One cycle's outcome of the game (unvalidated: the motion layer checks it before sending).

    Arrays are read-only.  Row k of a state array is the state at t_s + k·dt.
    """

    t_s: float
    dt_s: float
    strategy: Strategy
    leader_states: FloatArray
    """(N+1) x 4 [s, s_dot, l, l_dot] of the target on its path (m, m/s)."""
    leader_controls: FloatArray
    """N x 2 [s_ddot, l_ddot] (m/s²)."""
    follower_states: FloatArray
    """(N+1) x 2 [s, s_dot]: the predicted VUT response on its path."""
    follower_controls: FloatArray
    """N: predicted VUT s_ddot (m/s²)."""
    psi_s: float
    """Predicted signed PET of the chosen solution (s; > 0: the VUT first)."""
    risk: float
    """r(ψ) of the predicted ψ."""
    stats: tuple[StrategyStats, ...]
    terminated: bool
    """True once the adversarial rationality check has fired: the hazard term is off."""

    def __post_init__(self) -> None:
        for arr in (
            self.leader_states,
            self.leader_controls,
            self.follower_states,
            self.follower_controls,
        ):
            arr.setflags(write=False)

    @property
    def success(self) -> bool:
        return any(s.success and s.strategy == self.strategy for s in self.stats)
