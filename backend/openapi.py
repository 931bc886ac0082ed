"""The OpenAPI schema without a running server (no database, no broker).

It also publishes the frames of the live stream (``backend.live.frames``): a WebSocket has no
place in OpenAPI, so they are added to the components, from which the frontend's types are
generated like those of every HTTP response.
"""

from __future__ import annotations

import json
from typing import Any

from backend.app import create_app
from backend.live.frames import live_frames_schema
from config.settings import Settings

REF_TEMPLATE = "#/components/schemas/{model}"


def schema() -> dict[str, Any]:
    app = create_app(Settings(database_url="postgresql://schema-only/none"))
    out = app.openapi()
    components: dict[str, Any] = out["components"]["schemas"]
    for name, definition in live_frames_schema(REF_TEMPLATE).items():
        # A model that HTTP responses carry too (RunOut, FieldStatus...) keeps FastAPI's
        # rendering of it: the same class, whose output schema FastAPI writes without defaults.
        components.setdefault(name, definition)
    return out


def schema_json() -> str:
    return json.dumps(schema(), indent=2, sort_keys=True) + "\n"
