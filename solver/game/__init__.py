"""The Stackelberg game of paper Sec. III-B.2: leader = object target, follower = VUT model.

The follower's QP (Eq. 14) is replaced by its KKT conditions (Eq. 16) and each strategy
σ ∈ {rush, yield} is one NLP solved with CasADi; the better one is taken.
"""

from solver.game.follower import FollowerQP, FollowerResponse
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
    "PlayerLimits",
    "SolverOptions",
    "StackelbergPlanner",
    "Strategy",
    "StrategyStats",
]
