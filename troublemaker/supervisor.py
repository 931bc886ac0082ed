"""``troublemaker up``: start the whole stack as child processes and stop it cleanly.

Order: Postgres (embedded unless DATABASE_URL), the broker (Debian's Mosquitto, embedded unless
MQTT_URL, a child like the others), migrations, then API, bridge, worker and the simulated field.
A child that dies is restarted (a dead worker has already had its run aborted by the field
supervisor, and the targets stopped by their own watchdogs; a restarted broker is reconnected to
by every client); a child that keeps dying stops everything, because a crash loop on a track day
needs a human, not more restarts.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
import urllib.request
from collections import deque
from dataclasses import dataclass, field

from config.settings import get_settings
from troublemaker.services import (
    broker_accounts,
    mosquitto_binary,
    port_open,
    resolved_settings,
    wait_listening,
)

log = logging.getLogger(__name__)

CRASH_WINDOW_S = 60.0
MAX_RESTARTS_IN_WINDOW = 3


@dataclass
class Child:
    name: str
    args: list[str]
    env: dict[str, str]
    process: subprocess.Popen[bytes] | None = None
    restarts: deque[float] = field(default_factory=deque)

    def start(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "troublemaker.cli", *self.args],
            env=self.env,
            start_new_session=True,  # Ctrl-C reaches `up` only; it stops the children in order
        )

    def exited(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def may_restart(self, now: float) -> bool:
        while self.restarts and now - self.restarts[0] > CRASH_WINDOW_S:
            self.restarts.popleft()
        return len(self.restarts) < MAX_RESTARTS_IN_WINDOW


def _wait_http(url: str, timeout_s: float, children: list[Child]) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(c.exited() is not None for c in children):
            return False
        try:
            with urllib.request.urlopen(url, timeout=1) as response:
                if response.status == 200:
                    return True
        except OSError:
            pass
        time.sleep(0.3)
    return False


def _terminate(children: list[Child]) -> None:
    running = [c for c in reversed(children) if c.process is not None]
    for child in running:
        if child.exited() is None:
            child.process.send_signal(signal.SIGTERM)  # type: ignore[union-attr]
    deadline = time.monotonic() + 15
    for child in running:
        try:
            child.process.wait(timeout=max(0.1, deadline - time.monotonic()))  # type: ignore[union-attr]
        except subprocess.TimeoutExpired:
            log.warning("%s did not stop in time; killing it", child.name)
            child.process.kill()  # type: ignore[union-attr]
            child.process.wait()  # type: ignore[union-attr]


def run_stack(*, sim: bool, vut: str, sim_participants: str | None = None) -> int:
    from db import migrate

    settings = get_settings()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    settings = resolved_settings()
    assert settings.database_url is not None
    env = dict(os.environ, DATABASE_URL=settings.database_url)
    children: list[Child] = []
    if settings.mqtt_url is None:
        port = settings.embedded_mqtt_port
        if port_open("127.0.0.1", port):
            log.error(
                "port %d is taken: is another `troublemaker up` running? Set "
                "TM_EMBEDDED_MQTT_PORT, or MQTT_URL for a broker of your own.",
                port,
            )
            return 1
        try:
            mosquitto_binary()
        except FileNotFoundError as exc:
            log.error("%s", exc)
            return 1
        credentials = broker_accounts(settings.data_dir, settings.field_id)
        env["MQTT_URL"] = f"mqtt://127.0.0.1:{port}"
        env["TM_MQTT_CREDENTIALS"] = str(credentials)
        # `troublemaker broker` writes the config from these accounts and becomes Mosquitto.
        broker = Child("broker", ["broker", "--port", str(port)], env)
        broker.start()
        assert broker.process is not None
        try:
            wait_listening("127.0.0.1", port, broker.process, timeout_s=15)
        except RuntimeError as exc:
            log.error("%s", exc)
            _terminate([broker])
            return 1
        children.append(broker)
        log.info(
            "embedded MQTT broker on %s (Mosquitto; authenticated, per-participant ACL)",
            env["MQTT_URL"],
        )
    else:
        log.info("using MQTT broker %s", settings.mqtt_url)
    log.info("applying migrations")
    try:
        migrate.upgrade(settings.database_url)
    except Exception:
        _terminate(children)
        raise

    specs = [("api", ["api"]), ("bridge", ["bridge"]), ("worker", ["worker"])]
    if sim:
        reset = "--place" if settings.reset_mode == "place" else "--drive-back"
        only = [] if sim_participants is None else ["--participants", sim_participants]
        specs.append(("sim", ["sim", "--vut", vut, reset, *only]))
    services = [Child(name, args, env) for name, args in specs]
    # The broker first: `_terminate` stops them in reverse order, the broker last.
    children += services
    stopping = False

    def on_signal(signum: int, frame: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 0
    try:
        for child in services:
            child.start()
        url = f"http://{settings.api_host}:{settings.api_port}"
        if not _wait_http(f"{url}/api/health", 90, children):
            log.error("the API did not come up; stopping")
            return 1
        print(
            f"\n  Troublemaker command centre: {url}\n"
            f"  log in as {settings.admin_username} (password from TM_ADMIN_PASSWORD"
            f"{', default admin' if settings.env == 'development' else ''})\n"
            "  Ctrl-C stops everything.\n",
            flush=True,
        )
        while not stopping:
            now = time.monotonic()
            for child in children:
                status = child.exited()
                if status is None or stopping:
                    continue
                if child.may_restart(now):
                    log.error("%s exited with code %s; restarting it", child.name, status)
                    child.restarts.append(now)
                    child.start()
                else:
                    log.error(
                        "%s died %d times within %.0f s; stopping everything",
                        child.name,
                        MAX_RESTARTS_IN_WINDOW + 1,
                        CRASH_WINDOW_S,
                    )
                    code, stopping = 1, True
            time.sleep(0.3)
    finally:
        log.info("stopping")
        _terminate(children)
    return code
