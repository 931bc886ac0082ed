"""Motion layer: validation, the sampling planner's output, and the shifted-plan fallback.

(Lives next to the game tests because tests/solver/motion/ is not yet assigned.)
"""

from collections.abc import Callable

import numpy as np
import pytest

from solver.game import ConflictGeometry, FrenetState, StackelbergPlanner
from solver.motion import (
    MotionPlanner,
    SafeOutput,
    Trajectory,
    TrajectoryError,
    TrajectoryLimits,
    validate,
)

LIMITS = TrajectoryLimits(a_min_mps2=-3.0, a_max_mps2=3.0, v_max_mps=8.0, l_max_m=0.5)


def _traj(v: np.ndarray, a: np.ndarray, l: np.ndarray | None = None) -> Trajectory:
    s = np.cumsum(v) * 0.2
    return Trajectory(t0_s=0.0, dt_s=0.2, s=s, l=np.zeros(len(v)) if l is None else l, v=v, a=a)


@pytest.mark.parametrize(
    ("v", "a", "l", "message"),
    [
        (np.full(5, 3.0), np.array([0, 0, -3.5, 0, 0.0]), None, "below a_min"),
        (np.full(5, 3.0), np.array([0, 0, 3.5, 0, 0.0]), None, "above a_max"),
        (np.array([3, 2, 1, -0.1, 0.0]), np.zeros(5), None, "negative speed"),
        (np.full(5, 8.5), np.zeros(5), None, "above v_max"),
        (np.full(5, 3.0), np.zeros(5), np.array([0, 0, 0.6, 0, 0.0]), "outside its lane"),
    ],
)
def test_validation_rejects_each_limit(v, a, l, message) -> None:
    with pytest.raises(TrajectoryError, match=message):
        validate(_traj(v, a, l), LIMITS)


def test_planned_trajectory_is_valid_and_follows_the_game(
    planner: StackelbergPlanner, geometry: Callable[[float, float], ConflictGeometry]
) -> None:
    planner.reset()
    geo = geometry(20.0, 40.0)
    game = planner.plan(
        leader=FrenetState(0.0, 3.0, 0.3, 0.0),
        follower=FrenetState(0.0, 8.0),
        geometry=geo,
        psi_target_s=1.5,
        t_s=1.0,
        interaction_elapsed_s=0.0,
    )
    traj = MotionPlanner(LIMITS).plan(game, geo)
    validate(traj, LIMITS)
    assert traj.t[0] == pytest.approx(1.0)
    assert np.max(np.abs(traj.s - game.leader_states[:, 0])) < 1.0
    assert abs(traj.l[-1]) < 0.05


def test_fallback_sends_the_previous_plan_shifted_and_counts_it(
    planner: StackelbergPlanner, geometry: Callable[[float, float], ConflictGeometry]
) -> None:
    planner.reset()
    geo = geometry(20.0, 40.0)
    out = SafeOutput(MotionPlanner(LIMITS))
    with pytest.raises(TrajectoryError):
        out.accept(None, geo, 0.0)
    game = planner.plan(
        leader=FrenetState(0.0, 3.0),
        follower=FrenetState(0.0, 8.0),
        geometry=geo,
        psi_target_s=1.5,
        t_s=0.0,
        interaction_elapsed_s=0.0,
    )
    first = out.accept(game, geo, 0.0)
    assert not first.fallback
    second = out.accept(None, geo, 0.4, reason="timeout")
    assert second.fallback and out.fallbacks == 1
    assert second.trajectory.t[0] == pytest.approx(0.4)
    assert second.trajectory.s[0] == pytest.approx(first.trajectory.s[2])
    validate(second.trajectory, LIMITS)
