"""The leader's plan for a crossing time (its share of J_L as a QP) and its reachable window."""

import numpy as np
import pytest

from solver.game import GameConfig, LeaderQP
from solver.game.kinematics import plan_crossing_time


@pytest.fixture(scope="module")
def qp(config: GameConfig) -> LeaderQP:
    return LeaderQP(config)


@pytest.mark.parametrize(
    ("s0", "v0", "theta", "T"),
    [
        (0.0, 3.0, 20.0, 6.0),  # natural pace: bounds inactive (closed form)
        (0.0, 3.0, 20.0, 3.5),  # hurry: v_max and a_max active (QP)
        (0.0, 3.0, 20.0, 12.0),  # crosses after the horizon, slowly
        (0.0, 6.0, 10.0, 9.0),  # must stop and wait: v >= 0 active
    ],
)
def test_crossing_plan_reaches_theta_at_T_within_the_limits(
    qp: LeaderQP, config: GameConfig, s0: float, v0: float, theta: float, T: float
) -> None:
    plan = qp.crossing(s_m=s0, v_mps=v0, theta_m=theta, T_s=T)
    assert plan.success
    lim = config.leader
    assert np.all(plan.controls >= lim.a_min_mps2 - 1e-9)
    assert np.all(plan.controls <= lim.a_max_mps2 + 1e-9)
    assert np.all(plan.states[:, 1] >= -1e-9) and np.all(plan.states[:, 1] <= lim.v_max_mps + 1e-9)
    t_cross = plan_crossing_time(plan.states, plan.controls, config.dt_s, theta)
    assert t_cross == pytest.approx(T, abs=1e-4)


@pytest.mark.parametrize("T", [6.0, 3.5, 12.0])
def test_dcost_dT_is_the_derivative_of_the_plan_cost(qp: LeaderQP, T: float) -> None:
    h = 1e-5
    c = [qp.crossing(s_m=0.0, v_mps=3.0, theta_m=20.0, T_s=T + d).cost for d in (-h, h)]
    plan = qp.crossing(s_m=0.0, v_mps=3.0, theta_m=20.0, T_s=T)
    assert plan.dcost_dT == pytest.approx((c[1] - c[0]) / (2 * h), rel=1e-3, abs=1e-6)


def test_free_plan_is_the_cheapest_and_goes_back_to_the_reference_speed(
    qp: LeaderQP, config: GameConfig
) -> None:
    free = qp.free(s_m=0.0, v_mps=1.0)
    assert free.success
    assert free.states[-1, 1] == pytest.approx(config.leader.v_ref_mps, abs=0.1)
    T = plan_crossing_time(free.states, free.controls, config.dt_s, 10.0)
    for dT in (-0.5, 0.5):
        assert qp.crossing(s_m=0.0, v_mps=1.0, theta_m=10.0, T_s=T + dT).cost > free.cost
    assert qp.crossing(s_m=0.0, v_mps=1.0, theta_m=10.0, T_s=T).cost == pytest.approx(
        free.cost, abs=1e-9
    )


def test_window_brackets_the_reachable_crossing_times(qp: LeaderQP) -> None:
    t_lo, t_hi = qp.window(s_m=0.0, v_mps=3.0, theta_m=20.0)
    assert 2.0 < t_lo < 4.0
    assert t_hi > 20.0  # it can stop before θ and crawl on
    assert qp.crossing(s_m=0.0, v_mps=3.0, theta_m=20.0, T_s=t_lo + 0.02).success
    assert not qp.crossing(s_m=0.0, v_mps=3.0, theta_m=20.0, T_s=t_lo - 0.2).success
    # Too close to stop: the latest crossing is finite.
    _, t_hi = qp.window(s_m=0.0, v_mps=6.0, theta_m=4.0)
    assert t_hi < 2.0


def test_plan_cost_is_the_utility_of_eq_5_without_the_hazard(
    qp: LeaderQP, config: GameConfig
) -> None:
    from solver.risk import compliance_cost, smoothness_cost

    plan = qp.crossing(s_m=2.0, v_mps=2.0, theta_m=20.0, T_s=5.0)
    n, dt, w = config.horizon, config.dt_s, config.weights
    t = dt * np.arange(1, n + 1)
    states = np.column_stack([plan.states[1:], np.zeros((n, 2))])
    reference = np.column_stack(
        [2.0 + config.leader.v_ref_mps * t, np.full(n, 3.0), np.zeros((n, 2))]
    )
    controls = np.column_stack([plan.controls, np.zeros(n)])
    expected = w.w_smooth * smoothness_cost(controls) + w.w_compliance * compliance_cost(
        states, reference, np.asarray(w.q_diag)
    )
    assert plan.cost == pytest.approx(expected, rel=1e-9)
