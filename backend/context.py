"""What the API process holds for its lifetime: the broker links, the live hub, the supervisor,
the e-stop dispatcher and the job queue.  Built in the app's lifespan; routes reach it through
``ContextDep``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import procrastinate
from fastapi import Depends, Request

from backend.dashboards.service import Viewers
from backend.field.estop import EstopDispatcher
from backend.field.supervisor import FieldSupervisor
from backend.field.writer import RecordFeeder
from backend.live.hub import LiveHub
from db.outbox import Outbox
from mqtt_bridge.client import MqttLink
from mqtt_bridge.commands import Commander


@dataclass
class AppContext:
    link: MqttLink
    hub: LiveHub
    commander: Commander
    supervisor: FieldSupervisor
    estops: EstopDispatcher
    records: RecordFeeder
    """Hands the records that follow an e-stop to the outbox, in order, off the caller's thread."""
    outbox: Outbox
    queue: procrastinate.App
    viewers: Viewers = field(default_factory=Viewers)


async def get_context(request: Request) -> AppContext:
    return request.app.state.ctx


ContextDep = Annotated[AppContext, Depends(get_context)]
