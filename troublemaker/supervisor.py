"""``troublemaker up``: start the whole stack as child processes and stop it cleanly.

Order: Postgres (embedded unless DATABASE_URL), broker (embedded unless MQTT_URL), migrations,
then API, bridge, worker and the simulated field.  If any child dies, everything stops: a
half-running command centre is worse than none.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
import urllib.request

from troublemaker.services import EmbeddedBroker, port_open
from troublemaker.settings import EMBEDDED_MQTT_PORT, get_settings

log = logging.getLogger(__name__)


def _wait_http(url: str, timeout_s: float, children: list[subprocess.Popen[bytes]]) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(c.poll() is not None for c in children):
            return False
        try:
            with urllib.request.urlopen(url, timeout=1) as response:
                if response.status == 200:
                    return True
        except OSError:
            pass
        time.sleep(0.3)
    return False


def _terminate(children: list[tuple[str, subprocess.Popen[bytes]]]) -> None:
    for _, child in reversed(children):
        if child.poll() is None:
            child.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + 15
    for name, child in reversed(children):
        try:
            child.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log.warning("%s did not stop in time; killing it", name)
            child.kill()
            child.wait()


def run_stack(*, sim: bool, vut: str) -> int:
    from db import migrate
    from troublemaker.cli import resolved_settings

    settings = get_settings()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    settings = resolved_settings()
    assert settings.database_url is not None
    broker: EmbeddedBroker | None = None
    env = dict(os.environ, DATABASE_URL=settings.database_url)
    if settings.mqtt_url is None:
        if port_open("127.0.0.1", EMBEDDED_MQTT_PORT):
            log.error(
                "port %d is taken: is another `troublemaker up` running? Or set MQTT_URL.",
                EMBEDDED_MQTT_PORT,
            )
            return 1
        broker = EmbeddedBroker(EMBEDDED_MQTT_PORT).start()
        env["MQTT_URL"] = broker.url
        log.info("embedded MQTT broker on %s", broker.url)
    else:
        log.info("using MQTT broker %s", settings.mqtt_url)
    log.info("applying migrations")
    migrate.upgrade(settings.database_url)

    commands = [("api", ["api"]), ("bridge", ["bridge"]), ("worker", ["worker"])]
    if sim:
        commands.append(("sim", ["sim", "--vut", vut]))
    children: list[tuple[str, subprocess.Popen[bytes]]] = []
    stopping = False

    def on_signal(signum: int, frame: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = 0
    try:
        for name, args in commands:
            children.append(
                (
                    name,
                    subprocess.Popen(
                        [sys.executable, "-m", "troublemaker.cli", *args],
                        env=env,
                        start_new_session=True,  # Ctrl-C reaches us; we stop children in order
                    ),
                )
            )
        url = f"http://{settings.api_host}:{settings.api_port}"
        if not _wait_http(f"{url}/api/health", 90, [c for _, c in children]):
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
            for name, child in children:
                if child.poll() is not None:
                    log.error("%s exited with code %s; stopping everything", name, child.returncode)
                    code = 1
                    stopping = True
            time.sleep(0.3)
    finally:
        log.info("stopping")
        _terminate(children)
        if broker is not None:
            broker.stop()
    return code
