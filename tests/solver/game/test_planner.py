"""Closed loop: the planner realises a requested ψ* against a VUT that is exactly its model."""

from collections.abc import Callable

import numpy as np
import pytest

from solver.conflict import Occupancy
from solver.game import (
    ConflictGeometry,
    FollowerQP,
    FrenetState,
    GameConfig,
    GameError,
    StackelbergPlanner,
)
from solver.pet import passage, pet

GeometryFactory = Callable[[float, float], ConflictGeometry]


def closed_loop(
    planner: StackelbergPlanner,
    config: GameConfig,
    geo: ConflictGeometry,
    psi_target: float,
    *,
    v_leader: float = 3.0,
    v_follower: float = 8.0,
    max_steps: int = 120,
) -> tuple[float, list[str]]:
    """Replan every dt; both vehicles are double integrators along their paths.

    The VUT solves the follower QP for the announced strategy and the target's planned
    trajectory and applies its first control; the target applies its first planned control.
    Returns the measured signed PET and the strategies chosen.
    """
    planner.reset()
    vut = {s: FollowerQP(config, s) for s in ("rush", "yield")}
    dt = config.dt_s
    xl, xf = np.array([0.0, v_leader]), np.array([0.0, v_follower])
    t_hist, sl_hist, sf_hist, chosen = [], [], [], []
    for k in range(max_steps):
        t = k * dt
        t_hist.append(t)
        sl_hist.append(xl[0])
        sf_hist.append(xf[0])
        plan = planner.plan(
            leader=FrenetState(xl[0], xl[1]),
            follower=FrenetState(xf[0], xf[1]),
            geometry=geo,
            psi_target_s=psi_target,
            t_s=t,
            interaction_elapsed_s=0.0,
        )
        chosen.append(plan.strategy)
        a_f = (
            vut[plan.strategy]
            .respond(
                follower_s_m=xf[0],
                follower_v_mps=xf[1],
                leader_s_plan_m=plan.leader_states[:, 0],
                geometry=geo,
            )
            .controls[0]
        )
        a_l = plan.leader_controls[0, 0]
        xl = np.array([xl[0] + dt * xl[1] + 0.5 * dt * dt * a_l, xl[1] + dt * a_l])
        xf = np.array([xf[0] + dt * xf[1] + 0.5 * dt * dt * a_f, xf[1] + dt * a_f])
        if xl[0] > geo.leader_out_m + 1.0 and xf[0] > geo.follower_out_m + 1.0:
            break
    t_hist.append(t_hist[-1] + dt)
    sl_hist.append(xl[0])
    sf_hist.append(xf[0])
    t_arr = np.array(t_hist)
    measured = pet(
        passage(t_arr, np.array(sf_hist), Occupancy(geo.follower_in_m, geo.follower_out_m, 0.0)),
        passage(t_arr, np.array(sl_hist), Occupancy(geo.leader_in_m, geo.leader_out_m, 0.0)),
    )
    assert measured is not None, "a vehicle never passed the conflict area"
    return measured.signed_pet_s, chosen


@pytest.mark.slow
@pytest.mark.parametrize(
    ("psi_target", "d_leader", "d_follower"),
    [
        (1.5, 20.0, 40.0),
        pytest.param(
            -1.5,
            12.0,
            45.0,
            marks=pytest.mark.xfail(
                strict=True,
                reason="known gap (docs/method.md): in rush the realised ψ is about -0.3 s, the "
                "prediction -1.5 s; the follower's release after the target clears is mispredicted",
            ),
        ),
    ],
)
def test_requested_psi_is_realised_within_a_tenth_of_a_second(
    planner: StackelbergPlanner,
    config: GameConfig,
    geometry: GeometryFactory,
    psi_target: float,
    d_leader: float,
    d_follower: float,
) -> None:
    psi, chosen = closed_loop(planner, config, geometry(d_leader, d_follower), psi_target)
    assert abs(psi - psi_target) <= 0.1, (psi, chosen)
    assert chosen[-1] == ("yield" if psi_target > 0 else "rush")


def test_rationality_check_switches_the_hazard_off(
    planner: StackelbergPlanner, geometry: GeometryFactory
) -> None:
    planner.reset()
    geo = geometry(20.0, 40.0)
    kwargs = dict(
        leader=FrenetState(0.0, 3.0),
        follower=FrenetState(0.0, 8.0),
        geometry=geo,
        psi_target_s=1.5,
        t_s=0.0,
    )
    live = planner.plan(interaction_elapsed_s=0.0, **kwargs)
    planner.reset()
    over = planner.plan(interaction_elapsed_s=planner.config.delta_s, **kwargs)
    assert not live.terminated and over.terminated
    # Without the hazard the target just keeps to its reference speed.
    np.testing.assert_allclose(over.leader_states[:, 1], planner.config.leader.v_ref_mps, atol=0.05)
    assert live.success and over.success


def test_plan_arrays_have_the_documented_shapes_and_are_read_only(
    planner: StackelbergPlanner, config: GameConfig, geometry: GeometryFactory
) -> None:
    planner.reset()
    plan = planner.plan(
        leader=FrenetState(0.0, 3.0, 0.2, 0.0),
        follower=FrenetState(0.0, 8.0),
        geometry=geometry(20.0, 40.0),
        psi_target_s=1.5,
        t_s=3.0,
        interaction_elapsed_s=1.0,
    )
    n = config.horizon
    assert plan.leader_states.shape == (n + 1, 4)
    assert plan.leader_controls.shape == (n, 2)
    assert plan.follower_states.shape == (n + 1, 2)
    assert plan.t_s == 3.0
    assert abs(plan.leader_states[-1, 2]) < 0.2  # lateral offset decays towards the lane centre
    with pytest.raises(ValueError):
        plan.leader_states[0, 0] = 1.0
    assert {s.strategy for s in plan.stats} == {"rush", "yield"}
    assert all(s.iterations >= 0 and s.solve_ms > 0 for s in plan.stats)


def test_inputs_are_validated() -> None:
    with pytest.raises(GameError):
        ConflictGeometry(follower_in_m=10, follower_out_m=5, leader_in_m=0, leader_out_m=7)
    with pytest.raises(GameError):
        FrenetState(float("nan"), 0.0)
    with pytest.raises(GameError):
        GameConfig(horizon=1)
