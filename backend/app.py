"""The FastAPI application: REST + the live WebSocket + the built frontend."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import uuid
from collections.abc import AsyncIterator
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import OperationalError

from backend.audit import service as audit
from backend.audit.router import router as audit_router
from backend.auth import service as auth_service
from backend.auth.router import router as auth_router
from backend.campaigns.router import router as campaigns_router
from backend.context import AppContext
from backend.dashboards import service as dashboards
from backend.dashboards.router import router as dashboards_router
from backend.deps import known_accounts
from backend.errors import (
    DomainError,
    NotFound,
    database_unavailable_handler,
    domain_error_handler,
)
from backend.field import safety
from backend.field import service as field_service
from backend.field.estop import EstopDispatcher
from backend.field.fastpath import install as install_estop_fast_path
from backend.field.readiness import Tolerances
from backend.field.router import router as field_router
from backend.field.safety import SafetyState
from backend.field.service import roles_of_all_scenarios
from backend.field.site import field_site
from backend.field.supervisor import FieldSupervisor
from backend.field.writer import RecordFeeder
from backend.live.feed import fast_subscriber
from backend.live.hub import LiveHub
from backend.live.router import router as live_router
from backend.outbox import open_outbox
from backend.queue import make_queue
from backend.runs.events import RunEventListener
from backend.runs.links import router as run_links_router
from backend.runs.router import router as runs_router
from backend.scenarios import service as scenario_service
from backend.scenarios.router import router as scenarios_router
from backend.security import install as install_security_headers
from config.settings import Settings
from db import migrate
from db.session import engine_for, session_scope
from mqtt_bridge.client import MqttLink
from mqtt_bridge.commands import Commander
from solver import catalog

log = logging.getLogger(__name__)


def _bootstrap_database(settings: Settings) -> None:
    assert settings.database_url is not None
    migrate.upgrade(settings.database_url)
    with session_scope(settings.database_url) as session:
        scenario_service.sync_catalog(session)
        auth_service.bootstrap_accounts(session, settings=settings)


def _claim_field(database_url: str, field_id: str, instance: str) -> SafetyState:
    with session_scope(database_url) as session:
        return safety.claim(session, field_id, instance=instance)


def _release_field(database_url: str, field_id: str, instance: str) -> None:
    with session_scope(database_url) as session:
        safety.release(session, field_id, instance=instance)


def create_app(settings: Settings) -> FastAPI:
    if settings.database_url is None:
        raise ValueError("the API needs DATABASE_URL (troublemaker up provides one)")

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        database_url = settings.database_url
        assert database_url is not None
        await asyncio.to_thread(_bootstrap_database, settings)
        # The e-stop's and the field view's database-free token check knows every account
        # from the start, not from the first ordinary request after a restart.
        known = known_accounts(app)
        for state in (await asyncio.to_thread(auth_service.account_states, database_url)).values():
            known.saw(state)
        hub = LiveHub(settings.field_id, roles=roles_of_all_scenarios(list(catalog.scenarios())))
        mqtt_user, mqtt_password = settings.mqtt_account("cloud-api")
        link = MqttLink(
            settings.effective_mqtt_url,
            client_id="tm-api",
            username=mqtt_user,
            password=mqtt_password,
        )
        await asyncio.to_thread(link.connect)
        # The live hub has its own receive-only connection on the fast path: at a thousand
        # participants paho and the pydantic codec alone would take a core (docs/protocol.md).
        feed = fast_subscriber(
            hub,
            settings.effective_mqtt_url,
            client_id="tm-api-live",
            username=mqtt_user,
            password=mqtt_password,
        )
        await asyncio.to_thread(feed.start)
        # Every run change, whichever process made it, reaches the browsers through this.
        run_events = app.state.run_events = RunEventListener(
            database_url=database_url, field_id=settings.field_id, hub=hub
        )
        run_events.start()
        commander = Commander(link, settings.field_id)
        # The e-stop has a connection of its own: nothing queued on the other one can delay it.
        estop_link = MqttLink(
            settings.effective_mqtt_url,
            client_id="tm-api-estop",
            username=mqtt_user,
            password=mqtt_password,
        )
        # Opened first: what a crashed API left in its spool (an e-stop's latch) is written
        # before the field's safety state is read back.
        outbox = open_outbox(settings, "api")
        outbox.start()
        await asyncio.to_thread(outbox.flush, 5.0)
        records = RecordFeeder(outbox).start()
        estops = EstopDispatcher(
            estop_link,
            settings.field_id,
            on_record=field_service.record_estop(records, settings.field_id),
        )
        estops.attach()
        await asyncio.to_thread(estop_link.connect)
        estops.start()
        # Both links' liveness (a PUBACK within 1 s) among the field view's services.
        hub.watch_link("api-link", link)
        hub.watch_link("estop-link", estop_link)
        supervisor = FieldSupervisor(
            database_url=settings.database_url,  # type: ignore[arg-type]
            field_id=settings.field_id,
            hub=hub,
            commander=commander,
            tolerances=Tolerances(
                fresh_state_s=settings.fresh_state_s,
                position_m=settings.start_pose_tolerance_m,
                yaw_rad=settings.start_pose_tolerance_rad,
            ),
            estops=estops,
            place_on_reset=settings.reset_mode == "place",
            site=lambda: field_site(settings),
            arm_needs_go=settings.arm_needs_go,
        )
        instance = uuid.uuid4().hex
        supervisor.safety = await asyncio.to_thread(
            _claim_field, database_url, settings.field_id, instance
        )
        queue = make_queue(settings.database_url)  # type: ignore[arg-type]
        app.state.ctx = AppContext(
            link=link,
            hub=hub,
            commander=commander,
            supervisor=supervisor,
            estops=estops,
            records=records,
            outbox=outbox,
            queue=queue,
        )
        app.state.outbox = outbox
        ctx = app.state.ctx

        # A participant's own e-stop latches the field as the operator's does (docs/safety.md).
        def participant_estop(pid: str, why: str) -> None:
            field_service.emergency_stop(ctx, actor=pid, role="participant")

        supervisor.on_participant_estop = participant_estop
        viewers = contextlib.AsyncExitStack()
        app.state.ctx.viewers = await viewers.enter_async_context(
            dashboards.serve(settings, hub=hub, view=supervisor.view)
        )
        task = asyncio.create_task(supervisor.run())
        with queue.open():
            try:
                yield
            finally:
                supervisor.stop()
                await task
                await viewers.aclose()
                estops.stop()
                await asyncio.to_thread(records.stop)
                await asyncio.to_thread(outbox.flush, 5.0)
                await asyncio.to_thread(outbox.close)
                with contextlib.suppress(OperationalError):
                    await asyncio.to_thread(
                        _release_field, database_url, settings.field_id, instance
                    )
                await asyncio.to_thread(run_events.stop)
                feed.stop()
                estop_link.close()
                link.close()
                engine_for(settings.database_url).dispose()  # type: ignore[arg-type]

    app = FastAPI(title="Troublemaker", version="0.1.0", lifespan=lifespan)
    app.state.settings = settings
    app.add_exception_handler(DomainError, domain_error_handler)
    app.add_exception_handler(OperationalError, database_unavailable_handler)
    audit.install(app, secret=settings.secret_key)
    install_estop_fast_path(app)  # in front of the audit middleware and the routing
    install_security_headers(app)
    routers = (
        auth_router,
        scenarios_router,
        runs_router,
        run_links_router,
        campaigns_router,
        dashboards_router,
        field_router,
        live_router,
        audit_router,
    )
    for router in routers:
        app.include_router(router)

    @app.get("/api/health", tags=["health"])
    def health() -> dict[str, str]:
        return {"status": "ok"}

    _mount_frontend(app, settings.frontend_dist)
    return app


def _mount_frontend(app: FastAPI, dist: Path) -> None:
    index = dist / "index.html"
    if not index.exists():

        @app.get("/", include_in_schema=False)
        def no_frontend() -> JSONResponse:
            return JSONResponse(
                {"detail": f"frontend not built: run `make frontend` ({index} is missing)"},
                status_code=503,
            )

        return
    if (dist / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=dist / "assets"), name="assets")

    @app.get("/{path:path}", include_in_schema=False)
    def spa(path: str) -> FileResponse:
        if path.startswith("api/"):
            raise NotFound(f"no API route /{path}")
        candidate = (dist / path).resolve()
        if path and candidate.is_file() and dist.resolve() in candidate.parents:
            return FileResponse(candidate)
        return FileResponse(index)
