import psycopg
import pytest

from db import migrate

pytestmark = pytest.mark.database

TABLES = {"users", "scenarios", "runs", "run_events", "telemetry", "commands", "metrics"}


def _tables(url: str) -> set[str]:
    with psycopg.connect(url) as conn:
        rows = conn.execute(
            "select table_name from information_schema.tables where table_schema = 'public'"
        ).fetchall()
    return {r[0] for r in rows}


def test_upgrade_from_empty_downgrade_and_upgrade_again(empty_database_url: str) -> None:
    assert migrate.current(empty_database_url) is None
    migrate.upgrade(empty_database_url)
    assert _tables(empty_database_url) >= TABLES
    assert "procrastinate_jobs" in _tables(empty_database_url)
    assert migrate.current(empty_database_url) == "0001"

    migrate.downgrade(empty_database_url, "base")
    assert not (TABLES & _tables(empty_database_url))
    assert migrate.current(empty_database_url) is None

    migrate.upgrade(empty_database_url)
    assert _tables(empty_database_url) >= TABLES


def test_upgrade_is_idempotent(database_url: str) -> None:
    migrate.upgrade(database_url)
    assert migrate.current(database_url) == "0001"
