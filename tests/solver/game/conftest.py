"""Shared fixtures: the planner is built once per session."""

from collections.abc import Callable

import pytest

from solver.game import ConflictGeometry, GameConfig, StackelbergPlanner


@pytest.fixture(scope="session")
def config() -> GameConfig:
    return GameConfig()


@pytest.fixture(scope="session")
def planner(config: GameConfig) -> StackelbergPlanner:
    return StackelbergPlanner(config)


def left_turn_geometry(d_leader_m: float, d_follower_m: float) -> ConflictGeometry:
    """Left-turn conflict area: the target occupies 7 m of its path, the VUT 8 m of its own."""
    return ConflictGeometry(
        follower_in_m=d_follower_m,
        follower_out_m=d_follower_m + 8.0,
        leader_in_m=d_leader_m,
        leader_out_m=d_leader_m + 7.0,
        leader_l_max_m=0.5,
    )


@pytest.fixture(scope="session")
def geometry() -> Callable[[float, float], ConflictGeometry]:
    return left_turn_geometry
