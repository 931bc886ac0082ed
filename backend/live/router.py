"""The live stream: one WebSocket per browser, JSON frames (``backend.live.frames``)."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.auth.service import check_token
from backend.deps import known_accounts
from backend.errors import Unauthorized
from backend.field import service as field_service
from backend.live.frames import FieldFrame

router = APIRouter(tags=["live"])
FIELD_FRAME_S = 0.5


@router.websocket("/api/live")
async def live(websocket: WebSocket, token: str = "") -> None:
    settings = websocket.app.state.settings
    ctx = websocket.app.state.ctx
    try:
        await check_token(
            token,
            secret=settings.secret_key,
            database_url=settings.database_url,
            known=known_accounts(websocket.app),
            fall_back=True,  # the live view must outlast a database outage
        )
    except Unauthorized as exc:
        await websocket.close(code=4401, reason=exc.detail[:120])
        return
    await websocket.accept()
    # ?frames=batch: one WebSocket message per batch (a BatchFrame), for clients that take many
    # participants (docs/architecture.md, "The live stream").
    batched = websocket.query_params.get("frames") == "batch"
    consumer = ctx.hub.subscribe()

    async def field_frames() -> None:
        while True:
            status = field_service.status(ctx)
            ctx.hub.broadcast_to(consumer, FieldFrame(type="field", **dict(status)))
            await asyncio.sleep(FIELD_FRAME_S)

    ticker = asyncio.create_task(field_frames())
    try:
        while True:
            # Frames come encoded and in batches (backend/live/hub.py): one wake-up per batch,
            # and a consumer that fell behind gets each participant's newest state only.
            texts = await consumer.take()
            if batched:
                await websocket.send_text('{"type":"batch","frames":[' + ",".join(texts) + "]}")
            else:
                for text in texts:
                    await websocket.send_text(text)
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        ticker.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await ticker
        ctx.hub.unsubscribe(consumer)
