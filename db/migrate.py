"""Run the Alembic migrations programmatically, and the job queue's own schema."""

from __future__ import annotations

from importlib import resources

import psycopg
from alembic import command
from alembic.config import Config

from db.session import libpq_url


def include_object(obj, name, type_, reflected, compare_to) -> bool:  # type: ignore[no-untyped-def]
    """Autogenerate filter: tables only in the database (procrastinate's) are not ours."""
    return not (type_ == "table" and reflected and compare_to is None)


def _config(url: str) -> Config:
    ini = resources.files("db") / "alembic.ini"
    config = Config(str(ini))
    config.attributes["database_url"] = url
    return config


def upgrade(url: str, revision: str = "head") -> None:
    """Bring the schema to ``revision``, then make sure the job queue's schema exists."""
    command.upgrade(_config(url), revision)
    ensure_queue_schema(url)


def downgrade(url: str, revision: str) -> None:
    command.downgrade(_config(url), revision)


def current(url: str) -> str | None:
    with psycopg.connect(libpq_url(url)) as conn:
        exists = conn.execute("select to_regclass('alembic_version')").fetchone()
        if not exists or exists[0] is None:
            return None
        row = conn.execute("select version_num from alembic_version").fetchone()
        return row[0] if row else None


def ensure_queue_schema(url: str) -> None:
    """Apply procrastinate's schema once (it ships its own SQL; not an Alembic concern)."""
    from procrastinate import schema

    with psycopg.connect(libpq_url(url), autocommit=True) as conn:
        row = conn.execute("select to_regclass('procrastinate_jobs')").fetchone()
        if row and row[0] is not None:
            return
        conn.execute(schema.SchemaManager.get_schema())  # type: ignore[arg-type]
