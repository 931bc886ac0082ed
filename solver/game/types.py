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
    """Numerical settings of the game's solution (see docs/method.md §4 for the method).

    Every cycle the bilevel game is solved per strategy as a one-dimensional search over the
    target's crossing time T, in the *free* range (the VUT model unaffected) and in the *gated*
    range (the VUT model held by its safety constraint), by safeguarded Newton iterations.  All
    counts are fixed, so a cycle's work is bounded and does not depend on a clock.
    """

    crossing_tol_s: float = 1e-3
    """Newton stops when its step in T is below this (s)."""
    max_newton: int = 12
    psi_tol_s: float = 0.05
    """When the free range meets the strategy's ψ goal this closely, the gated range is not
    searched: a plan that needs no reaction of the VUT model is preferred to one that relies on
    predicting how the VUT restarts (docs/method.md §4)."""
    gated_edge_s: float = 0.15
    """The gated range's search also starts this far inside it from its boundary (s)."""
    speed_floor_mps: float = 0.5
    """Smallest cruise speed assumed when a crossing is extrapolated beyond the horizon."""
    max_crossing_s: float = 30.0
    """Latest crossing time considered when the target could stop and wait (s from now)."""
    window_margin_s: float = 0.02
    """Distance kept from the earliest reachable crossing time (where only one plan exists)."""

    def __post_init__(self) -> None:
        if self.crossing_tol_s <= 0.0 or self.max_newton < 1 or self.gated_edge_s <= 0.0:
            raise GameError("solver options: need crossing_tol_s, max_newton, gated_edge_s > 0")
        if self.speed_floor_mps <= 0.0 or self.max_crossing_s <= 0.0:
            raise GameError("solver options: speed floor and crossing cap must be positive")


@dataclass(frozen=True)
class GameConfig:
    """Everything the Stackelberg planner is built from; its QPs are set up once per config."""

    horizon: int = 25
    """N, the number of steps."""
    dt_s: float = 0.2
    weights: UtilityWeights = TABLE_I
    leader: PlayerLimits = field(
        default_factory=lambda: PlayerLimits(v_max_mps=8.0, v_ref_mps=3.0, a_max_mps2=2.0)
    )
    """The object target (Table I: target velocity 3 m/s); a_max is its chassis's drive limit
    (sim/chassis.py): a plan that asks for more arrives late, by the time the drive lacks."""
    follower: PlayerLimits = field(
        default_factory=lambda: PlayerLimits(v_max_mps=15.0, v_ref_mps=8.0)
    )
    """The planner's model of the VUT (its reference speed is its cruise speed)."""
    leader_approach_m: float = 3.0
    leader_approach_accel_mps2: float = 1.5
    """The target covers the last ``leader_approach_m`` before the conflict area (and in rush the
    area itself) no slower than a start from rest at ``leader_approach_accel_mps2`` would: it
    times its crossing by waiting at that standoff, not by creeping up to or through the area,
    which a chassis cannot track precisely and which makes a VUT yield to it."""
    follower_lat_accel_mps2: float = 2.0
    """The VUT model's comfortable lateral acceleration: its reference speed on the route is
    capped by sqrt(a_lat/|κ|) (solver.game.reference)."""
    follower_comfort_accel_mps2: float = 2.0
    follower_comfort_decel_mps2: float = 2.0
    """How the VUT model's reference reaches its speed and anticipates the route's caps."""
    follower_reaction_s: float = 0.4
    """The VUT model continues its current acceleration this long (rounded to steps of dt)."""
    follower_jerk_weight: float = 300.0
    """R_j on the VUT model's changes of acceleration (a_k - a_k-1)², like R on a² (s²)."""
    s_safe_m: float = 1.0
    """The follower's safety margin of Eq. 14 (m): in rush it waits s_safe before the area, in
    yield it must be s_safe past it when its gate closes."""
    follower_pet_s: float = 1.0
    """τ, the minimum post-encroachment time the VUT model keeps with the target (s): in rush it
    does not enter the area until τ after the target has left it; in yield it must have left
    the area τ before the target enters (docs/method.md §3)."""
    follower_pet_front_s: float | None = None
    """τ in yield only, where a learnt VUT keeps another margin ahead of a target than behind
    one (solver/vut_fit.py); None: ``follower_pet_s``."""
    gate_speed_mps: float = 20.0
    """V, the speed at which the follower's safety bound moves when its gate opens (rush) or
    closes (yield) (m/s): faster than the VUT, so the gate acts at its time."""
    slack_linear: float = 100.0
    slack_quadratic: float = 100.0
    """Penalties on the follower's safety slack (exact penalty + strict convexity)."""
    psi_min_s: float = 1.0
    """Smallest |ψ| a strategy aims for: rush targets min(ψ*, -psi_min), yield max(ψ*, psi_min),
    so that each strategy's goal has its passing order; the VUT model keeps |ψ| >= τ anyway, so
    the default is τ (the strategies are ranked against ψ* itself)."""
    delta_s: float = 10.0
    """Adversarial rationality check δ (Table I): the game ends after this interaction time."""
    switch_margin: float = 0.05
    """Relative cost advantage the other strategy needs to replace the previous cycle's one."""
    solver: SolverOptions = field(default_factory=SolverOptions)

    def follower_pet(self, strategy: Strategy) -> float:
        """τ of one strategy (s)."""
        if strategy == "yield" and self.follower_pet_front_s is not None:
            return self.follower_pet_front_s
        return self.follower_pet_s

    def __post_init__(self) -> None:
        if not (2 <= self.horizon <= 200):
            raise GameError(f"game config: horizon N = {self.horizon} outside [2, 200]")
        if not (0.01 <= self.dt_s <= 1.0):
            raise GameError(f"game config: dt = {self.dt_s} s outside [0.01, 1]")
        if self.s_safe_m < 0.0 or self.follower_pet_s < 0.0 or self.delta_s <= 0.0:
            raise GameError("game config: need s_safe >= 0, follower_pet_s >= 0, delta > 0")
        if self.follower_pet_front_s is not None and not self.follower_pet_front_s >= 0.0:
            raise GameError(
                f"game config: follower_pet_front_s = {self.follower_pet_front_s} must be >= 0"
            )
        if self.gate_speed_mps <= self.follower.v_max_mps:
            raise GameError(
                f"game config: gate speed {self.gate_speed_mps} m/s must exceed the VUT model's "
                f"v_max {self.follower.v_max_mps} m/s"
            )
        if (
            min(
                self.follower_lat_accel_mps2,
                self.follower_comfort_accel_mps2,
                self.follower_comfort_decel_mps2,
            )
            <= 0.0
        ):
            raise GameError("game config: the VUT model's comfort accelerations must be positive")
        if self.follower_reaction_s < 0.0 or self.follower_jerk_weight < 0.0:
            raise GameError("game config: follower reaction time and jerk weight must be >= 0")
        if self.leader_approach_accel_mps2 <= 0.0 or self.leader_approach_m < 0.0:
            raise GameError("game config: need leader_approach_accel > 0, leader_approach_m >= 0")
        if self.psi_min_s < 0.0:
            raise GameError(f"game config: psi_min_s = {self.psi_min_s} < 0")
        if self.slack_linear <= 0.0 or self.slack_quadratic <= 0.0:
            raise GameError("game config: slack penalties must be positive")


@dataclass(frozen=True)
class StrategyStats:
    """How one strategy's solution went."""

    strategy: Strategy
    status: str
    """What the search did, e.g. "free", "gated", "fixed" (T no longer a decision), or why it
    failed; ``success`` says whether the solution is usable."""
    success: bool
    solve_ms: float
    """Computation time of this strategy (a performance counter, reported only)."""
    iterations: int
    """Evaluations of the follower's best response (QP solves or their closed form)."""
    cost: float
    """The leader's cost J_L at the solution (inf on failure)."""
    selection_cost: float
    """J_L with the hazard measured against the run's ψ* (what the strategies are ranked by)."""
    complementarity: float
    """max |min(g, μ)| over the follower's inequality/multiplier pairs at the solution."""
    stationarity: float
    """max-norm of the follower's Lagrangian gradient (its KKT residual)."""
    psi_s: float
    """Predicted signed PET of this strategy's solution (s)."""
    consistent: bool
    """Whether ψ has the strategy's sign (rush < 0, yield > 0); otherwise the plan is a
    collision course in the model and is chosen only when nothing else solved."""
    leader_crossing_s: float
    """When the plan has the target cross its threshold (L_out in rush, L_in in yield), s from
    the plan's t_s (negative once it has)."""
    follower_crossing_s: float
    """When the VUT model crosses its threshold (F_in in rush, F_out in yield), s from t_s."""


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
    def chosen(self) -> StrategyStats:
        """The statistics of the chosen strategy."""
        return next(s for s in self.stats if s.strategy == self.strategy)

    @property
    def success(self) -> bool:
        return any(s.success and s.strategy == self.strategy for s in self.stats)
