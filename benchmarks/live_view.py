"""Live view under load: 10 participants at 20 Hz, from the broker to the pixels.

Starts the command centre without its simulated field (``troublemaker up --no-sim``: API, bridge,
worker) on the database and broker given by DATABASE_URL and MQTT_URL (a fresh database on that
server, dropped afterwards; embedded ones otherwise), publishes the state of N participants at
20 Hz with the sender's timestamps through ``mqtt_bridge.client.MqttLink``, and opens the live
view in headless Debian chromium. The page's paint-lag probe (``window.__tmPaintLag``,
frontend/src/live/paintLag.ts) records, for every state message, its arrival in the page and the
paint of the first map frame that shows it; this script drains it every few seconds.

Reported (JSON):

* ``arrival_to_paint_ms``: WebSocket handler to painted frame, in the page (the goal: p99 ≤ 100);
* ``sender_to_paint_ms`` and ``sender_to_arrival_ms``: from the sender's timestamp, so broker, hub
  and socket included (same machine, same clock);
* ``backlog``: whether the page falls behind over the run: the trend (least squares) of the
  sender-to-arrival latency in ms per s, the same per 10 s window, and the messages still
  unpainted at each drain. A page that cannot keep up shows a latency that grows with time, not
  just a high one; the goal is no growth (trend below 0.5 ms/s, i.e. < 30 ms over 60 s);
* ``delivery``: messages sent in the measured span, and how many of them were painted (the hub
  drops the oldest frames of a consumer that falls too far behind: those are never painted).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from benchmarks.bridge import scratch_database
from db.session import libpq_url
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import StateMsg, StatusMsg
from mqtt_bridge.topics import participant_topic
from troublemaker.services import EmbeddedBroker, free_port

ROOT = Path(__file__).resolve().parent.parent
DIST = ROOT / "frontend" / "dist"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--no-first-run",
]
RATE_HZ = 20.0
DRAIN_EVERY_S = 5.0
WINDOW_S = 10.0
SETTLE_S = 1.0
GOAL_P99_MS = 100.0
GOAL_TREND_MS_PER_S = 0.5


def _participant_ids(n: int) -> list[str]:
    return ["vut"] + [f"t{i}" for i in range(1, n)]


def _pose(k: int, n: int, t: float) -> tuple[float, float, float, float]:
    """Participant k of n drives a circle of its own inside the intersection box (±35 m)."""
    radius = 8.0 + 24.0 * k / max(1, n - 1)
    speed = 6.0
    omega = speed / radius
    phase = 2 * math.pi * k / n + omega * t
    x, y = radius * math.cos(phase), radius * math.sin(phase)
    yaw = math.atan2(math.sin(phase + math.pi / 2), math.cos(phase + math.pi / 2))
    return x, y, yaw, speed


class Field:
    """N participants publishing state at 20 Hz on a fixed schedule, as VBOXes and chassis do."""

    def __init__(self, link: MqttLink, field_id: str, n: int) -> None:
        self.link, self.field_id, self.pids = link, field_id, _participant_ids(n)
        self.sent_t: list[float] = []
        self.late_ticks = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="field", daemon=True)

    def start(self) -> None:
        for pid in self.pids:
            status = StatusMsg(
                participant=pid, seq=0, t=time.time(), online=True, mode="ready", ready=True
            )
            self.link.publish(
                participant_topic(self.field_id, pid, "status"), status, qos=1, retain=True
            )
        self._thread.start()

    def stop(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=5)
        for pid in self.pids:  # as a participant's last will would
            status = StatusMsg(participant=pid, seq=1, t=time.time(), online=False)
            self.link.publish(
                participant_topic(self.field_id, pid, "status"), status, qos=1, retain=True
            )

    def _run(self) -> None:
        period = 1.0 / RATE_HZ
        t0 = time.time()
        next_tick = time.monotonic()
        seq = 0
        while not self._stop.is_set():
            seq += 1
            now = time.time()
            for k, pid in enumerate(self.pids):
                x, y, yaw, v = _pose(k, len(self.pids), now - t0)
                t = time.time()
                msg = StateMsg(
                    participant=pid,
                    seq=seq,
                    t=t,
                    x_m=x,
                    y_m=y,
                    yaw_rad=yaw,
                    speed_mps=v,
                    accel_mps2=0.0,
                )
                self.link.publish(participant_topic(self.field_id, pid, "state"), msg)
                self.sent_t.append(t)
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                self.late_ticks += 1
                next_tick = time.monotonic()


@contextlib.contextmanager
def _database() -> Iterator[str | None]:
    """A fresh database on DATABASE_URL's server (dropped afterwards), or None: embedded."""
    server = os.environ.get("DATABASE_URL")
    if not server:
        yield None
        return
    with scratch_database(libpq_url(server)) as url:
        yield url


@contextlib.contextmanager
def _stack(workdir: Path, field_id: str) -> Iterator[tuple[str, str]]:
    """`troublemaker up --no-sim`; yields (API URL, MQTT URL)."""
    broker = None
    mqtt_url = os.environ.get("MQTT_URL")
    if not mqtt_url:
        broker = EmbeddedBroker(free_port()).start()
        mqtt_url = broker.url
    port = free_port()
    with _database() as database_url:
        env = dict(
            os.environ,
            MQTT_URL=mqtt_url,
            TM_FIELD_ID=field_id,
            TM_API_PORT=str(port),
            TM_DATA_DIR=str(workdir / "data"),
            TM_FRONTEND_DIST=str(DIST),
            TM_LOG_LEVEL="WARNING",
        )
        if database_url:
            env["DATABASE_URL"] = database_url
        log = (workdir / "stack.log").open("wb")
        process = subprocess.Popen(
            [sys.executable, "-m", "troublemaker.cli", "up", "--no-sim"],
            env=env,
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        url = f"http://127.0.0.1:{port}"
        try:
            deadline = time.monotonic() + 120
            while True:
                with contextlib.suppress(httpx.HTTPError):
                    if httpx.get(f"{url}/api/health", timeout=1).status_code == 200:
                        break
                if process.poll() is not None or time.monotonic() > deadline:
                    tail = (workdir / "stack.log").read_text(errors="replace")[-3000:]
                    raise RuntimeError(f"the stack did not come up:\n{tail}")
                time.sleep(0.3)
            yield url, mqtt_url
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                try:
                    process.wait(timeout=40)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
            log.close()
            if broker is not None:
                broker.stop()


def _stats(values: np.ndarray) -> dict[str, float | None]:
    if values.size == 0:
        return {"p50": None, "p90": None, "p99": None, "max": None, "mean": None}
    return {
        "p50": round(float(np.percentile(values, 50)), 2),
        "p90": round(float(np.percentile(values, 90)), 2),
        "p99": round(float(np.percentile(values, 99)), 2),
        "max": round(float(values.max()), 2),
        "mean": round(float(values.mean()), 2),
    }


def _trend_ms_per_s(t_s: np.ndarray, latency_ms: np.ndarray) -> float | None:
    if t_s.size < 2 or float(t_s.max() - t_s.min()) <= 0:
        return None
    slope, _ = np.polyfit(t_s, latency_ms, 1)
    return round(float(slope), 3)


def run_live_view_bench(
    *,
    participants: int = 10,
    duration_s: float = 60.0,
    warmup_s: float = 5.0,
    screenshot: Path | None = None,
) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    if not (DIST / "index.html").exists():
        raise SystemExit(f"{DIST / 'index.html'} is missing: build the frontend (make frontend)")
    field_id = f"lv{uuid.uuid4().hex[:6]}"
    drains: list[dict[str, Any]] = []
    samples: list[list[float]] = []
    t_from = t_to = 0.0
    with (
        tempfile.TemporaryDirectory(prefix="tm-live-view-") as tmp,
        _stack(Path(tmp), field_id) as (url, mqtt_url),
    ):
        login = httpx.post(
            f"{url}/api/auth/login", json={"username": "admin", "password": "admin"}, timeout=10
        )
        login.raise_for_status()
        body = login.json()
        session = json.dumps(
            {"token": body["access_token"], "username": body["username"], "role": body["role"]}
        )
        link = MqttLink(mqtt_url, client_id="live-view-bench").connect()
        field = Field(link, field_id, participants)
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(
                    executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True
                )
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                page.add_init_script(
                    f"sessionStorage.setItem('troublemaker.session', {json.dumps(session)})"
                )
                page.goto(url)
                page.get_by_test_id("map").wait_for(timeout=30_000)
                page.wait_for_function("window.__tmPaintLag !== undefined", timeout=30_000)
                page.evaluate("window.__tmPaintLag.enable()")
                field.start()
                page.wait_for_selector("[data-testid=link-status][data-state=live]", timeout=30_000)
                # Measured: the messages sent in [t_from, t_to], sender clock.
                t_from = time.time() + warmup_s
                t_to = t_from + duration_s
                last_drain = time.time()
                while time.time() < t_to + SETTLE_S:
                    time.sleep(max(0.0, min(DRAIN_EVERY_S, t_to + SETTLE_S - time.time())))
                    publishing = time.time() < t_to
                    if not publishing:
                        field.stop()
                    report = page.evaluate("window.__tmPaintLag.drain()")
                    now = time.time()
                    samples.extend(report["samples"])
                    drains.append(
                        {
                            "at_s": round(now - t_from, 1),
                            "frames_per_s": round(report["frames"] / (now - last_drain), 1),
                            "pending": report["pending"],
                            "publishing": publishing,
                        }
                    )
                    last_drain = now
                if screenshot is not None:
                    page.screenshot(path=str(screenshot))
                browser.close()
        finally:
            field.stop()
            link.close()

    every = np.array(samples, dtype=float).reshape(-1, 5)
    data = every[(every[:, 4] >= t_from) & (every[:, 4] <= t_to)]
    sent_s = data[:, 4] - t_from
    lag, sent_to_paint, sent_to_arrival = data[:, 1], data[:, 2], data[:, 3]
    published = sum(1 for t in field.sent_t if t_from <= t <= t_to)
    windows = []
    for w0 in np.arange(0.0, duration_s, WINDOW_S):
        sel = (sent_s >= w0) & (sent_s < w0 + WINDOW_S)
        windows.append(
            {
                "from_s": float(w0),
                "messages": int(sel.sum()),
                "sender_to_arrival_p50_ms": _stats(sent_to_arrival[sel])["p50"],
                "arrival_to_paint_p99_ms": _stats(lag[sel])["p99"],
            }
        )
    trend = _trend_ms_per_s(sent_s, sent_to_arrival)
    fps = [d["frames_per_s"] for d in drains if d["publishing"]]
    p99 = _stats(lag)["p99"]
    growing = trend is None or trend > GOAL_TREND_MS_PER_S
    return {
        "benchmark": "live_view",
        "participants": participants,
        "rate_hz": RATE_HZ,
        "duration_s": duration_s,
        "broker": os.environ.get("MQTT_URL") or "embedded Mosquitto",
        "browser": "headless Debian chromium, software rendering",
        "cores": os.cpu_count(),
        "arrival_to_paint_ms": _stats(lag),
        "sender_to_paint_ms": _stats(sent_to_paint),
        "sender_to_arrival_ms": _stats(sent_to_arrival),
        "map_frames_per_s": round(float(np.mean(fps)), 1) if fps else None,
        "backlog": {
            "sender_to_arrival_trend_ms_per_s": trend,
            "windows": windows,
            "pending_at_drains": [d["pending"] for d in drains if d["publishing"]],
            "growing": growing,
        },
        "delivery": {
            "published": published,
            "painted": len(data),
            "not_painted": published - len(data),
            "publisher_late_ticks": field.late_ticks,
        },
        "goal": {
            "arrival_to_paint_p99_ms": GOAL_P99_MS,
            "sender_to_arrival_trend_ms_per_s": GOAL_TREND_MS_PER_S,
        },
        "pass": p99 is not None and p99 <= GOAL_P99_MS and not growing,
        "screenshot": str(screenshot) if screenshot else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, required=True, help="write the results here")
    parser.add_argument("--participants", type=int, default=10)
    parser.add_argument("--duration", type=float, default=60.0, help="measured seconds")
    args = parser.parse_args()
    args.json.parent.mkdir(parents=True, exist_ok=True)
    result = run_live_view_bench(
        participants=args.participants,
        duration_s=args.duration,
        screenshot=args.json.with_suffix(".png"),
    )
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(
        json.dumps(
            {
                "arrival_to_paint_ms": result["arrival_to_paint_ms"],
                "backlog_trend_ms_per_s": result["backlog"]["sender_to_arrival_trend_ms_per_s"],
                "pass": result["pass"],
            }
        )
    )


if __name__ == "__main__":
    main()
