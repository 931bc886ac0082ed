"""The worker's record of a finished run (backend/worker/executor.py ``_finish``): one outbox
record, kept while the database is away and through the worker's death."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import psycopg
import pytest

from backend.outbox import KINDS
from backend.runs import service as runs
from backend.worker import executor
from db.outbox import Outbox
from db.session import session_scope
from engine.cloudloop import Outcome
from solver.result import RunResult
from tests.helpers import running_run
from tests.pgproxy import PgProxy

pytestmark = pytest.mark.database


class _Loop:
    """The one method of ``solver.closedloop.RunLoop`` that ``_finish`` calls."""

    def result(self) -> RunResult:
        return RunResult(
            min_pet_s=1.5,
            signed_pet_s=1.5,
            first="vut",
            min_predicted_pet_s=1.4,
            valid=True,
            invalid_reason=None,
            standoff=None,
            standoff_resolved_at_s=None,
            trigger_t_s=None,
            samples={},
        )


@pytest.fixture
def proxy(database_url: str) -> Iterator[PgProxy]:
    p = PgProxy(database_url)
    yield p
    p.close()


def _outbox(url: str, directory: Path) -> Outbox:
    return Outbox(database_url=url, directory=directory, name="worker", kinds=KINDS)


def test_a_result_that_waited_through_an_outage_and_a_killed_worker_is_written_once(
    proxy: PgProxy, database_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_id = running_run(database_url)
    monkeypatch.setattr(executor, "COMMIT_WAIT_S", 0.3)
    proxy.take_down()
    dying = _outbox(proxy.url, tmp_path)
    dying.start()
    executor._finish(
        dying,
        run_id,
        Outcome("completed", "both crossed"),
        _Loop(),  # type: ignore[arg-type]
        alarms=[(12.5, "standoff at the conflict area: t1 yields")],
    )
    assert dying.state().pending == 1
    dying.close()  # the worker dies with the result still waiting
    proxy.bring_back()
    with session_scope(database_url) as session:
        assert runs.get_run(session, run_id).state == "running"

    with _outbox(database_url, tmp_path) as next_worker:
        assert next_worker.flush(10)
    with session_scope(database_url) as session:
        run = runs.get_run(session, run_id)
        assert (run.state, run.result) == (
            "completed",
            {
                **_Loop().result().to_json(),
                "end_reason": "both crossed",
                "alarms": [{"at": 12.5, "alarm": "standoff at the conflict area: t1 yields"}],
            },
        )
        assert [m.name for m in runs.metrics_of(session, run_id)] == [
            "min_pet_s",
            "signed_pet_s",
            "min_predicted_pet_s",
        ]
    with psycopg.connect(database_url) as conn:
        events = conn.execute(
            "select to_state, actor from run_events where run_id = %s order by id", (run_id,)
        ).fetchall()
    assert events[-1] == ("completed", "worker") and len(events) == 4


def test_a_run_the_backend_aborted_meanwhile_keeps_its_reason_and_gets_the_result(
    database_url: str, tmp_path: Path
) -> None:
    run_id = running_run(database_url)
    with session_scope(database_url) as session:
        runs.transition(session, run_id, "aborted", actor="o1", reason="emergency stop by o1")
    with _outbox(database_url, tmp_path) as outbox:
        executor._finish(outbox, run_id, Outcome("aborted", "estop"), _Loop())  # type: ignore[arg-type]
        assert outbox.state().pending == 0 and outbox.state().rejected == 0
    with session_scope(database_url) as session:
        run = runs.get_run(session, run_id)
        assert (run.state, run.abort_reason) == ("aborted", "emergency stop by o1")
        assert run.result is not None and run.result["end_reason"] == "estop"
