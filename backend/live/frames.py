"""The frames of the live stream (WebSocket ``/api/live``), as the one definition of their shape:
the hub builds them, the API's schema publishes them (``live_frames_schema``, added to the
OpenAPI components by ``backend.openapi``), and the frontend's types are generated from it.

Why ``TypedDict``s and not pydantic models or msgspec Structs: the hub sends 20,000 states/s,
and a frame that is a plain dict costs what it cost before (built as a literal, encoded by
msgspec), while mypy checks every key and type of each literal against its ``TypedDict`` and
pydantic generates the JSON Schema from the very same class.  A pydantic model per frame would
add a validation (or a ``model_construct``) and a dump per state; a msgspec Struct would have
its own schema generator, which cannot refer to the pydantic models the ``run`` and ``field``
frames carry.  The field frame is a model (``FieldStatus`` with its ``type``), being the
field's status as the API returns it; it is sent twice a second, so its cost does not matter.
Tests validate what the hub and the WebSocket send against ``LiveMessage``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, TypeAdapter, with_config
from typing_extensions import TypedDict

from backend.field.schemas import FieldStatus
from backend.runs.schemas import RunOut
from solver.scenario import Role

# The fields' docstrings become their descriptions in the schema (and comments in the client).
_documented = with_config(ConfigDict(use_attribute_docstrings=True))


@_documented
class StateFrame(TypedDict):
    """A participant's newest state (``mqtt_bridge.protocol.StateMsg``) in the map frame."""

    type: Literal["state"]
    participant: str
    role: Role | None
    """The participant's role in the scenarios; None for one that no scenario names."""
    t: float
    """Sender clock, unix s."""
    x: float
    y: float
    yaw_rad: float
    speed_mps: float
    accel_mps2: float
    seq: int


@_documented
class PlannerFrame(TypedDict):
    """One planner cycle's output for one target (``mqtt_bridge.protocol.PlannerMsg``)."""

    type: Literal["planner"]
    run_id: int
    participant: str
    """The target this plan is for."""
    t: float
    predicted_pet_s: float | None
    """The predicted PET (s), unsigned as in ``min_predicted_pet_s``."""
    predicted_psi_s: float | None
    """The predicted signed PET ψ (s; > 0: the VUT passes first, < 0: the target does); None
    without a prediction or from a worker that predates it."""
    strategy: str | None
    """The game's current strategy ("rush", "yield"); None for the baseline."""
    plan: list[tuple[float, float]]
    """The planned path, map frame (m)."""
    cycle_ms: float | None
    """Wall time of the planner cycle that produced this (ms)."""
    alarm: str | None
    """Something the operator must see now (a standoff at the conflict area); None otherwise."""


@_documented
class RunFrame(TypedDict):
    """A run changed state (or was created): the run as ``GET /api/runs/{id}`` returns it."""

    type: Literal["run"]
    run: RunOut


@_documented
class QueueFrame(TypedDict):
    """The queue changed (a run joined, left or moved in it): refetch it."""

    type: Literal["queue"]


class FieldFrame(FieldStatus):
    """The field's status (``GET /api/field``), sent every half second."""

    type: Literal["field"]


LiveFrame = Annotated[
    StateFrame | PlannerFrame | RunFrame | QueueFrame | FieldFrame, Field(discriminator="type")
]


@_documented
class BatchFrame(TypedDict):
    """The frames that arrived together, as one WebSocket message (``?frames=batch``)."""

    type: Literal["batch"]
    frames: list[LiveFrame]


LiveMessage = Annotated[LiveFrame | BatchFrame, Field(discriminator="type")]
"""One WebSocket message of ``/api/live``: a frame, or a batch of them."""


def live_frames_schema(ref_template: str) -> dict[str, dict[str, object]]:
    """The JSON Schemas of the frames, by name, ``LiveFrame`` and ``LiveMessage`` (the unions)
    among them, and of every model they refer to (``RunOut``, ``FieldStatus``...)."""
    schemas: dict[str, dict[str, object]] = {}
    unions: list[tuple[str, TypeAdapter[Any], str]] = [
        ("LiveFrame", TypeAdapter(LiveFrame), "A frame of the live stream, told apart by `type`."),
        ("LiveMessage", TypeAdapter(LiveMessage), "One WebSocket message of /api/live."),
    ]
    for name, adapter, description in unions:
        schema = adapter.json_schema(mode="serialization", ref_template=ref_template)
        schemas |= schema.pop("$defs")
        schemas[name] = {"description": description, **schema}
    # The field frame as what it is, FieldStatus and its type: one FieldStatus in the schema.
    status = TypeAdapter(FieldStatus).json_schema(mode="serialization", ref_template=ref_template)
    schemas |= status.pop("$defs")
    schemas["FieldStatus"] = status
    schemas["FieldFrame"] = {
        "title": "FieldFrame",
        "description": FieldFrame.__doc__,
        "allOf": [
            {"$ref": ref_template.format(model="FieldStatus")},
            {"properties": {"type": {"const": "field", "type": "string"}}, "required": ["type"]},
        ],
    }
    return schemas
