"""Engines and sessions; one engine per process."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager

from sqlalchemy import Engine, create_engine
from sqlalchemy.orm import Session, sessionmaker


def sqlalchemy_url(url: str) -> str:
    """A libpq URL (postgresql://...) in the form SQLAlchemy's psycopg 3 driver wants."""
    for prefix in ("postgresql+psycopg://", "postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    raise ValueError(f"DATABASE_URL {url!r} is not a postgresql:// URL")


def libpq_url(url: str) -> str:
    """The plain libpq form of a URL (for psycopg and procrastinate)."""
    return url.replace("postgresql+psycopg://", "postgresql://", 1)


_MAX_ENGINES = 4
_engines: OrderedDict[str, tuple[Engine, sessionmaker[Session]]] = OrderedDict()
_engines_lock = threading.Lock()


def _entry(url: str) -> tuple[Engine, sessionmaker[Session]]:
    """The engine and session factory of ``url``, the most recent few kept.  An engine that
    drops out is disposed there and then: left to the garbage collector, its pooled connections
    would be closed whenever it ran (a ResourceWarning in whatever code was running then)."""
    with _engines_lock:
        entry = _engines.get(url)
        if entry is not None:
            _engines.move_to_end(url)
            return entry
        engine = create_engine(sqlalchemy_url(url), pool_pre_ping=True, pool_size=5, max_overflow=5)
        entry = _engines[url] = (engine, sessionmaker(engine, expire_on_commit=False))
        while len(_engines) > _MAX_ENGINES:
            _, (old, _factory) = _engines.popitem(last=False)
            old.dispose()
        return entry


def engine_for(url: str) -> Engine:
    return _entry(url)[0]


@contextmanager
def session_scope(url: str) -> Iterator[Session]:
    """A session that commits on success and rolls back on error."""
    session = _entry(url)[1]()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()
