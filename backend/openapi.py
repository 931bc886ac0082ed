"""The OpenAPI schema without a running server (no database, no broker)."""

from __future__ import annotations

import json

from backend.app import create_app
from config.settings import Settings


def schema_json() -> str:
    app = create_app(Settings(database_url="postgresql://schema-only/none"))
    return json.dumps(app.openapi(), indent=2, sort_keys=True) + "\n"
