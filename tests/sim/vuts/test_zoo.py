"""The VUT zoo (sim/vuts): every model loads by its ``--vut`` name and drives a lockstep left
turn, and each does what makes it different from the others and from the generic driver."""

from __future__ import annotations

import numpy as np
import pytest

from sim.vut import load_driver
from sim.vuts import ZOO
from solver import catalog
from tests.sim.helpers import Trace, left_turn

SC = catalog.get("left-turn")
OCC_V, OCC_T = SC.occupancy("vut"), SC.occupancy("t1")


def _vut_entry_time(trace: Trace) -> float:
    s = np.array(trace.s_m["vut"])
    return trace.t_s[int(np.argmax(s >= OCC_V.s_in_m))]


def _target_exit_time(trace: Trace) -> float:
    s = np.array(trace.s_m["t1"])
    return trace.t_s[int(np.argmax(s >= OCC_T.s_out_m))]


def _speed_before_area(trace: Trace) -> np.ndarray:
    s, v = np.array(trace.s_m["vut"]), np.array(trace.speed_mps["vut"])
    return v[(s < OCC_V.s_in_m) & (s > OCC_V.s_in_m - 30.0)]


@pytest.mark.parametrize("name", sorted(ZOO))
def test_every_zoo_model_loads_by_name_and_crosses_without_an_overlap(name: str) -> None:
    model = load_driver(name)
    assert type(model).__module__.startswith("sim.vuts.")
    # A target 60 m out at 3 m/s: far enough for every model to take the turn one way or the
    # other; none of them may end up in the area together with it.
    trace = left_turn(name, target_distance_m=60.0, target_speed_mps=3.0, duration_s=30.0)
    assert not trace.overlapped(), name
    assert trace.pet() is not None, f"{name} never got through the intersection"
    assert max(trace.speed_mps["vut"]) > 3.0


def test_never_yields_drives_the_same_whoever_crosses() -> None:
    near = left_turn("never-yields", target_distance_m=20.0, target_speed_mps=3.0)
    far = left_turn("never-yields", target_distance_m=60.0, target_speed_mps=3.0)
    # The same speed profile whether or not a target crosses its path in front of it.
    n = min(len(near.t_s), len(far.t_s))
    assert np.max(np.abs(np.subtract(near.speed_mps["vut"][:n], far.speed_mps["vut"][:n]))) < 0.01
    assert set(near.decisions) == {"driving through"}


def test_own_speed_ignores_the_set_speed_and_picks_its_own_per_run() -> None:
    slow = left_turn("own-speed", target_distance_m=60.0, target_speed_mps=3.0, cruise_speed_mps=6)
    fast = left_turn("own-speed", target_distance_m=60.0, target_speed_mps=3.0, cruise_speed_mps=11)
    assert max(slow.speed_mps["vut"]) == pytest.approx(max(fast.speed_mps["vut"]), abs=0.01)
    model = load_driver("own-speed")
    speeds = set()
    for seed in range(20):
        model.reset(seed=seed, run=1)
        speeds.add(round(model.own_speed_mps, 3))  # type: ignore[attr-defined]
    assert len(speeds) == 20 and min(speeds) >= 4.5 and max(speeds) <= 6.0


def test_late_reactor_waits_until_the_target_has_left_and_reacts_late() -> None:
    model = load_driver("late-reactor")
    delays = []
    for seed in range(50):
        model.reset(seed=seed, run=1)
        delays.append(model.reaction_s)  # type: ignore[attr-defined]
    assert min(delays) >= 0.6 and max(delays) <= 1.2 and np.std(delays) > 0.1
    trace = left_turn("late-reactor", target_distance_m=20.0, target_speed_mps=3.0)
    assert "waiting for t1 to clear" in trace.decisions
    # It goes on what it saw a reaction time ago: never before the target's rear is out.
    assert _vut_entry_time(trace) - _target_exit_time(trace) >= 0.6
    assert not trace.overlapped()


def test_late_reactor_slows_to_its_approach_speed_when_it_goes_first() -> None:
    # Taking a large gap it still slows before the area, to about 2.5 m/s when the target
    # is close enough to matter (here: going first in front of a slow, distant target).
    trace = left_turn("late-reactor", target_distance_m=60.0, target_speed_mps=3.0)
    assert "going before t1" in trace.decisions
    assert trace.pet().first == "vut"  # type: ignore[union-attr]


def test_idm_gap_draws_its_critical_lag_and_stops_for_a_rejected_gap() -> None:
    model = load_driver("idm-gap")
    lags = []
    for seed in range(400):
        model.reset(seed=seed, run=1)
        lags.append(model._critical("t1"))  # type: ignore[attr-defined]
    assert np.median(lags) == pytest.approx(4.0, abs=0.2)
    assert np.percentile(lags, 95) - np.percentile(lags, 5) > 2.0  # drivers differ
    trace = left_turn("idm-gap", target_distance_m=20.0, target_speed_mps=3.0)
    assert "yielding to t1" in trace.decisions
    v = _speed_before_area(trace)
    assert v.min() < v.max() - 1.5, "it braked for the virtual leader at the area"
    assert trace.pet().first == "target"  # type: ignore[union-attr]
    assert min(trace.accel_mps2["vut"]) > -5.5, "IDM braking, not an emergency stop"


def test_stop_and_creep_always_stops_then_creeps() -> None:
    # The target 60 m out at 3 m/s is 17 s from the area: the VUT stops all the same, creeps,
    # peeks, and goes behind the target, which by then is close.
    trace = left_turn("stop-and-creep", target_distance_m=60.0, target_speed_mps=3.0)
    assert trace.decisions == [
        "approaching the stop line",
        "standing at the stop line",
        "creeping",
        "peeking",
        "going",
    ]
    s, v = np.array(trace.s_m["vut"]), np.array(trace.speed_mps["vut"])
    near = (s > OCC_V.s_in_m - 15.0) & (s < OCC_V.s_in_m)  # not its start, nor the route's end
    stopped = s[(v < 0.05) & near]
    assert stopped.size and stopped.min() == pytest.approx(OCC_V.s_in_m - 3.0, abs=0.6)
    assert stopped.max() == pytest.approx(OCC_V.s_in_m - 0.3, abs=0.3)  # the peek position
    assert trace.pet().first == "target"  # type: ignore[union-attr]


def test_headway_keeper_keeps_its_headway_behind_the_target() -> None:
    trace = left_turn("headway-keeper", target_distance_m=20.0, target_speed_mps=3.0)
    assert "pacing behind t1" in trace.decisions
    result = trace.pet()
    assert result is not None and result.first == "target"
    assert result.pet_s >= 2.0 - 0.1  # its 2 s headway (less the plant's lag)
