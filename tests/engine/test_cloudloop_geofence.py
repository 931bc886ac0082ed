"""Geofences (issue 15): a plan that would leave a target's area is never sent (the target
stops instead), a participant outside its area e-stops the run, and so does one that has been
without an RTK fix for too long while running.  In lockstep, through the real codec."""

from __future__ import annotations

import numpy as np
import pytest

from engine.cloudloop import CloudLoop
from engine.lockstep import run_lockstep
from mqtt_bridge.protocol import StateMsg
from mqtt_bridge.topics import participant_topic
from sim.transport import ManualScheduler, MemoryBus
from solver import catalog
from solver.closedloop import RunLoop
from solver.site import Site

ORIGIN = {"lat_deg": 42.3005, "lon_deg": -83.6985, "alt_m": 260.0}


def _box(x: float, y: float, half_m: float) -> dict[str, object]:
    return {
        "frame": "map",
        "points": [[x - half_m, y - half_m], [x + half_m, y - half_m],
                   [x + half_m, y + half_m], [x - half_m, y + half_m]],
    }  # fmt: skip


def _site(**areas: dict[str, object]) -> Site:
    return Site.from_dict(
        {"name": "fenced", "origin": ORIGIN, "x_axis_bearing_deg": 90.0, "participant_areas": areas}
    )


def test_a_plan_that_would_leave_the_targets_area_is_never_sent() -> None:
    concrete = catalog.get("left-turn").concrete({})
    start = concrete.start_pose("t1")
    site = _site(t1=_box(start.x_m, start.y_m, 4.0))
    run = run_lockstep(concrete, method="troublemaker", site=site)
    assert any("t1: its plan would leave its area; stopped instead" in a for _, a in run.alarms)
    t1 = run.samples["t1"]
    moved = np.hypot(np.asarray(t1["x"]) - start.x_m, np.asarray(t1["y"]) - start.y_m)
    assert moved.max() < 4.0  # it never drove out of its area


def test_a_participant_outside_its_area_e_stops_the_run() -> None:
    concrete = catalog.get("left-turn").concrete({})
    start = concrete.start_pose("vut")
    run = run_lockstep(
        concrete, method="baseline", site=_site(vut=_box(start.x_m, start.y_m, 15.0))
    )
    assert run.outcome.state == "aborted" and run.outcome.emergency
    assert run.outcome.reason is not None and run.outcome.reason.startswith(
        "vut is outside its area"
    )


def test_a_field_without_fences_runs_as_before() -> None:
    concrete = catalog.get("left-turn").concrete({})
    fenced = run_lockstep(concrete, method="baseline", site=_site())
    plain = run_lockstep(concrete, method="baseline")
    assert fenced.outcome == plain.outcome
    assert fenced.result.min_pet_s == plain.result.min_pet_s


@pytest.mark.parametrize(("fix", "aborts"), [("rtk_float", True), ("rtk_fixed", False)])
def test_a_participant_off_rtk_for_too_long_e_stops_the_run(fix: str, aborts: bool) -> None:
    scheduler = ManualScheduler(1000.0)
    bus = MemoryBus(scheduler)
    concrete = catalog.get("left-turn").concrete({})
    loop = RunLoop(concrete, method="baseline", t_start_s=scheduler.now())
    cloud = CloudLoop(loop=loop, link=bus.link("worker"), field_id="f", run_id=1,
                      clock=scheduler.now, rtk_loss_s=1.0)  # fmt: skip
    cloud.attach()
    cloud.start(cruise_speed_mps=None)
    links = {pid: bus.link(pid) for pid in ("vut", "t1")}
    outcome = None
    for k in range(40):  # 2 s at 20 Hz, t1 on `fix`
        now = scheduler.now()
        for pid, link in links.items():
            pose = concrete.start_pose(pid)
            link.publish(participant_topic("f", pid, "state"), StateMsg(
                participant=pid, seq=k, t=now, x_m=pose.x_m, y_m=pose.y_m, yaw_rad=pose.yaw_rad,
                speed_mps=0.0, accel_mps2=0.0, fix=fix if pid == "t1" else "rtk_fixed",  # type: ignore[arg-type]
            ))  # fmt: skip
        scheduler.advance(now + 0.05)
        outcome = cloud.cycle(scheduler.now()) or outcome
        if outcome is not None:
            break
    if aborts:
        assert outcome is not None and outcome.emergency
        assert outcome.reason is not None and "t1: no RTK fix for 1." in outcome.reason
    else:
        assert outcome is None or not outcome.emergency
