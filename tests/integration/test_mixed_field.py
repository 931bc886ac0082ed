"""A mixed field end to end (issue 15): the VUT is a VBOX through a gateway — live GNSS
solutions while it waits at its start pose until the run starts, then a .vbo log of its drive
along its route, replayed through the VBO reader — and the target is simulated.  The run
arms, runs, is recorded, and is measured, as on the simulated field."""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import math
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from gateways.fix import GnssFix
from gateways.runtime import Gateway
from gateways.vbo import read_vbo
from mqtt_bridge.client import MqttLink
from mqtt_bridge.participant import offline_will
from solver import catalog
from solver.site import Site
from solver.tracking import PathProjector
from tests.gateways.trajectories import START, Truth, vbo_text
from tests.stack import running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]

SITE = Site.from_dict(
    {"name": "it", "origin": {"lat_deg": 42.3005, "lon_deg": -83.6985, "alt_m": 260.0},
     "x_axis_bearing_deg": 90.0}
)  # fmt: skip
DEVICE_HZ = 100.0
CRUISE_MPS = 8.0
ACCEL_MPS2 = 2.0


class VboxInTheVut:
    """The VUT as its VBOX reports it: live at its start pose until the field starts it (the
    VUT's own driver goes on the start signal), then the replay of a .vbo log of the drive
    along its route, at the log's pace, through the VBO reader."""

    def __init__(self, gateway: Gateway) -> None:
        scenario = catalog.get("left-turn")
        self.route = scenario.path("vut")
        start = scenario.concrete({}).start_pose("vut")
        self.s0, _ = PathProjector(self.route).project(start.x_m, start.y_m)
        self.gateway = gateway
        self.stop = threading.Event()
        self.started_at: float | None = None
        self.s_end = self.s0
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _fix(self, t: float, s: float, v: float, a: float) -> GnssFix:
        x, y = (float(c) for c in self.route.point_at(s))
        lat, lon, alt = SITE.to_wgs84(x, y, 0.0)
        heading = float(SITE.heading_from_yaw(float(self.route.yaw_at(s))))
        return GnssFix(t=t, lat_deg=float(lat), lon_deg=float(lon), alt_m=float(alt),
                       speed_mps=v, heading_deg=heading, accel_mps2=a, quality="rtk_fixed",
                       satellites=14, where="vbox")  # fmt: skip

    def _drive_log(self, t0: float) -> list[GnssFix]:
        """A .vbo log of the drive from ``t0``, read back by the gateway's reader."""
        t = np.arange(0.0, 15.0, 1.0 / DEVICE_HZ)
        t_acc = CRUISE_MPS / ACCEL_MPS2
        v = np.minimum(ACCEL_MPS2 * t, CRUISE_MPS)
        a = np.where(t < t_acc, ACCEL_MPS2, 0.0)
        s = self.s0 + np.where(
            t < t_acc, 0.5 * ACCEL_MPS2 * t * t, 0.5 * CRUISE_MPS * t_acc + CRUISE_MPS * (t - t_acc)
        )
        self.s_end = float(s[-1])
        xy = self.route.point_at(s)
        lat, lon, alt = SITE.to_wgs84(xy[:, 0], xy[:, 1], np.zeros_like(s))
        yaw = self.route.yaw_at(s)
        truth = Truth(t0 + t, xy[:, 0], xy[:, 1], yaw, v, a, lat, lon, alt,
                      SITE.heading_from_yaw(yaw))  # fmt: skip
        created = dt.datetime.fromtimestamp(t0, tz=dt.UTC)
        text = vbo_text(truth).replace(
            f"File created on {START:%d/%m/%Y} @ {START:%H:%M}",
            f"File created on {created:%d/%m/%Y} @ {created:%H:%M}",
        )
        fixes = [f for f in read_vbo(text.splitlines(), name="vut.vbo") if isinstance(f, GnssFix)]
        assert len(fixes) == len(t)
        return fixes

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self.stop.is_set() and self.started_at is None:
            now = time.time()
            if self.gateway.status().mode == "running":
                self.started_at = now
                break
            self.gateway.feed(self._fix(now, self.s0, 0.0, 0.0))
            next_t += 1.0 / DEVICE_HZ
            self.stop.wait(max(0.0, next_t - time.monotonic()))
        if self.started_at is None:
            return
        for fix in self._drive_log(self.started_at):  # replayed at the log's own pace
            if self.stop.wait(max(0.0, fix.t - time.time())):
                return
            self.gateway.feed(fix)
        # The drive is over, the VBOX is not: it goes on reporting where the VUT stopped (the
        # run may outlast the log, e.g. while the target waits to cross behind the VUT).
        next_t = time.monotonic()
        while not self.stop.is_set():
            self.gateway.feed(self._fix(time.time(), self.s_end, 0.0, 0.0))
            next_t += 1.0 / DEVICE_HZ
            self.stop.wait(max(0.0, next_t - time.monotonic()))


def test_a_run_with_a_real_vut_and_a_simulated_target(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    site_file = tmp_path / "site.json"
    site_file.write_text(json.dumps(SITE.to_dict()))
    with running_stack(
        database_url=database_url, mqtt_url=mqtt_url, field_id=field_id, workdir=tmp_path,
        up_args=["--sim-participants", "t1"], extra_env={"TM_SITE": str(site_file)},
    ) as stack:  # fmt: skip
        link = MqttLink(
            mqtt_url,
            client_id=f"gw-{field_id}-vut",
            will=offline_will(field_id, "vut", "vut: the gateway lost its connection"),
        ).connect()
        gateway = Gateway(field_id=field_id, participant="vut", site=SITE, link=link,
                          clock=time.time)  # fmt: skip
        vbox = VboxInTheVut(gateway)
        vbox.thread.start()
        try:
            run_id = stack.schedule("baseline")
            stack.wait_armed(run_id, timeout_s=90)
            field = stack.get("/api/field")
            vut = next(p for p in field["participants"] if p["id"] == "vut")
            assert vut["fix"] == "rtk_fixed" and vut["mode"] == "ready"
            started = stack.post(f"/api/runs/{run_id}/start")
            assert started["state"] == "running"
            done = stack.wait_run_end(run_id, timeout_s=90)
        finally:
            vbox.stop.set()
            vbox.thread.join(timeout=5)
            gateway.publish_status(online=False)
            link.close()
        assert done["state"] == "completed", (done["abort_reason"], stack.tail())
        assert vbox.started_at is not None  # the VUT went on the field's start
        # Where on Earth the run was, recorded with it.
        assert done["site"]["name"] == "it" and done["site"]["origin"]["lat_deg"] == 42.3005
        result = done["result"]
        assert result["min_pet_s"] is not None and math.isfinite(result["min_pet_s"])
        # Recorded as any run: the VUT's states from the gateway, the target's from the sim.
        telemetry = stack.get(f"/api/runs/{run_id}/telemetry")
        assert {"vut", "t1"} <= set(telemetry["participants"])
        vut_speed = np.asarray(telemetry["participants"]["vut"]["speed_mps"])
        assert vut_speed.max() == pytest.approx(CRUISE_MPS, abs=0.05)
        assert len(vut_speed) > 20 * 3  # 20 Hz for more than 3 s
        # Exported with WGS84 and UTM positions (zone 17 N at Ann Arbor), as surveys use them.
        csv_text = httpx.get(
            f"{stack.url}/api/runs/{run_id}/telemetry.csv", headers=stack.headers, timeout=30
        ).text
        rows = list(csv.DictReader(io.StringIO(csv_text)))
        vut_rows = [r for r in rows if r["participant"].strip('"') == "vut"]
        assert vut_rows
        for r in vut_rows[:: max(1, len(vut_rows) // 10)]:
            assert abs(float(r["lat_deg"]) - 42.3005) < 0.01
            assert abs(float(r["lon_deg"]) + 83.6985) < 0.01
            assert 250_000 < float(r["utm_easting_m"]) < 300_000
            assert 4_680_000 < float(r["utm_northing_m"]) < 4_690_000
