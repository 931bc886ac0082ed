"""Motion planning and safe output (paper Sec. III-B.3): the game's state points become a smooth,
validated trajectory (solver.trajectory) in the target's Frenet frame; nothing unvalidated
leaves."""

from solver.motion.planner import MotionPlanner, SafeOutput, SafeOutputResult
from solver.trajectory import Trajectory, TrajectoryError, TrajectoryLimits, validate

__all__ = [
    "MotionPlanner",
    "SafeOutput",
    "SafeOutputResult",
    "Trajectory",
    "TrajectoryError",
    "TrajectoryLimits",
    "validate",
]
