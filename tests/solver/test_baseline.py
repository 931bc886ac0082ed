import pytest

from solver.baseline import BaselineTrigger


def test_waits_until_the_window_then_keeps_going() -> None:
    trigger = BaselineTrigger()
    assert trigger.desired_speed(t_s=0.0, vut_time_to_conflict_s=9.0) == 0.0
    assert trigger.desired_speed(t_s=1.0, vut_time_to_conflict_s=None) == 0.0
    assert trigger.desired_speed(t_s=2.0, vut_time_to_conflict_s=5.4) == 3.0
    assert trigger.triggered_at_s == 2.0
    # Once triggered it keeps its constant speed whatever the VUT does.
    assert trigger.desired_speed(t_s=3.0, vut_time_to_conflict_s=20.0) == 3.0


def test_a_jump_over_the_window_between_samples_still_triggers() -> None:
    trigger = BaselineTrigger()
    assert trigger.desired_speed(t_s=0.0, vut_time_to_conflict_s=6.0) == 0.0
    assert trigger.desired_speed(t_s=1.2, vut_time_to_conflict_s=4.2) == 3.0


def test_below_the_window_never_triggers() -> None:
    trigger = BaselineTrigger()
    assert trigger.desired_speed(t_s=0.0, vut_time_to_conflict_s=2.0) == 0.0
    assert trigger.triggered_at_s is None


def test_empty_window_is_refused() -> None:
    with pytest.raises(ValueError, match="empty"):
        BaselineTrigger(ttc_min_s=6.0, ttc_max_s=5.0)
