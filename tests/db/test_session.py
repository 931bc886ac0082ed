"""Engines per database URL: the few most recent are kept, and one that drops out is disposed."""

from __future__ import annotations

import pytest
from sqlalchemy import text

from db.session import engine_for, session_scope

pytestmark = [pytest.mark.database]


def test_an_evicted_engine_closes_its_connections_at_once(database_url: str) -> None:
    with session_scope(database_url) as session:
        assert session.execute(text("select 1")).scalar() == 1
    first = engine_for(database_url)
    assert first.pool.checkedin() == 1  # pooled, open
    for i in range(4):  # engines for other URLs push it out (none of them connects)
        engine_for(f"postgresql://nobody@127.0.0.1:9/other{i}")
    assert first.pool.checkedin() == 0  # disposed now, not when the garbage collector runs
    assert engine_for(database_url) is not first
