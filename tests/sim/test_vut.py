"""The simulated VUT's generic driver: route, curve speed, gap acceptance, emergency braking."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.generic_driver import GenericDriver, crossing_zone, profile, time_to_cover
from sim.vut import AgentView, DriverModelError, load_driver
from solver import catalog
from tests.sim.helpers import left_turn


def view(pid, x, y, yaw, v, length=3.65, width=1.55):
    return AgentView(pid, x, y, yaw, v, 0.0, length, width)


def test_crossing_zone_matches_the_scenario_conflict_area():
    sc = catalog.get("left-turn")
    route = sc.path("vut")
    start = sc.concrete({}).start_pose("t1")
    own = view("vut", 1.75, -60.0, math.pi / 2, 8.0, 4.76, 1.85)
    s_own = float(route.to_frenet(own.x_m, own.y_m)[0])
    target = view("t1", start.x_m, start.y_m, start.yaw_rad, 3.0)
    z = crossing_zone(route, own, s_own, target)
    occ = sc.occupancy("vut")
    # A straight-line prediction of a straight-going target gives the map's conflict area.
    assert z.s_in_m == pytest.approx(occ.s_in_m, abs=0.3)
    assert z.s_out_m == pytest.approx(occ.s_out_m, abs=0.3)
    occ_t = sc.occupancy("t1")
    s_t0 = sc.concrete({}).start_s["t1"]
    assert z.t_other_in_s == pytest.approx((occ_t.s_in_m - s_t0) / 3.0, abs=0.2)
    assert z.t_other_out_s == pytest.approx((occ_t.s_out_m - s_t0) / 3.0, abs=0.2)
    passed = view("t1", -5.25, -30.0, -math.pi / 2, 3.0)
    assert crossing_zone(route, own, s_own, passed) is None
    waiting = view("t1", start.x_m, start.y_m, start.yaw_rad, 0.0)
    assert math.isinf(crossing_zone(route, own, s_own, waiting).t_other_in_s)


def test_time_to_cover():
    assert time_to_cover(10.0, 5.0, 5.0, 2.0, 2.0) == pytest.approx(2.0)
    assert time_to_cover(4.0, 0.0, 10.0, 2.0, 2.0) == pytest.approx(2.0)
    assert time_to_cover(0.0, 0.0, 10.0, 2.0, 2.0) == 0.0
    # 8 -> 4 m/s at 2 m/s^2 takes 12 m and 2 s, then 8 m at 4 m/s
    assert time_to_cover(20.0, 8.0, 4.0, 2.0, 2.0) == pytest.approx(4.0)


def test_alone_it_follows_its_route_within_the_curve_speed_limit():
    trace = left_turn("nominal", target_distance_m=60.0, target_speed_mps=0.0, duration_s=22.0)
    route = catalog.get("left-turn").path("vut")
    s = np.array(trace.s_m["vut"])
    v = np.array(trace.speed_mps["vut"])
    a_lat = v**2 * np.abs(route.curvature_at(s))
    assert a_lat.max() <= 1.1 * profile("nominal").lateral_accel_max_mps2
    assert np.abs(trace.lateral_m["vut"]).max() < 0.1
    assert v.max() == pytest.approx(8.0, abs=0.3)
    assert s[-1] > 150.0, "it drove through the turn"


def test_it_yields_to_a_close_target():
    # 30 m at 3 m/s: the target reaches the area just after the VUT would, too close a gap.
    trace = left_turn("nominal", target_distance_m=30.0, target_speed_mps=3.0)
    result = trace.pet()
    assert result is not None and result.first == "target"
    assert result.pet_s > 1.5
    assert "yielding to t1" in trace.decisions


def test_no_decision_far_from_the_zone():
    """A target that has crossed before the VUT is within its decision horizon is never judged:
    a driver 10 s out does not lock into yielding to a car that has only just set off."""
    trace = left_turn("nominal", target_distance_m=14.0, target_speed_mps=3.0)
    result = trace.pet()
    assert result is not None and result.first == "target"
    assert not any("t1" in d for d in trace.decisions), trace.decisions


def test_it_goes_before_a_far_target():
    trace = left_turn("nominal", target_distance_m=60.0, target_speed_mps=3.0)
    result = trace.pet()
    assert result is not None and result.first == "vut"
    assert result.pet_s > profile("nominal").min_clear_margin_s


def test_profiles_differ_in_the_gaps_they_accept():
    cautious = left_turn("cautious", target_distance_m=60.0, target_speed_mps=3.0, duration_s=15.0)
    assertive = left_turn(
        "assertive", target_distance_m=60.0, target_speed_mps=3.0, duration_s=15.0
    )
    s_point = catalog.get("left-turn").occupancy("vut").s_out_m
    assert max(assertive.s_m["vut"]) > s_point, "assertive went first"
    assert max(cautious.s_m["vut"]) < s_point, "cautious waited"


def test_comfort_limits_hold_outside_emergencies():
    trace = left_turn("nominal", target_distance_m=45.0, target_speed_mps=3.0, duration_s=20.0)
    a = np.array(trace.accel_mps2["vut"])
    jerk = np.abs(np.diff(a)) / 0.01
    assert not any("emergency" in d for d in trace.decisions)
    assert a.min() >= -profile("nominal").max_decel_mps2 - 0.05
    # the plant's own lag keeps it below the driver's jerk limit; stopping adds a small step
    assert np.percentile(jerk, 99.5) <= profile("nominal").jerk_max_mps3 + 0.1


@pytest.fixture(scope="module")
def cut_in():  # type: ignore[no-untyped-def]
    """The target waits, so the VUT goes; 10.5 s in, the target pulls out at 2 m/s^2 when the
    VUT is too close for service braking (one simulation for the tests below)."""
    return left_turn(
        "nominal",
        target_distance_m=10.0,
        target_speed_mps=8.0,
        duration_s=22.0,
        target_delay_s=10.5,
    )


def test_emergency_braking_when_the_target_cuts_in(cut_in):
    """It brakes at the emergency limit and stops short."""
    trace = cut_in
    assert "emergency braking for t1" in trace.decisions
    assert min(trace.accel_mps2["vut"]) < -7.0
    assert not trace.overlapped()


def test_it_moves_off_promptly_after_an_emergency_stop(cut_in):
    """Stopped by AEB for a target that cut in, it sets off once the target has cleared the
    area: within its reaction time and a jerk-limited ramp from rest, not after unwinding the
    9 m/s² brake command at the jerk limit first (2.8 s here before the fix)."""
    trace = cut_in
    assert "emergency braking for t1" in trace.decisions
    t = np.asarray(trace.t_s)
    v = np.asarray(trace.speed_mps["vut"])
    out_m = catalog.get("left-turn").occupancy("t1").s_out_m
    cleared = t[np.argmax(np.asarray(trace.s_m["t1"]) > out_m)]
    stopped = t[(v < 0.05) & (t < cleared + 0.1)]
    assert stopped.size, "it stopped before the target cleared"
    moving = t[(t > stopped[-1]) & (v > 0.5)]
    assert moving.size and moving[0] - cleared < 2.0, (cleared, stopped[-1], moving[:1])
    assert not trace.overlapped()


def test_committed_when_it_is_too_late_to_stop():
    trace = left_turn(
        "nominal",
        target_distance_m=10.0,
        target_speed_mps=8.0,
        duration_s=18.0,
        target_delay_s=11.0,
    )
    assert "committed before t1" in trace.decisions
    assert not trace.overlapped()


@pytest.mark.slow
@pytest.mark.parametrize("vut", ["cautious", "nominal", "assertive"])
@pytest.mark.parametrize(
    ("distance_m", "speed_mps", "delay_s"),
    [(14.0, 3.0, 0.0), (40.0, 6.0, 0.0), (10.0, 8.0, 9.5), (25.0, 5.0, 6.0)],
)
def test_no_overlap_against_a_range_of_targets(vut, distance_m, speed_mps, delay_s):
    trace = left_turn(
        vut,
        target_distance_m=distance_m,
        target_speed_mps=speed_mps,
        duration_s=16.0,
        target_delay_s=delay_s,
    )
    assert not trace.overlapped(), trace.decisions


def test_reaction_delay_holds_the_first_command():
    driver = GenericDriver(profile("nominal"))
    sc = catalog.get("left-turn")
    from sim.vut import Observation

    obs = Observation(
        t_s=0.0,
        dt_s=0.01,
        own=view("vut", 1.75, -66.0, math.pi / 2, 0.0),
        own_s_m=34.5,
        own_l_m=0.0,
        others={},
        route=sc.path("vut"),
        map=sc.map,
        cruise_speed_mps=8.0,
    )
    first = driver.step(obs)
    assert first.accel_mps2 == 0.0 and first.decision == "waiting to react"
    later = [driver.step(obs.__class__(**{**obs.__dict__, "t_s": 0.01 * k})) for k in range(1, 40)]
    assert later[25].accel_mps2 == 0.0  # t = 0.26 s < 0.3 s reaction time
    assert later[-1].accel_mps2 > 0.0 and later[-1].decision == "cruising"


def test_load_driver_errors_say_what_is_wrong(tmp_path):
    with pytest.raises(DriverModelError, match="use one of"):
        load_driver("reckless")
    with pytest.raises(DriverModelError, match="does not exist"):
        load_driver(str(tmp_path / "nope.py") + ":Model")
    bad = tmp_path / "bad.py"
    bad.write_text("class Model:\n    pass\n")
    with pytest.raises(DriverModelError, match="not a driver model"):
        load_driver(f"{bad}:Model")
    assert isinstance(load_driver("cautious"), GenericDriver)
