"""The planner: its one-dimensional reduction is exact, its search finds the optimum, and in closed
loop against a VUT that is exactly its model it realises the requested ψ*."""

from collections.abc import Callable

import numpy as np
import pytest

from solver.conflict import Occupancy
from solver.game import (
    ConflictGeometry,
    FrenetState,
    GameConfig,
    GameError,
    StackelbergPlanner,
    Strategy,
    gate_time,
)
from solver.game.kinematics import plan_crossing_time
from solver.game.planner import leader_standoff
from solver.game.reference import FollowerReference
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

    The VUT is the planner's model: it reads the announced strategy and the target's planned
    crossing time (the recorded one once it has happened), solves its QP for that gate and
    applies its decision after its reaction time (the model's first free control, k steps
    later); the target applies its first planned control.
    Returns the measured signed PET and the strategies chosen.
    """
    planner.reset()
    dt = config.dt_s
    xl, xf = np.array([0.0, v_leader]), np.array([0.0, v_follower])
    t_hist, sl_hist, sf_hist, chosen = [], [], [], []
    k_react = planner.follower.reaction_steps
    decisions = [0.0] * k_react
    a_f = 0.0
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
            follower_accel_mps2=a_f,
        )
        strategy: Strategy = plan.strategy
        chosen.append(strategy)
        rush = strategy == "rush"
        key, theta = ("L_out", geo.leader_out_m) if rush else ("L_in", geo.leader_in_m)
        times = planner.crossing_times
        T = (
            times[key] - t
            if key in times
            else plan_crossing_time(plan.leader_states, plan.leader_controls[:, 0], dt, theta)
        )
        fq = planner.follower
        situation = fq.situation(
            s_m=xf[0],
            v_mps=xf[1],
            accel_mps2=a_f,
            reference=FollowerReference.build(
                s0_m=xf[0], v0_mps=xf[1], cruise_mps=config.follower.v_ref_mps, config=config
            ),
        )
        response = fq.respond(
            strategy, situation, gate_s=gate_time(strategy, T, config), geometry=geo
        )
        decisions.append(float(response.controls[k_react]))
        a_f = decisions.pop(0)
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


@pytest.mark.parametrize(
    ("psi_target", "d_leader", "d_follower"),
    [
        (1.5, 20.0, 40.0),
        (2.5, 20.0, 40.0),
        (-1.5, 12.0, 45.0),  # was a strict xfail with the position-triggered release
        (-2.0, 15.0, 50.0),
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


def _value(
    planner: StackelbergPlanner,
    strategy: Strategy,
    geo: ConflictGeometry,
    T: float,
    leader: FrenetState,
    follower: FrenetState,
    psi_goal: float,
    cost: float,
) -> float:
    """J_L of a leader plan that crosses at T with cost C: the follower's best response to that
    crossing time gives ψ."""
    cfg, wts = planner.config, planner.config.weights
    fq = planner.follower
    gate = gate_time(strategy, T, cfg)
    ref = FollowerReference.build(
        s0_m=follower.s_m, v0_mps=follower.s_dot_mps, cruise_mps=cfg.follower.v_ref_mps, config=cfg
    )
    situation = fq.situation(
        s_m=follower.s_m, v_mps=follower.s_dot_mps, accel_mps2=0.0, reference=ref
    )
    r = fq.respond(strategy, situation, gate_s=gate, geometry=geo)
    theta_f = geo.follower_in_m if strategy == "rush" else geo.follower_out_m
    t_f = fq.crossing_time(
        r, theta_f, reference=ref, release_s=gate if strategy == "rush" else None
    )
    return cost + wts.w_hazard * ((T - t_f - psi_goal) / wts.psi_scale_s) ** 2


@pytest.mark.parametrize(("strategy", "psi_target"), [("yield", 1.5), ("rush", -1.5)])
def test_search_finds_the_minimum_over_crossing_times_and_plans(
    planner: StackelbergPlanner, geometry: GeometryFactory, strategy: Strategy, psi_target: float
) -> None:
    geo = geometry(12.0, 45.0)
    leader, follower = FrenetState(0.0, 3.0), FrenetState(0.0, 8.0)
    planner.reset()
    plan = planner.plan(
        leader=leader,
        follower=follower,
        geometry=geo,
        psi_target_s=psi_target,
        t_s=0.0,
        interaction_elapsed_s=0.0,
    )
    stats = next(s for s in plan.stats if s.strategy == strategy)
    assert stats.success and stats.consistent
    assert stats.stationarity < 1e-6 and stats.complementarity < 1e-6
    lq = planner._leader
    theta_l = geo.leader_out_m if strategy == "rush" else geo.leader_in_m
    goal = min(psi_target, -1.0) if strategy == "rush" else max(psi_target, 1.0)
    t_lo, t_hi = lq.window(s_m=0.0, v_mps=3.0, theta_m=theta_l)
    stop_at = lq.stop_position(s_m=0.0, v_mps=3.0)
    standoff = leader_standoff(planner.config, strategy, leader, geo, stop_at)
    # 1-D: no crossing time on a fine grid does better than the search.
    for T in np.linspace(t_lo + 0.05, min(t_hi, 15.0), 150):
        c = lq.crossing(s_m=0.0, v_mps=3.0, theta_m=theta_l, T_s=T, standoff=standoff)
        if c.success:
            assert _value(planner, strategy, geo, T, leader, follower, goal, c.cost) >= (
                stats.cost - 1e-3
            )
    # The reduction: no perturbed leader plan does better either (it crosses at some T and costs
    # at least that crossing time's cheapest plan).
    if strategy == plan.strategy:
        rng = np.random.default_rng(1)
        u_star = plan.leader_controls[:, 0]
        lim = planner.config.leader
        for _ in range(40):
            u = np.clip(u_star + rng.normal(0.0, 0.3, u_star.shape), lim.a_min_mps2, lim.a_max_mps2)
            states = lq._c.states(0.0, 3.0, u)
            if np.any(states[:, 1] < 0.0) or np.any(states[:, 1] > lim.v_max_mps):
                continue
            T = plan_crossing_time(states, u, planner.config.dt_s, theta_l)
            beyond = states[-1, 0] < theta_l
            if not np.isfinite(T) or (
                beyond and states[-1, 1] < planner.config.solver.speed_floor_mps
            ):
                continue  # the model's plans cross beyond the horizon at least at the floor speed
            assert (
                lq.cost(0.0, 3.0, u)
                >= lq.crossing(s_m=0.0, v_mps=3.0, theta_m=theta_l, T_s=T).cost - 1e-6
            )
            assert (
                _value(planner, strategy, geo, T, leader, follower, goal, lq.cost(0.0, 3.0, u))
                >= stats.cost - 1e-3
            )


def test_a_plan_that_contradicts_its_passing_order_is_not_chosen(
    planner: StackelbergPlanner, geometry: GeometryFactory
) -> None:
    # The target is close and fast, the VUT near: yield can only predict an overlap (ψ < 0).
    planner.reset()
    plan = planner.plan(
        leader=FrenetState(8.0, 5.5),
        follower=FrenetState(20.0, 9.0),
        geometry=geometry(12.0, 35.0),
        psi_target_s=-0.2,
        t_s=0.0,
        interaction_elapsed_s=0.0,
    )
    by = {s.strategy: s for s in plan.stats}
    assert not by["yield"].consistent
    assert plan.strategy == "rush" and plan.psi_s < 0.0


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
    assert all(s.iterations >= 1 and s.solve_ms > 0 for s in plan.stats)


def test_inputs_are_validated() -> None:
    with pytest.raises(GameError):
        ConflictGeometry(follower_in_m=10, follower_out_m=5, leader_in_m=0, leader_out_m=7)
    with pytest.raises(GameError):
        FrenetState(float("nan"), 0.0)
    with pytest.raises(GameError):
        GameConfig(horizon=1)
    with pytest.raises(GameError):
        GameConfig(gate_speed_mps=10.0)  # slower than the VUT model


def test_a_waiting_target_holds_its_standoff_instead_of_creeping_on(
    geometry: Callable[[float, float], ConflictGeometry],
) -> None:
    """Inside its approach the standoff is where the target can still stop; recomputed every
    cycle it would move on with the target (by the room for braking each time), so a target
    told to wait creeps towards the area.  Held from the cycle before, it stays put, unless the
    target can no longer stop there."""
    planner = StackelbergPlanner()
    cfg, lq, geo = planner.config, planner._leader, geometry(10.0, 30.0)

    def standoff(s_m: float, held: float | None = None) -> float:
        stop_at = lq.stop_position(s_m=s_m, v_mps=0.3)
        out = leader_standoff(cfg, "yield", FrenetState(s_m, 0.3), geo, stop_at, held)
        assert out is not None
        return out[0]

    first = standoff(8.0)  # 2 m before the area, inside the 3 m approach
    assert first > 8.0
    later = 8.0 + 0.03  # a cycle on at 0.3 m/s
    assert standoff(later) > first  # recomputed: the standoff has moved on with it
    assert standoff(later, held=first) == first  # held: it waits where it was told to
    beyond = first + 0.2  # already past it: the held standoff is no longer reachable
    assert standoff(beyond, held=first) == standoff(beyond)
    planner.plan(
        leader=FrenetState(8.0, 0.3),
        follower=FrenetState(0.0, 8.0),
        geometry=geo,
        psi_target_s=2.0,
        t_s=0.0,
        interaction_elapsed_s=0.0,
    )
    assert planner._standoff["yield"] == first  # a cycle of the game keeps what it used
    planner.reset()  # a new run starts from nothing held
    assert planner._standoff == {}
