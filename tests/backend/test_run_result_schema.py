"""The API's mirror of a run's result (backend/runs/schemas.py ``RunResultOut``) keeps every
field of ``solver.result.RunResult``: a field renamed on one side fails here, not in a reader."""

from __future__ import annotations

import dataclasses

from backend.runs.schemas import RunResultOut
from solver.result import RunResult
from tests.solver.test_result import TROUBLEMAKER


def test_every_field_of_the_result_is_in_the_api() -> None:
    fields = {f.name for f in dataclasses.fields(RunResult)}
    assert fields <= set(RunResultOut.model_fields)
    assert set(RunResultOut.model_fields) - fields == {"end_reason", "alarms"}


def test_the_api_shows_the_stored_result_as_it_is() -> None:
    stored = {**TROUBLEMAKER.to_json(), "end_reason": "estop", "alarms": []}
    assert RunResultOut.model_validate(stored).model_dump(mode="json") == stored
