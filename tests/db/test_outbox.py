"""The durable outbox (db/outbox.py) on a real Postgres: spooled, applied once, retried with
back-off while the database is away, bounded."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import psycopg
import pytest

from backend.outbox import KINDS
from backend.runs import service as runs
from backend.runs.records import MetricValue, RunOutcome, RunTransition
from db.outbox import Outbox, OutboxFull, Record
from db.records import AuditRow, EstopRow
from db.session import session_scope
from tests.helpers import running_run
from tests.pgproxy import PgProxy

pytestmark = pytest.mark.database


def _outbox(url: str, directory: Path, **kwargs) -> Outbox:  # type: ignore[no-untyped-def]
    return Outbox(database_url=url, directory=directory, name="test", kinds=KINDS, **kwargs)


def _audit(path: str = "/api/runs") -> AuditRow:
    return AuditRow(
        at=time.time(),
        actor="o1",
        role="operator",
        method="POST",
        path=path,
        status=201,
        client="127.0.0.1",
        duration_ms=1.5,
    )


def _count(url: str, sql: str, *args: object) -> int:
    with psycopg.connect(url) as conn:
        row = conn.execute(sql, args).fetchone()
    assert row is not None
    return int(row[0])


def test_a_submitted_record_reaches_postgres_and_leaves_the_spool(
    database_url: str, tmp_path: Path
) -> None:
    with _outbox(database_url, tmp_path) as outbox:
        key = outbox.submit(_audit())
        assert outbox.flush(10)
        state = outbox.state()
    assert (state.pending, state.last_error, state.rejected) == (0, None, 0)
    assert state.describe() is None
    assert _count(database_url, "select count(*) from audit_log where record_key = %s", key) == 1
    assert outbox.spool.read_bytes() == b""


def test_a_result_computed_with_numpy_is_kept_as_numbers(database_url: str, tmp_path: Path) -> None:
    """A run's result holds numpy scalars and arrays (a calibration's command, a PET series):
    the spool keeps them as plain numbers (the worker's outcome once raised on them)."""
    import numpy as np

    run_id = running_run(database_url)
    outcome = RunOutcome(
        run_id=run_id,
        state="completed",
        reason="finished",
        result={"psi_command_s": np.float64(-1.25), "pets": np.array([1.0, 2.5]), "n": np.int64(3)},
        metrics=[MetricValue(name="min_pet_s", value=np.float64(1.2), expected=None, units="s")],
    )
    with _outbox(database_url, tmp_path) as outbox:
        outbox.submit(outcome)
        assert outbox.flush(10)
    with session_scope(database_url) as session:
        result = runs.get_run(session, run_id).result
    assert result == {"psi_command_s": -1.25, "pets": [1.0, 2.5], "n": 3}


def test_the_spool_outlives_the_process(database_url: str, tmp_path: Path) -> None:
    """Submitted, then the process goes before applying: the next one of its name applies it."""
    dying = _outbox(database_url, tmp_path)  # never started: nothing is applied
    key = dying.submit(_audit())
    dying.close()
    assert _count(database_url, "select count(*) from audit_log") == 0

    with _outbox(database_url, tmp_path) as outbox:
        assert outbox.flush(10)
    assert _count(database_url, "select count(*) from audit_log where record_key = %s", key) == 1


def _every_kind(url: str) -> list[Record]:
    run_id = running_run(url)
    other = running_run(url)
    return [
        _audit(),
        EstopRow(
            estop="e0",
            field_id="f1",
            actor="o1",
            role="operator",
            at=time.time(),
            participants=["vut", "t1"],
            acked_at={"vut": time.time()},
            sends=2,
        ),
        RunOutcome(
            run_id=run_id,
            state="completed",
            reason="finished",
            result={"min_pet_s": 1.2},
            metrics=[MetricValue(name="min_pet_s", value=1.2, expected=None, units="s")],
        ),
        RunTransition(run_id=other, to_state="aborted", actor="o1", reason="emergency stop by o1"),
    ]


def _rows(url: str) -> dict[str, int]:
    return {
        table: _count(url, f"select count(*) from {table}")
        for table in ("audit_log", "estops", "run_events", "metrics")
    }


def test_applied_then_killed_before_the_trim_adds_no_second_row(
    database_url: str, tmp_path: Path
) -> None:
    """Every kind: the spool as a process killed between the commit and the trim leaves it,
    replayed by the next process, changes nothing."""
    records = _every_kind(database_url)
    first = _outbox(database_url, tmp_path)
    for record in records:
        first.submit(record)
    spooled = first.spool.read_bytes()
    first.start()
    assert first.flush(10)
    first.close()
    once = _rows(database_url)
    assert once["audit_log"] == 1 and once["estops"] == 1 and once["metrics"] == 1

    first.spool.write_bytes(spooled)  # the trim never happened
    with _outbox(database_url, tmp_path) as again:
        assert again.state().pending == len(records)
        assert again.flush(10)
        assert again.state().rejected == 0
    assert _rows(database_url) == once
    with session_scope(database_url) as session:
        states = [runs.get_run(session, r.run_id).state for r in records[2:]]  # type: ignore[attr-defined]
    assert states == ["completed", "aborted"]


def test_an_estop_written_again_updates_its_one_row(database_url: str, tmp_path: Path) -> None:
    sent = EstopRow(
        estop="e1",
        field_id="f1",
        actor="o1",
        role="operator",
        at=1.0,
        participants=["t1"],
        acked_at={},
        sends=1,
    )
    confirmed = EstopRow(
        estop="e1",
        field_id="f1",
        actor="o1",
        role="operator",
        at=1.0,
        participants=["t1"],
        acked_at={"t1": 1.01},
        sends=1,
        confirmed_at=1.01,
    )
    outbox = _outbox(database_url, tmp_path)
    # Both wait in the spool before either is applied (as in an outage): both are kept.
    outbox.submit(sent)
    outbox.submit(confirmed)
    assert outbox.state().pending == 2
    with outbox:
        assert outbox.flush(10)
    with psycopg.connect(database_url) as conn:
        rows = conn.execute("select key, acked_at, confirmed_at from estops").fetchall()
    assert rows == [("e1", {"t1": 1.01}, 1.01)]


def test_a_torn_last_line_is_skipped_and_the_rest_replayed(
    database_url: str, tmp_path: Path
) -> None:
    dying = _outbox(database_url, tmp_path)
    dying.submit(_audit("/a"))
    dying.submit(_audit("/b"))
    dying.close()
    whole = dying.spool.read_bytes()
    dying.spool.write_bytes(whole[: len(whole) - 20])  # the second write cut short by a crash
    after = _outbox(database_url, tmp_path)  # replays, then dies before applying
    after.submit(_audit("/c"))  # appended after the torn line: must not run into it
    after.close()
    with _outbox(database_url, tmp_path) as outbox:
        assert outbox.state().pending == 2
        assert outbox.flush(10)
    with psycopg.connect(database_url) as conn:
        paths = conn.execute("select path from audit_log order by id").fetchall()
    assert paths == [("/a",), ("/c",)]


def test_a_record_that_cannot_apply_is_kept_aside_and_the_rest_go_on(
    database_url: str, tmp_path: Path
) -> None:
    with _outbox(database_url, tmp_path) as outbox:
        outbox.submit(RunTransition(run_id=2**31 - 1, to_state="aborted", actor="o1"))
        key = outbox.submit(_audit())
        assert outbox.flush(10)
        state = outbox.state()
    assert state.rejected == 1 and "rejected" in (state.describe() or "")
    rejected = outbox.spool.with_suffix(".rejected").read_text()
    assert "run 2147483647 does not exist" in rejected
    assert _count(database_url, "select count(*) from audit_log where record_key = %s", key) == 1


def test_the_spool_is_bounded_and_says_so_when_full(database_url: str, tmp_path: Path) -> None:
    outbox = _outbox(database_url, tmp_path, max_bytes=2000)  # not applying: the database "away"
    submitted = 0
    with pytest.raises(OutboxFull, match=r"is full: \d+ records .* waiting for the database"):
        for _ in range(100):
            outbox.submit(_audit())
            submitted += 1
    assert 3 <= submitted < 100
    assert outbox.spool.stat().st_size <= 2000
    outbox.start()
    assert outbox.flush(10)
    outbox.submit(_audit())  # room again once applied
    assert outbox.flush(10)
    outbox.close()
    assert _count(database_url, "select count(*) from audit_log") == submitted + 1


def test_two_processes_of_one_name_keep_two_spools(database_url: str, tmp_path: Path) -> None:
    with _outbox(database_url, tmp_path) as one, _outbox(database_url, tmp_path) as two:
        assert one.spool != two.spool
        assert two.spool.name == "test-2.spool"


@pytest.fixture
def proxy(database_url: str) -> Iterator[PgProxy]:
    p = PgProxy(database_url)
    yield p
    p.close()


def test_database_away_the_records_wait_with_back_off_then_go(
    proxy: PgProxy, database_url: str, tmp_path: Path
) -> None:
    with _outbox(proxy.url, tmp_path, max_wait_s=1.0) as outbox:
        outbox.submit(_audit("/before"))
        assert outbox.flush(10)
        proxy.take_down()
        keys = [outbox.submit(_audit(f"/during/{i}")) for i in range(3)]
        time.sleep(2.5)
        state = outbox.state()
        assert state.pending == 3 and state.last_error
        assert state.oldest_age_s is not None and state.oldest_age_s >= 2.0
        assert "3 records waiting for the database" in (state.describe() or "")
        # Back-off: waits of 0.1, 0.2, 0.4, 0.8, 1 s (± 0.1 s) make 5-7 attempts in 2.5 s,
        # where a loop without it would have made hundreds.
        assert 3 <= proxy.refused <= 9, proxy.refused
        proxy.bring_back()
        assert outbox.flush(10)
        assert outbox.state().last_error is None
    with psycopg.connect(database_url) as conn:
        paths = [r[0] for r in conn.execute("select path from audit_log order by id")]
        keyed = conn.execute(
            "select count(*) from audit_log where record_key = any(%s)", (keys,)
        ).fetchone()
    assert paths == ["/before", "/during/0", "/during/1", "/during/2"]
    assert keyed == (3,)


def test_closing_while_the_database_is_away_keeps_the_records(
    proxy: PgProxy, database_url: str, tmp_path: Path
) -> None:
    proxy.take_down()
    outbox = _outbox(proxy.url, tmp_path)
    outbox.start()
    outbox.submit(_audit())
    time.sleep(0.5)
    started = time.monotonic()
    outbox.close()
    assert time.monotonic() - started < 2.0  # the back-off's sleep is cut short
    with _outbox(database_url, tmp_path) as after:
        assert after.flush(10)
    assert _count(database_url, "select count(*) from audit_log") == 1
