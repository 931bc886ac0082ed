"""A campaign on the real-time field, driven through a running command centre's API.

`troublemaker campaign --realtime` is the CLI's way to the same campaigns the Campaigns view
schedules: it logs in, schedules the campaign (the backend draws and queues the runs), starts
each run once the field has armed it (reset to its start poses), waits for it to end, and fetches
the campaign file over the completed runs' persisted telemetry (docs/metrics.md).  Starting a
run needs the instructor role; nothing here moves a vehicle except through the API, which keeps
its watchdog, emergency stop and state machine.  Interrupted (Ctrl-C), the running run is
stopped and the campaign's queued runs are cancelled.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx

from backend.runs.states import TERMINAL


class RemoteError(RuntimeError):
    """The command centre refused or could not be reached; the message says which and why."""


@dataclass(frozen=True)
class Remote:
    """An authenticated client of one command centre."""

    url: str
    token: str
    timeout_s: float = 10.0

    @classmethod
    def login(cls, url: str, username: str, password: str) -> Remote:
        url = url.rstrip("/")
        body = _call("POST", f"{url}/api/auth/login", {"username": username, "password": password})
        return cls(url, body["access_token"])

    def get(self, path: str) -> Any:
        return _call("GET", self.url + path, None, self.token, self.timeout_s)

    def post(self, path: str, body: dict[str, Any] | None = None) -> Any:
        return _call("POST", self.url + path, body, self.token, self.timeout_s)


def _call(
    method: str,
    url: str,
    body: dict[str, Any] | None,
    token: str | None = None,
    timeout_s: float = 10.0,
) -> Any:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    try:
        response = httpx.request(method, url, json=body, headers=headers, timeout=timeout_s)
    except httpx.HTTPError as exc:
        raise RemoteError(f"{method} {url}: {exc}") from None
    if response.is_error:
        try:
            detail = response.json().get("detail", response.text)
        except ValueError:
            detail = response.text
        raise RemoteError(f"{method} {url}: {response.status_code} {detail}")
    return response.json()


def _wait(remote: Remote, run_id: int, states: tuple[str, ...], timeout_s: float) -> dict[str, Any]:
    """The run once it is in one of ``states``."""
    deadline = time.monotonic() + timeout_s
    while True:
        run = remote.get(f"/api/runs/{run_id}")
        if run["state"] in states:
            return run
        if time.monotonic() > deadline:
            raise RemoteError(f"run {run_id} is still {run['state']} after {timeout_s:.0f} s")
        time.sleep(0.25)


def _await_arming(
    remote: Remote,
    run_id: int,
    *,
    confirm_go: bool,
    timeout_s: float,
    say: Callable[[str], None],
) -> dict[str, Any]:
    """The run once it is armed or over.  Where the field needs an instructor's go/no-go
    (docs/safety.md), it is confirmed here only with ``confirm_go`` (the CLI's instructor
    confirming as the UI's would, each run's checks all green and printed); otherwise the wait
    says what it waits for, and an instructor confirms in the command centre."""
    deadline = time.monotonic() + timeout_s
    said: int | None = None
    while True:
        run = remote.get(f"/api/runs/{run_id}")
        if run["state"] in ("armed", *TERMINAL):
            return run
        go = remote.get("/api/field").get("gonogo")
        if go and go.get("required") and go.get("run_id") == run_id and not go.get("confirmed"):
            if confirm_go and go.get("go"):
                remote.post(f"/api/field/gonogo/{run_id}/confirm", {"generation": go["generation"]})
                say(f"run {run_id}: go/no-go all green, confirmed (generation {go['generation']})")
            elif said != go.get("generation"):
                said = go.get("generation")
                why = "go" if go.get("go") else f"no-go: {go.get('reason')}"
                say(f"run {run_id}: waiting for an instructor's go/no-go confirmation ({why})")
        if time.monotonic() > deadline:
            raise RemoteError(f"run {run_id} is still {run['state']} after {timeout_s:.0f} s")
        time.sleep(0.25)


def run_campaign(
    remote: Remote,
    request: dict[str, Any],
    *,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    arm_timeout_s: float = 180.0,
    run_timeout_s: float = 300.0,
    confirm_go: bool = False,
    say: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Schedule ``request`` (the body of POST /api/campaigns), run it to the end and return its
    campaign file.  A run that aborts is recorded as the field left it, and the campaign goes
    on; RemoteError for a refusal, a lost command centre or a run that never arms.
    ``confirm_go``: confirm each run's go/no-go when every check is green (see _await_arming)."""
    campaign = remote.post("/api/campaigns", request)
    cid = campaign["id"]
    runs = campaign["runs"]
    current: int | None = None
    try:
        for i, row in enumerate(runs):
            current = row["id"]
            run = _await_arming(
                remote, current, confirm_go=confirm_go, timeout_s=arm_timeout_s, say=say
            )
            if run["state"] == "armed":
                remote.post(f"/api/runs/{current}/start")
                run = _wait(remote, current, TERMINAL, run_timeout_s)
            current = None
            if progress is not None:
                progress(i + 1, len(runs), run)
    except BaseException:
        # Ctrl-C or a lost run: nothing of this campaign may go on moving or stay queued.
        with contextlib.suppress(RemoteError):
            if current is not None:
                remote.post(f"/api/runs/{current}/stop", {"reason": "campaign interrupted"})
        with contextlib.suppress(RemoteError):
            remote.post(f"/api/campaigns/{cid}/cancel")
        raise
    return remote.get(f"/api/campaigns/{cid}/campaign.json")
