"""solver/standoff.py: when both vehicles wait at the conflict area, and what the target does."""

from __future__ import annotations

import pytest

from solver.standoff import (
    ALARM_LINGER_S,
    CLEAR_MARGIN_M,
    DWELL_S,
    GIVE_WAY_S,
    NEAR_M,
    RESOLVE_WITHIN_S,
    REST_SPEED_MPS,
    Approach,
    Standoff,
    StandoffMonitor,
)

# Occupancy intervals: the target enters its area at 10 m and leaves at 17 m, the VUT at 60 / 67 m.
T_IN, T_OUT, V_IN, V_OUT = 10.0, 17.0, 60.0, 67.0


def target(s: float, v: float = 0.0) -> Approach:
    return Approach(s, v, T_IN, T_OUT)


def vut(s: float, v: float = 0.0) -> Approach:
    return Approach(s, v, V_IN, V_OUT)


def run(
    monitor: StandoffMonitor, t_from: float, t_to: float, tgt: Approach, v: Approach
) -> list[Standoff | None]:
    """Update at 10 Hz over [t_from, t_to] with the same states."""
    out = []
    n = round((t_to - t_from) / 0.1)
    for k in range(n + 1):
        out.append(monitor.update(t_from + 0.1 * k, tgt, v))
    return out


def test_the_dwell_fits_the_three_seconds_the_target_has_to_decide() -> None:
    # One 0.1 s cycle and the 0.5 s stale-state bound on top of the dwell still fit.
    assert DWELL_S + 0.1 + 0.5 < RESOLVE_WITHIN_S


def test_both_at_rest_near_the_area_is_a_standoff_after_the_dwell_and_the_target_yields() -> None:
    m = StandoffMonitor("t1")
    states = target(T_IN - 3.0), vut(V_IN - 2.0)
    assert all(s is None for s in run(m, 5.0, 5.0 + DWELL_S - 0.1, *states))
    s = m.update(5.0 + DWELL_S, *states)
    assert s is not None
    assert s.action == "yield"
    assert s.began_at_s == 5.0 and s.decided_at_s == pytest.approx(5.0 + DWELL_S)
    assert s.decided_at_s - s.began_at_s <= RESOLVE_WITHIN_S
    assert s.controls_target and not s.ends_run
    assert s.alarm(s.decided_at_s) == "standoff at the conflict area: target t1 yields"


@pytest.mark.parametrize(
    ("tgt", "v", "why"),
    [
        (target(T_IN - 3.0, REST_SPEED_MPS + 0.05), vut(V_IN - 2.0), "the target is moving"),
        (target(T_IN - 3.0), vut(V_IN - 2.0, 1.0), "the VUT is moving"),
        (target(T_IN - NEAR_M - 0.5), vut(V_IN - 2.0), "the target is far from the area"),
        (target(T_IN - 3.0), vut(V_IN - NEAR_M - 0.5), "the VUT is far from the area"),
        (target(T_OUT + 0.1), vut(V_IN - 2.0), "the target has passed"),
        (target(T_IN - 3.0), vut(V_OUT), "the VUT has passed"),
    ],
)
def test_no_standoff_unless_both_wait_at_rest_near_the_area(
    tgt: Approach, v: Approach, why: str
) -> None:
    m = StandoffMonitor("t1")
    assert all(s is None for s in run(m, 0.0, 10.0, tgt, v)), why


def test_a_stop_shorter_than_the_dwell_is_not_a_standoff() -> None:
    m = StandoffMonitor("t1")
    waiting = target(T_IN - 3.0), vut(V_IN - 2.0)
    run(m, 0.0, DWELL_S - 0.2, *waiting)
    m.update(DWELL_S - 0.1, target(T_IN - 3.0), vut(V_IN - 2.0, 0.5))  # the VUT moved off
    assert all(s is None for s in run(m, DWELL_S, 2 * DWELL_S - 0.1, *waiting))


def test_a_yielding_target_holds_until_the_vut_has_passed_then_is_released() -> None:
    m = StandoffMonitor("t1")
    hold = target(T_IN - 3.0)
    run(m, 0.0, DWELL_S, hold, vut(V_IN - 2.0))
    m.update(2.0, hold, vut(V_IN - 1.0, 2.0))  # the VUT takes the way
    s = m.update(2.5, hold, vut(V_IN + 1.0, 3.0))
    assert s is not None and s.resolved_at_s == 2.5 and s.controls_target
    assert s.alarm(2.5) == "standoff at the conflict area: target t1 yielded, the VUT has the way"
    s = m.update(4.0, hold, vut(V_OUT + 0.1, 4.0))
    assert s is not None and s.released_at_s == 4.0 and not s.controls_target
    assert not s.ends_run
    assert s.alarm(4.0 + ALARM_LINGER_S) is not None  # lingers ...
    assert s.alarm(4.0 + ALARM_LINGER_S + 0.1) is None  # ... then goes


def test_a_vut_that_does_not_take_the_way_ends_the_run() -> None:
    m = StandoffMonitor("t1")
    states = target(T_IN - 3.0), vut(V_IN - 2.0)
    out = run(m, 0.0, DWELL_S + GIVE_WAY_S, *states)
    s = m.standoff
    assert s is not None and s.action == "yield"
    assert s.unresolved_at_s == pytest.approx(DWELL_S + GIVE_WAY_S)
    assert all(o is not None and o.unresolved_at_s is None for o in out[-int(GIVE_WAY_S * 10) : -1])
    assert s.ends_run and s.controls_target  # the target keeps holding while the run ends
    assert s.alarm(DWELL_S + GIVE_WAY_S) == (
        "standoff at the conflict area: target t1 yielded, the VUT did not take the way;"
        " run stopped"
    )


def test_a_vut_that_moves_but_stops_again_gets_the_give_way_time_again() -> None:
    m = StandoffMonitor("t1")
    hold = target(T_IN - 3.0)
    run(m, 0.0, DWELL_S, hold, vut(V_IN - 4.0))
    m.update(DWELL_S + 3.0, hold, vut(V_IN - 3.0, 1.0))  # creeps up
    run(m, DWELL_S + 3.1, DWELL_S + 3.0 + GIVE_WAY_S - 0.1, hold, vut(V_IN - 2.0))
    assert m.standoff is not None and not m.standoff.ends_run
    m.update(DWELL_S + 3.0 + GIVE_WAY_S, hold, vut(V_IN - 2.0))
    assert m.standoff.ends_run


def test_a_target_in_the_area_clears_it_when_the_vut_is_outside_its_path() -> None:
    m = StandoffMonitor("t1")
    run(m, 0.0, DWELL_S, target(T_IN + 1.0), vut(V_IN - CLEAR_MARGIN_M - 0.1))
    s = m.standoff
    assert s is not None and s.action == "clear" and s.controls_target
    assert s.alarm(DWELL_S) == "standoff at the conflict area: target t1 clears the area"
    m.update(DWELL_S + 1.0, target(T_IN + 2.0, 1.0), vut(V_IN - CLEAR_MARGIN_M - 0.1))
    s = m.update(DWELL_S + 8.0, target(T_OUT, 1.0), vut(V_IN - CLEAR_MARGIN_M - 0.1))
    assert s is not None and s.resolved_at_s == s.released_at_s == DWELL_S + 8.0
    assert not s.controls_target and not s.ends_run


def test_a_clearing_target_stops_when_the_vut_moves_towards_its_path() -> None:
    m = StandoffMonitor("t1")
    run(m, 0.0, DWELL_S, target(T_IN + 1.0), vut(V_IN - 2.0))
    s = m.update(DWELL_S + 1.0, target(T_IN + 2.0, 1.0), vut(V_IN - CLEAR_MARGIN_M + 0.1, 1.0))
    assert s is not None and s.action == "clear" and s.ends_run and s.controls_target
    assert s.alarm(DWELL_S + 1.0) == (
        "standoff at the conflict area: target t1 stopped clearing, the VUT moved towards its"
        " path; run stopped"
    )


def test_a_target_in_the_area_never_drives_at_a_vut_in_its_path() -> None:
    m = StandoffMonitor("t1")
    run(m, 0.0, DWELL_S, target(T_IN + 1.0), vut(V_IN - CLEAR_MARGIN_M / 2))
    s = m.standoff
    assert s is not None and s.action == "hold"
    assert s.ends_run and s.unresolved_at_s == s.decided_at_s
    assert s.alarm(DWELL_S) == (
        "standoff at the conflict area: target t1 holds in the area, the VUT is in its path;"
        " run stopped"
    )
