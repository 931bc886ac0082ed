"""The safety shield (solver/shield.py, issue 14 item 4): the rule on single trajectories, its
VUT model against a brute-force integration, and a closed loop over random VUT behaviours and
start states (hypothesis) in which the shielded target never enters the area while the VUT
could be in it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.shield import (
    Area,
    Shield,
    ShieldConfig,
    ShieldError,
    VutState,
    stop_distance,
    vut_latest_exit,
    vut_reach_time,
)
from solver.trajectory import Trajectory, TrajectoryLimits, speed_profile, validate

LIMITS = TrajectoryLimits(a_min_mps2=-3.0, a_max_mps2=2.0, v_max_mps=8.0)
AREA = Area(s_in_m=20.0, s_out_m=26.0)
VUT_IN, VUT_OUT = 50.0, 57.0
CFG = ShieldConfig()
DT = 0.1


def drive(
    s0: float, v0: float, v_goal: float, *, t0: float = 0.0, accel: float = 2.0
) -> Trajectory:
    """A plan that drives on towards (and through) the area: what a careless planner sends."""
    return speed_profile(
        t0_s=t0, s0_m=s0, v0_mps=v0, v_goal_mps=v_goal, accel_max_mps2=accel,
        decel_max_mps2=3.0, dt_s=DT, steps=51,
    )  # fmt: skip


def vut(s: float, v: float, *, a: float = 0.0, t: float = 0.0) -> VutState:
    return VutState(t_s=t, s_m=s, speed_mps=v, s_in_m=VUT_IN, s_out_m=VUT_OUT, accel_mps2=a)


def crosses(traj: Trajectory, mark: float) -> bool:
    return bool(np.any(traj.s > mark + 1e-6))


# -- the rule, one trajectory ----------------------------------------------------------------


def test_a_plan_that_enters_while_the_vut_is_in_the_area_is_replaced_by_a_stop() -> None:
    shield = Shield(LIMITS)
    plan = drive(5.0, 3.0, 3.0)
    out = shield.apply(plan, AREA, vut(53.0, 2.0), 0.0)
    assert out.action == "stop" and out.reason and "in the area" in out.reason
    assert not crosses(out.trajectory, AREA.s_in_m - CFG.stop_margin_m)
    end = out.trajectory
    assert end.s[-1] + end.v[-1] ** 2 / 6.0 <= AREA.s_in_m - CFG.stop_margin_m  # still stopping
    validate(out.trajectory, LIMITS)
    assert float(out.trajectory.a.min()) >= -CFG.target_brake_mps2 - 1e-9  # a comfortable stop
    # It follows the plan while a comfortable stop remains possible: no braking now.
    assert out.departs_s is not None and out.departs_s > 0.5
    np.testing.assert_allclose(out.trajectory.s[:5], plan.s[:5])


def test_a_plan_that_enters_after_the_vut_has_left_passes_unchanged() -> None:
    plan = drive(5.0, 3.0, 3.0)
    out = Shield(LIMITS).apply(plan, AREA, vut(VUT_OUT + 0.1, 5.0), 0.0)
    assert out.action == "pass" and out.trajectory is plan


def test_a_vut_far_away_that_can_stop_lets_the_target_pass() -> None:
    plan = drive(5.0, 3.0, 3.0)
    out = Shield(LIMITS).apply(plan, AREA, vut(VUT_IN - 60.0, 8.0), 0.0)
    assert out.action == "pass" and out.trajectory is plan


def test_a_vut_going_through_first_at_speed_lets_the_target_follow_behind_it() -> None:
    # 5 m into the area at 8 m/s: braking at 3 m/s² it cannot stop before it is out, and it is
    # out 0.3 s from now, before the target comes.
    plan = drive(14.0, 3.0, 3.0)
    assert vut_latest_exit(vut(VUT_IN + 5.0, 8.0), CFG) < 0.5
    out = Shield(LIMITS).apply(plan, AREA, vut(VUT_IN + 5.0, 8.0), 0.0)
    assert out.action == "pass"


def test_a_committed_target_clears_the_area_at_full_acceleration() -> None:
    # 0.5 m before its entry at 3 m/s: it cannot stop before the area within 3 m/s².
    plan = drive(AREA.s_in_m - 0.5, 3.0, 0.5, accel=1.0)
    out = Shield(LIMITS).apply(plan, AREA, vut(VUT_IN - 3.0, 6.0), 0.0)
    assert out.action == "commit"
    np.testing.assert_allclose(out.trajectory.a[:5], LIMITS.a_max_mps2)
    assert out.trajectory.v[-1] == pytest.approx(LIMITS.v_max_mps)
    validate(out.trajectory, LIMITS)


def test_a_late_stop_brakes_at_the_limit_but_not_beyond() -> None:
    # 3.9 m from the line at 3 m/s, with the lag and the braking's build-up: a comfortable stop
    # needs 4.1 m, one at 3 m/s² 3.8 m.
    s0 = AREA.s_in_m - CFG.stop_margin_m - 3.9
    plan = drive(s0, 3.0, 3.0)
    out = Shield(LIMITS).apply(plan, AREA, vut(VUT_IN + 1.0, 1.0), 0.0, a_now_mps2=0.0)
    assert out.action == "stop"
    assert float(out.trajectory.a.min()) == pytest.approx(LIMITS.a_min_mps2)
    assert out.trajectory.s[-1] <= AREA.s_in_m - CFG.stop_margin_m
    validate(out.trajectory, LIMITS)


def test_no_vut_state_keeps_the_target_out() -> None:
    out = Shield(LIMITS).apply(drive(5.0, 3.0, 3.0), AREA, None, 0.0)
    assert out.action == "stop" and not crosses(out.trajectory, AREA.s_in_m)


def test_a_plan_that_stops_short_of_the_line_passes() -> None:
    plan = drive(5.0, 0.0, 0.0)
    out = Shield(LIMITS).apply(plan, AREA, vut(VUT_IN + 1.0, 1.0), 0.0)
    assert out.action == "pass" and out.trajectory is plan


def test_a_target_past_the_area_is_left_alone() -> None:
    plan = drive(AREA.s_out_m + 0.1, 3.0, 3.0)
    assert Shield(LIMITS).apply(plan, AREA, vut(VUT_IN, 3.0), 0.0).trajectory is plan


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ShieldError):
        ShieldConfig(vut_reaction_s=-1.0)
    with pytest.raises(ShieldError):
        ShieldConfig(vut_brake_mps2=0.0)
    with pytest.raises(ShieldError):
        Shield(LIMITS, ShieldConfig(target_brake_mps2=5.0))  # beyond the target's limit
    with pytest.raises(ShieldError):
        VutState(t_s=0.0, s_m=math.nan, speed_mps=1.0, s_in_m=1.0, s_out_m=2.0)


# -- the VUT model against a brute-force integration ------------------------------------------


def _brute_reach(v: VutState, t_s: float, cfg: ShieldConfig) -> float:
    """Both worst cases stepped at 2 ms; the earlier arrival within ``vut_margin_m`` (inf if
    none within 20 s)."""
    h, goal = 2e-3, v.s_in_m - cfg.vut_margin_m
    best = math.inf
    cap = max(cfg.vut_speed_max_mps, v.speed_mps)
    for reacting in (False, True):
        s, sp, t = v.s_m, max(v.speed_mps, 0.0), v.t_s
        react_at = t_s + cfg.vut_reaction_s
        a_up = max(cfg.vut_accel_mps2, v.accel_mps2) if reacting else max(v.accel_mps2, 0.0)
        if a_up < 1e-6:
            a_up = 0.0
        while t < v.t_s + 20.0:
            if s >= goal:
                best = min(best, t)
                break
            a = a_up if not reacting or t < react_at else -cfg.vut_brake_mps2
            if a > 0.0 and sp >= cap:
                a = 0.0
            if sp <= 0.0 and a <= 0.0:
                break
            sp_new = min(max(sp + a * h, 0.0), cap if a > 0.0 else math.inf)
            s += 0.5 * (sp + sp_new) * h
            sp, t = sp_new, t + h
    return best


@settings(max_examples=100, deadline=None)
@given(
    gap=st.floats(0.0, 40.0),
    speed=st.floats(0.0, 12.0),
    accel=st.floats(-3.0, 3.0),
    age=st.floats(0.0, 0.3),
)
def test_the_reach_matches_a_brute_force_integration(
    gap: float, speed: float, accel: float, age: float
) -> None:
    v = VutState(t_s=-age, s_m=VUT_IN - gap, speed_mps=speed, s_in_m=VUT_IN, s_out_m=VUT_OUT,
                 accel_mps2=accel)  # fmt: skip
    exact, brute = vut_reach_time(v, 0.0, CFG), _brute_reach(v, 0.0, CFG)
    if math.isinf(brute):
        assert math.isinf(exact) or exact > v.t_s + 19.9  # never, or after the brute force
    else:
        assert exact == pytest.approx(brute, abs=1e-2)


@settings(max_examples=100, deadline=None)
@given(v=st.floats(0.0, 8.0), a=st.floats(-3.0, 2.0))
def test_the_stop_distance_matches_a_brute_force_integration(v: float, a: float) -> None:
    h, s, sp, acc = 1e-4, v * CFG.target_lag_s + 0.5 * max(a, 0.0) * CFG.target_lag_s**2, 0.0, a
    sp = v + max(a, 0.0) * CFG.target_lag_s
    while sp > 0.0:
        acc = max(acc - CFG.target_jerk_mps3 * h, -2.0)
        sp_new = max(sp + acc * h, 0.0)
        s += 0.5 * (sp + sp_new) * h
        sp = sp_new
    assert float(stop_distance(np.array([v]), np.array([a]), 2.0, CFG)[0]) == pytest.approx(
        s, abs=2e-3
    )


# -- a closed loop over VUT behaviours and start states ----------------------------------------


@st.composite
def vut_behaviour(draw: st.DrawFn) -> list[float]:
    """A VUT's acceleration, piecewise constant over 0.5 s pieces, within a car's limits and
    ignoring the target altogether: creeping, stopping, going late, committing, going again."""
    return draw(st.lists(st.floats(-6.0, 3.0), min_size=30, max_size=30))


@settings(max_examples=80, deadline=None)
@given(
    accels=vut_behaviour(),
    vut_gap=st.floats(-3.0, 45.0),
    vut_speed=st.floats(0.0, 9.0),
    target_gap=st.floats(0.5, 25.0),
    target_speed=st.floats(0.0, 4.0),
    target_goal=st.floats(1.0, 8.0),
)
def test_the_shielded_target_never_enters_while_the_vut_could_be_in_the_area(
    accels: list[float],
    vut_gap: float,
    vut_speed: float,
    target_gap: float,
    target_speed: float,
    target_goal: float,
) -> None:
    """A target whose planner always wants to drive through at ``target_goal`` against a VUT
    that does what it likes (it does not react to the target).  The target executes each
    shielded trajectory exactly for one 0.1 s cycle, and the shield sees the VUT's state one
    cycle old.  Whenever the target crosses its guarded line while not committed, the VUT must be
    unable, by the shield's own model evaluated independently here (brute force, from the VUT's
    true state at that moment), to be in the area while the target is.  And the target never
    breaks its limits."""
    shield = Shield(LIMITS)
    guard = AREA.s_in_m - CFG.stop_margin_m
    s_t = guard - target_gap
    if s_t + float(stop_distance(np.array([target_speed]), np.array([0.0]), 3.0, CFG)[0]) > guard:
        target_speed = 0.0  # start states from which it could still stop
    v_t, a_t = target_speed, 0.0
    s_v, v_v = VUT_IN - vut_gap, vut_speed
    history: list[tuple[float, float, float]] = []
    sent: Trajectory | None = None
    t, h = 0.0, 0.01
    for _ in range(150):
        history.append((t, s_v, v_v))
        old = history[max(0, len(history) - 2)]  # the VUT's state as the shield sees it
        a_meas = accels[min(int(old[0] / 0.5), len(accels) - 1)]
        seen = VutState(t_s=old[0], s_m=old[1], speed_mps=old[2], s_in_m=VUT_IN,
                        s_out_m=VUT_OUT, accel_mps2=a_meas)  # fmt: skip
        plan = speed_profile(
            t0_s=t, s0_m=s_t, v0_mps=v_t, v_goal_mps=target_goal, accel_max_mps2=2.0,
            decel_max_mps2=3.0, dt_s=DT, steps=51,
        )  # fmt: skip
        out = shield.apply(plan, AREA, seen, t, a_now_mps2=a_t)
        validate(out.trajectory, LIMITS)
        before = s_t
        sent = out.trajectory
        # One cycle of the trajectory, exactly (10 steps of 10 ms, the VUT integrated alongside).
        for k in range(10):
            t_k = t + k * h
            a_v = accels[min(int(t_k / 0.5), len(accels) - 1)]
            v_new = min(max(v_v + a_v * h, 0.0), 15.0)
            s_v += 0.5 * (v_v + v_new) * h
            v_v = v_new
        t += DT
        s_t = float(np.interp(t, sent.t, sent.s))
        v_t = float(np.interp(t, sent.t, sent.v))
        a_t = float(np.interp(t, sent.t, sent.a))
        if before <= guard < s_t:
            # Never across the line towards a VUT that is in the area.
            assert not (VUT_IN <= s_v < VUT_OUT) or out.action == "commit"
        if before <= guard < s_t and out.action == "pass":
            # It crossed the line on a trajectory the shield let through: was it safe?
            enter = float(np.interp(guard, sent.s, sent.t))
            if sent.s[-1] >= AREA.s_out_m:
                leave = float(np.interp(AREA.s_out_m, sent.s, sent.t))
            else:
                leave = sent.t[-1] + (AREA.s_out_m - sent.s[-1]) / max(sent.v[-1], 1e-3)
            left_first = vut_latest_exit(seen, CFG) + CFG.clear_margin_s <= enter
            cannot_reach = seen.s_m < VUT_IN and (
                _brute_reach(seen, t - DT, CFG) >= leave + CFG.clear_margin_s - 5e-3
            )
            assert left_first or cannot_reach, (
                f"entered at {enter:.2f} s, out at {leave:.2f} s, VUT seen at {seen}"
            )
        if s_t >= AREA.s_out_m:
            break
