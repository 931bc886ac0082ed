"""The KKT NLP's follower equals a direct solve of the follower's QP (paper Eq. 14 vs Eq. 16)."""

from collections.abc import Callable

import numpy as np
import pytest

from solver.game import ConflictGeometry, FollowerQP, FrenetState, GameConfig, StackelbergPlanner

GeometryFactory = Callable[[float, float], ConflictGeometry]


@pytest.mark.parametrize(
    ("strategy", "psi_target", "d_leader", "d_follower"),
    [
        ("rush", -1.5, 20.0, 40.0),
        ("rush", -1.0, 15.0, 25.0),
        ("yield", 1.5, 20.0, 40.0),
        ("yield", 2.0, 50.0, 15.0),
    ],
)
def test_follower_in_the_nlp_is_the_qp_solution(
    planner: StackelbergPlanner,
    config: GameConfig,
    geometry: GeometryFactory,
    strategy: str,
    psi_target: float,
    d_leader: float,
    d_follower: float,
) -> None:
    planner.reset()
    geo = geometry(d_leader, d_follower)
    leader, follower = FrenetState(0.0, 3.0), FrenetState(0.0, 8.0)
    sol = planner._solve(strategy, leader, follower, geo, psi_target, 0.0, False, 8.0)
    assert sol.stats.success, sol.stats
    lay = planner._nlps[strategy].w_layout
    s_leader = lay.get(sol.w, "sL")
    direct = FollowerQP(config, strategy).respond(
        follower_s_m=0.0, follower_v_mps=8.0, leader_s_plan_m=s_leader, geometry=geo
    )
    assert direct.success
    np.testing.assert_allclose(lay.get(sol.w, "sF"), direct.states[:, 0], atol=0.01)
    np.testing.assert_allclose(lay.get(sol.w, "vF"), direct.states[:, 1], atol=0.01)
    assert sol.stats.stationarity < 1e-6
    assert sol.stats.complementarity < 1e-2


def test_follower_qp_respects_its_bounds_and_the_safety_constraint(
    config: GameConfig, geometry: GeometryFactory
) -> None:
    geo = geometry(20.0, 40.0)
    qp = FollowerQP(config, "rush")
    # The leader crawls: the VUT must wait before the area.
    s_leader = 20.0 + 1.0 * config.dt_s * np.arange(config.horizon + 1)
    r = qp.respond(follower_s_m=30.0, follower_v_mps=6.0, leader_s_plan_m=s_leader, geometry=geo)
    assert r.success
    assert np.all(r.controls >= config.follower.a_min_mps2 - 1e-9)
    assert np.all(r.controls <= config.follower.a_max_mps2 + 1e-9)
    # s_safe before the area, up to the smoothing of the release ramp (a few cm here).
    assert np.max(r.states[:, 0]) <= geo.follower_in_m - config.s_safe_m + 0.15
    assert np.max(r.slack) < 1e-6
