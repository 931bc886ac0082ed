"""The viewers beside the command centre: viser's live 3D scene of the field, and a live Rerun
stream of the running run with Rerun's web viewer.

Both run on loopback.  The Rerun web viewer is served to browsers by the API (``/rerun/``,
proxied from the Rerun server's own web port) under a Content-Security-Policy that lets it talk
to the command centre and the loopback gRPC server only: the viewer's code sends usage analytics
and checks GitHub for releases whatever its server is told, and the policy is what keeps it
from phoning home.  Its data comes from the gRPC server, so the browser must run on the API's
machine (or tunnel both ports there, e.g. ``ssh -L``), as for viser.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import urllib.error
import urllib.request
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol
from urllib.parse import quote

from sqlalchemy.exc import SQLAlchemyError

from backend.dashboards.schemas import Dashboards
from backend.errors import DomainError
from backend.runs import service as runs
from backend.scenarios.service import get_scenario
from db.session import session_scope
from mqtt_bridge.protocol import PlannerMsg
from viewers.rerun_log import LiveRecording, RerunServer

if TYPE_CHECKING:
    from backend.live.hub import LiveHub
    from config.settings import Settings

log = logging.getLogger(__name__)

VIEWER_PATH = "/rerun/"
# Twice the 20 Hz state rate, so that a regular stream is drawn whole.
SAMPLE_S = 0.025


class FieldViewLike(Protocol):
    """What the follower reads of the field supervisor (``FieldSupervisor.view``)."""

    @property
    def state(self) -> str: ...
    @property
    def active_run_id(self) -> int | None: ...


def viewer_csp(grpc_origin: str) -> str:
    """The Content-Security-Policy of the Rerun web viewer: its own files, the wasm, and the
    gRPC server at ``grpc_origin``; no other host (analytics, fonts, release checks)."""
    return "; ".join(
        (
            "default-src 'none'",
            "script-src 'self' 'unsafe-inline' 'wasm-unsafe-eval'",
            "style-src 'self' 'unsafe-inline'",
            "img-src 'self' data: blob:",
            "font-src 'self' data:",
            "worker-src 'self' blob:",
            f"connect-src 'self' {grpc_origin}",
            "base-uri 'none'",
            "form-action 'none'",
        )
    )


@dataclass
class Viewers:
    """The running viewers (none by default)."""

    viser_url: str | None = None
    rerun: RerunServer | None = None

    def urls(self) -> Dashboards:
        rerun_url = None
        if self.rerun is not None:
            rerun_url = f"{VIEWER_PATH}?url={quote(self.rerun.url, safe='')}"
        return Dashboards(viser_url=self.viser_url, rerun_url=rerun_url)

    def rerun_asset(self, path: str) -> tuple[int, bytes, str]:
        """One file of the Rerun web viewer: (HTTP status, body, content type)."""
        if self.rerun is None or self.rerun.web_viewer_port is None:
            return 404, b"the Rerun viewer is not running", "text/plain"
        url = f"http://{self.rerun.bind}:{self.rerun.web_viewer_port}/{quote(path)}"
        try:
            with urllib.request.urlopen(url, timeout=30) as response:
                kind = response.headers.get("Content-Type", "application/octet-stream")
                return response.status, response.read(), kind
        except urllib.error.HTTPError as exc:
            return exc.code, b"", "text/plain"
        except OSError as exc:
            return 502, f"the Rerun viewer does not answer: {exc}".encode(), "text/plain"

    def rerun_csp(self) -> str:
        assert self.rerun is not None
        return viewer_csp(f"http://{self.rerun.bind}:{self.rerun.grpc_port}")


class LiveFeed(Protocol):
    """What the follower reads of the live hub (``backend.live.hub.LiveHub`` has both)."""

    last_planner: PlannerMsg | None

    def links(self) -> Mapping[str, Any]: ...


class LiveRerun:
    """Streams the running run to the Rerun server: a new recording (``run-<id>-live``, named
    "run <id> (live)") with the run's static scene when a run starts running, its states and
    planner output while it runs, closed and renamed "run <id>" when it stops.  Nothing is sent
    while no run runs.

    The server is restarted (same ports) when a run starts after another: the Rerun proxy
    replays its whole buffer to every viewer that connects, static data of *every* recording
    first and then the temporal data oldest first, so a viewer opened during the tenth run had
    to ingest nine past runs before the running one, and showed the running run's map with "The
    recording has no timeline run_time" meanwhile (issue 19).  Fresh, the server holds the
    running run only (and, between runs, the last one).  Past runs are the ``.rrd`` files
    built from the database (``backend/runs/recording.py``).

    It samples the live hub's newest state per participant and newest planner output every
    ``SAMPLE_S``, twice the state rate, so its cost does not depend on the hub's consumer
    machinery or the message rate; a state that a newer one replaced within that period
    is not drawn.  The live viewer is a view, not the record: the run's ``.rrd`` download
    is built from every persisted sample."""

    def __init__(
        self, *, server: RerunServer, hub: LiveFeed, view: FieldViewLike, database_url: str
    ) -> None:
        self.server, self.hub, self.view = server, hub, view
        self.database_url = database_url
        self._server_used = False
        self.live: LiveRecording | None = None
        self.run_id: int | None = None
        self._sent_t: dict[str, float] = {}
        self._sent_planner: PlannerMsg | None = None

    async def run(self) -> None:
        """Follow the field until cancelled."""
        try:
            while True:
                await self._follow()
                if self.live is not None:
                    self._sample(self.live)
                await asyncio.sleep(SAMPLE_S)
        finally:
            if self.live is not None:
                await asyncio.to_thread(self.live.close)

    def _sample(self, live: LiveRecording) -> None:
        for pid, link in self.hub.links().items():
            state, received = link.state, link.state_received_at
            if state is None or received is None or state.t <= self._sent_t.get(pid, -math.inf):
                continue
            self._sent_t[pid] = state.t
            live.log_state(state, received)
        planner = self.hub.last_planner
        if planner is not None and planner is not self._sent_planner:
            self._sent_planner = planner
            live.log_planner(planner)

    async def _follow(self) -> None:
        running = self.view.active_run_id if self.view.state == "running" else None
        if running == self.run_id:
            return
        old, self.live, self.run_id = self.live, None, running
        self._sent_t.clear()  # a new recording: the current state is news to it
        if old is not None:
            await asyncio.to_thread(old.close)
        if running is None:
            return
        try:
            if self._server_used:
                await self.server.restart()
            self._server_used = True
            self.live = await asyncio.to_thread(self._open, running)
        except (RuntimeError, SQLAlchemyError, DomainError) as exc:
            log.warning("run %s: no live Rerun stream: %s", running, exc)

    def _open(self, run_id: int) -> LiveRecording:
        with session_scope(self.database_url) as session:
            run = runs.get_run(session, run_id)
            key, t0 = run.scenario_key, run.started_at
        return LiveRecording(get_scenario(key), connect_url=self.server.url, run_id=run_id, t0=t0)


@contextlib.asynccontextmanager
async def serve(settings: Settings, *, hub: LiveHub, view: FieldViewLike) -> AsyncIterator[Viewers]:
    """Start the viewers the settings ask for (``viser_port``, ``rerun_web_port``; 0 = off),
    for as long as the context lasts.  A Rerun server that does not start is logged and left
    off: the command centre runs without it."""
    viewers = Viewers()
    async with contextlib.AsyncExitStack() as stack:
        if settings.viser_port:
            from solver import catalog
            from viewers.viser_scene import serve_field_scene

            scene = await asyncio.to_thread(
                serve_field_scene,
                next(iter(catalog.scenarios().values())),
                hub,
                port=settings.viser_port,
            )
            stack.callback(scene.close)
            viewers.viser_url = scene.url
        if settings.rerun_web_port:
            server = RerunServer(
                settings.data_dir / "rerun",
                grpc_port=settings.rerun_grpc_port,
                web_viewer_port=settings.rerun_web_port,
            )
            try:
                server.start()  # on this (the main) thread: the server lives as long as it
            except RuntimeError as exc:
                log.warning("the live Rerun viewer is off: %s", exc)
            else:
                stack.callback(server.stop)
                assert settings.database_url is not None
                follower = LiveRerun(
                    server=server, hub=hub, view=view, database_url=settings.database_url
                )
                task = asyncio.create_task(follower.run())
                stack.push_async_callback(_cancel, task)
                viewers.rerun = server
        yield viewers


async def _cancel(task: asyncio.Task[None]) -> None:
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await task
