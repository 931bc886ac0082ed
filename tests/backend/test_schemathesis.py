"""Property-based calls against the OpenAPI schema (schemathesis): no input gives a 5xx."""

from __future__ import annotations

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given
from hypothesis import settings as hypothesis_settings

from backend.app import create_app
from config.settings import Settings
from tests.backend.conftest import login

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]
EXAMPLES_PER_OPERATION = 25


def test_no_input_gives_a_server_error(settings: Settings) -> None:
    app = create_app(settings)
    with TestClient(app) as client:  # runs the lifespan: database, broker, supervisor
        headers = login(client)
        schema = schemathesis.openapi.from_asgi("/openapi.json", app)
        operations = [result.ok() for result in schema.get_all_operations()]
        assert len(operations) >= 15
        for operation in operations:

            @given(case=operation.as_strategy())
            @hypothesis_settings(
                max_examples=EXAMPLES_PER_OPERATION,
                deadline=None,
                suppress_health_check=list(HealthCheck),
            )
            def check(case: schemathesis.Case) -> None:
                response = case.call(headers=headers)
                assert response.status_code < 500, (case.as_curl_command(), response.text[:300])

            check()
