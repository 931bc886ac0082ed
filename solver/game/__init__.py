"""The Stackelberg game of paper Sec. III-B.2: leader = object target, follower = VUT model.

The follower's QP (Eq. 14) is solved exactly and its KKT conditions checked; it depends on the
leader's plan only through the leader's crossing time, so each strategy σ ∈ {rush, yield} of the
bilevel problem (Eq. 13, 15-16) is solved as a one-dimensional search; the better one is taken.
"""

from solver.game.follower import FollowerQP, FollowerResponse, gate_time
from solver.game.leader import LeaderPlan, LeaderQP
from solver.game.planner import GameSolveError, StackelbergPlanner
from solver.game.types import (
    STRATEGIES,
    ConflictGeometry,
    FrenetState,
    GameConfig,
    GameError,
    GamePlan,
    PlayerLimits,
    SolverOptions,
    Strategy,
    StrategyStats,
)

__all__ = [
    "STRATEGIES",
    "ConflictGeometry",
    "FollowerQP",
    "FollowerResponse",
    "FrenetState",
    "GameConfig",
    "GameError",
    "GamePlan",
    "GameSolveError",
    "LeaderPlan",
    "LeaderQP",
    "PlayerLimits",
    "SolverOptions",
    "StackelbergPlanner",
    "Strategy",
    "StrategyStats",
    "gate_time",
]
