"""Start the whole command centre (`troublemaker up`) against the test's database and broker."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from troublemaker.services import free_port

ROOT = Path(__file__).resolve().parent.parent


@dataclass
class Stack:
    url: str
    log: Path
    process: subprocess.Popen[bytes]
    token: str = ""

    @property
    def headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token}"}

    def get(self, path: str) -> Any:
        response = httpx.get(self.url + path, headers=self.headers, timeout=10)
        response.raise_for_status()
        return response.json()

    def post(self, path: str, body: dict[str, Any] | None = None) -> Any:
        response = httpx.post(self.url + path, headers=self.headers, json=body, timeout=10)
        response.raise_for_status()
        return response.json()

    def wait_for(self, what: str, check, timeout_s: float = 60.0):  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < deadline:
            last = check()
            if last:
                return last
            if self.process.poll() is not None:
                raise AssertionError(f"the stack exited while waiting for {what}:\n{self.tail()}")
            time.sleep(0.2)
        raise AssertionError(f"timed out waiting for {what} (last: {last})\n{self.tail()}")

    def schedule(self, method: str = "baseline", params: dict[str, float] | None = None) -> int:
        run = self.post(
            "/api/runs", {"scenario_key": "left-turn", "method": method, "params": params or {}}
        )
        return int(run["id"])

    def wait_armed(self, run_id: int, timeout_s: float = 60.0) -> None:
        try:
            self.wait_for(
                "the run to arm",
                lambda: self.get(f"/api/runs/{run_id}")["state"] == "armed",
                timeout_s,
            )
        except AssertionError as exc:
            raise AssertionError(f"{exc}\nfield: {self.get('/api/field')}") from None

    def start_when_armed(
        self, method: str = "baseline", params: dict[str, float] | None = None
    ) -> int:
        """Schedule a run, wait until the field arms it, start it; its id."""
        run_id = self.schedule(method, params)
        self.wait_armed(run_id)
        self.post(f"/api/runs/{run_id}/start")
        return run_id

    def wait_run_end(self, run_id: int, timeout_s: float = 90.0) -> dict[str, Any]:
        """The run once it has completed or aborted."""

        def ended() -> dict[str, Any] | None:
            run = self.get(f"/api/runs/{run_id}")
            return run if run["state"] in ("completed", "aborted") else None

        return self.wait_for(f"run {run_id} to end", ended, timeout_s)

    def tail(self, lines: int = 60) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])


@contextmanager
def running_stack(
    *,
    database_url: str,
    mqtt_url: str | None,
    field_id: str,
    workdir: Path,
    extra_env: dict[str, str] | None = None,
    up_args: list[str] | None = None,
) -> Iterator[Stack]:
    """``mqtt_url=None``: `up` starts its embedded, authenticated broker on a free port."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k != "MQTT_URL"}
    env.update(
        {
            "DATABASE_URL": database_url,
            "TM_API_PORT": str(port),
            "TM_FIELD_ID": field_id,
            "TM_DATA_DIR": str(workdir / "data"),
            "TM_FRONTEND_DIST": str(ROOT / "frontend" / "dist"),
            "TM_VISER_PORT": "0",  # tests/viewers/test_viser_scene.py covers the scene
            "TM_RERUN_WEB_PORT": "0",  # on where a test asks for it (tests/e2e/test_browser.py)
            # Runs arm unattended unless a test asks for the instructor's go/no-go
            # (tests/e2e/test_gonogo.py).
            "TM_ARM_NEEDS_GO": "0",
            **({"MQTT_URL": mqtt_url} if mqtt_url else {"TM_EMBEDDED_MQTT_PORT": str(free_port())}),
            **(extra_env or {}),
        }
    )
    log = workdir / "stack.log"
    with log.open("wb") as out:
        process = subprocess.Popen(
            [sys.executable, "-m", "troublemaker.cli", "up", *(up_args or [])],
            env=env,
            cwd=ROOT,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    stack = Stack(url=f"http://127.0.0.1:{port}", log=log, process=process)
    try:

        def healthy() -> bool:
            try:
                return httpx.get(stack.url + "/api/health", timeout=1).status_code == 200
            except httpx.HTTPError:
                return False

        stack.wait_for("the API", healthy, timeout_s=90)
        login = httpx.post(
            stack.url + "/api/auth/login",
            json={"username": "admin", "password": "admin"},
            timeout=10,
        )
        login.raise_for_status()
        stack.token = login.json()["access_token"]
        yield stack
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=40)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
