"""Shared fixtures: a real Postgres and a real MQTT broker for the tests that need them.

Each is the server named by DATABASE_URL / MQTT_URL when set, otherwise an embedded one started
for this test session (so the tests pass on a machine that has neither).
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import psycopg
import pytest

from db import migrate
from db.session import libpq_url
from tests.brokers import BrokerProcess
from troublemaker.services import embedded_database_url

ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"


@pytest.fixture(scope="session")
def postgres_server_url(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A URL of a Postgres server on which tests may create databases."""
    url = os.environ.get("DATABASE_URL")
    if url:
        return libpq_url(url)
    return embedded_database_url(tmp_path_factory.mktemp("embedded-pg"), database="postgres")


def _with_database(server_url: str, name: str) -> str:
    base, _, query = server_url.partition("?")
    prefix = base.rsplit("/", 1)[0]
    return f"{prefix}/{name}" + (f"?{query}" if query else "")


@contextmanager
def new_database(server_url: str) -> Iterator[str]:
    """A new, empty database on the server, dropped afterwards."""
    name = f"tm_test_{uuid.uuid4().hex[:10]}"
    with psycopg.connect(server_url, autocommit=True) as conn:
        conn.execute(f'create database "{name}"')
    try:
        yield _with_database(server_url, name)
    finally:
        with psycopg.connect(server_url, autocommit=True) as conn:
            conn.execute(f'drop database if exists "{name}" with (force)')


@pytest.fixture
def empty_database_url(postgres_server_url: str) -> Iterator[str]:
    with new_database(postgres_server_url) as url:
        yield url


@pytest.fixture
def database_url(empty_database_url: str) -> str:
    """A new database with the current schema."""
    migrate.upgrade(empty_database_url)
    return empty_database_url


@pytest.fixture(scope="session")
def mqtt_url() -> Iterator[str]:
    """MQTT_URL, or a Mosquitto of this test session configured as `up`'s (tests/brokers.py)."""
    url = os.environ.get("MQTT_URL")
    if url:
        yield url
        return
    broker = BrokerProcess().start()
    yield broker.url
    broker.stop()


@pytest.fixture
def field_id() -> str:
    """A field id of its own per test, so tests sharing a broker never hear each other."""
    return f"f{uuid.uuid4().hex[:8]}"


@pytest.fixture(scope="session")
def artifacts() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
