import psycopg
import pytest

from db import migrate

pytestmark = pytest.mark.database

TABLES = {
    "users",
    "scenarios",
    "runs",
    "run_events",
    "telemetry",
    "commands",
    "metrics",
    "audit_log",
    "link_stats",
    "campaigns",
    "campaign_draws",
    "field_safety",
    "estops",
}


def _head() -> str:
    """The newest revision in db/migrations, so that each new migration is upgraded to."""
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(migrate._config("postgresql://unused")).get_current_head()
    assert head is not None
    return head


def test_migrations_are_one_line_of_history() -> None:
    from alembic.script import ScriptDirectory

    heads = ScriptDirectory.from_config(migrate._config("postgresql://unused")).get_heads()
    assert len(heads) == 1, f"the migrations branch: heads {heads}"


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
    assert migrate.current(empty_database_url) == _head()

    migrate.downgrade(empty_database_url, "base")
    assert not (TABLES & _tables(empty_database_url))
    assert migrate.current(empty_database_url) is None

    migrate.upgrade(empty_database_url)
    assert _tables(empty_database_url) >= TABLES


def test_upgrade_is_idempotent(database_url: str) -> None:
    migrate.upgrade(database_url)
    assert migrate.current(database_url) == _head()


def test_models_and_migrations_agree(database_url: str) -> None:
    """Autogenerate against the migrated schema finds nothing to do."""
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext
    from sqlalchemy import create_engine

    from db.migrate import include_object
    from db.models import Base
    from db.session import sqlalchemy_url

    engine = create_engine(sqlalchemy_url(database_url))
    with engine.connect() as conn:
        context = MigrationContext.configure(conn, opts={"include_object": include_object})
        diff = compare_metadata(context, Base.metadata)
    engine.dispose()
    assert diff == []
