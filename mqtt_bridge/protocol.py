"""Messages of protocol v1 and their one codec (JSON).  Spec: docs/protocol.md.

Every message carries the protocol version ``v``, its ``type``, the sending or addressed
``participant``, a per-sender sequence number ``seq`` and the sender's clock ``t`` (unix seconds).
Decoding validates everything a field engineer could get wrong and raises ``ProtocolError`` with a
message that says what; it never returns a half-valid message.  Whatever the bytes, ``decode``
and ``decode_for_topic`` raise nothing but ``ProtocolError`` (docs/protocol.md, "Rejection"):

- size and nesting depth are bounded *before* the JSON parser runs, so no payload can make it
  recurse (``b"[" * 20000`` once raised ``RecursionError`` and killed paho's network thread);
- the text must be UTF-8, every string valid Unicode (no lone surrogates: they cannot be
  re-encoded, stored or forwarded), and no object may repeat a key (two parsers would read a
  different message);
- types are strict (pydantic strict mode on the wire only): no string for a number, no bool for
  a number or a number for a bool, no float for an integer; an integer for a float stays valid.
"""

from __future__ import annotations

import json
import math
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from mqtt_bridge.topics import PROTOCOL_VERSION, Topic, TopicError

MAX_PAYLOAD_BYTES = 64 * 1024
MAX_TRAJECTORY_POINTS = 400
MAX_NESTING_DEPTH = 3
"""The deepest valid message: trajectory (object → points list → point object), planner
(object → plan_xy list → [x, y] list)."""

Finite = Annotated[float, Field(allow_inf_nan=False)]
Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]
ParticipantId = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,31}$")]
# ``dead_reckoning``: an INS coasting on its IMU without a GNSS solution (NCOM, VBOX, NMEA's
# GGA 6): a position that drifts, never good enough to arm on.
FixQuality = Literal["rtk_fixed", "rtk_float", "dgps", "gps", "dead_reckoning", "none"]
Mode = Literal["idle", "ready", "running", "stopping", "stopped", "resetting", "estopped"]
Action = Literal["start", "stop", "estop", "reset"]


class ProtocolError(ValueError):
    """A payload that is not a valid protocol v1 message for its topic."""


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    v: Literal[1] = PROTOCOL_VERSION
    participant: ParticipantId
    seq: Annotated[int, Field(ge=0, lt=2**63)]
    t: Annotated[float, Field(allow_inf_nan=False, gt=0.0, description="sender clock, unix s")]


class StateMsg(_Message):
    """Kinematic state of a participant (VBOX or chassis), 20 Hz, at its reference point."""

    type: Literal["state"] = "state"
    x_m: Coordinate
    y_m: Coordinate
    yaw_rad: Annotated[float, Field(allow_inf_nan=False, ge=-4 * math.pi, le=4 * math.pi)]
    speed_mps: Annotated[float, Field(allow_inf_nan=False, ge=-5.0, le=100.0)]
    accel_mps2: Annotated[float, Field(allow_inf_nan=False, ge=-50.0, le=50.0)]
    fix: FixQuality = "rtk_fixed"


class StatusMsg(_Message):
    """Presence and mode of a participant; retained, and its last will says ``online=false``."""

    type: Literal["status"] = "status"
    online: bool
    mode: Mode | None = None
    ready: bool = False
    watchdog: Literal["ok", "tripped"] = "ok"
    detail: Annotated[str, Field(max_length=500)] | None = None
    # Optional device health (added within v1: a status without them is as valid as before,
    # and a device that cannot measure one leaves it out rather than sending a guess).
    battery_pct: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=100.0)] | None = None
    """State of charge of the device's traction or supply battery (%)."""
    gnss_age_s: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=86400.0)] | None = None
    """Age of the device's newest position solution at ``t`` (s): ``t`` minus the solution's
    GNSS time."""
    link_age_s: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=86400.0)] | None = None
    """Seconds since the device last received anything on the link it acts on: a chassis from
    the cloud (a command or a trajectory), a gateway from the device it reads."""


class TrajectoryPoint(BaseModel):
    """Where the target must be: (x, y, yaw) with the lateral offset already applied, so a chassis
    follows the points as they are; ``l_m`` records that offset from the target's path."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    x_m: Coordinate
    y_m: Coordinate
    yaw_rad: Annotated[float, Field(allow_inf_nan=False, ge=-4 * math.pi, le=4 * math.pi)]
    speed_mps: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=60.0)]
    accel_mps2: Annotated[float, Field(allow_inf_nan=False, ge=-15.0, le=15.0)]
    # Left of the path positive.  Omitted on the wire when 0 (on the path), so that a point on
    # the path reads exactly as it did before the field existed.
    l_m: Annotated[
        float, Field(allow_inf_nan=False, ge=-10.0, le=10.0, exclude_if=lambda l: l == 0.0)
    ] = 0.0


class TrajectoryMsg(_Message):
    """A time-stamped trajectory for an object target: point k is due at ``t0 + k * dt_s``."""

    type: Literal["trajectory"] = "trajectory"
    cmd_id: Annotated[str, Field(min_length=1, max_length=64)]
    run_id: Annotated[int, Field(ge=1)] | None = None
    t0: Annotated[float, Field(allow_inf_nan=False, gt=0.0)]
    dt_s: Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1.0)]
    points: Annotated[list[TrajectoryPoint], Field(min_length=1, max_length=MAX_TRAJECTORY_POINTS)]


class Pose(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    x_m: Coordinate
    y_m: Coordinate
    yaw_rad: Annotated[float, Field(allow_inf_nan=False, ge=-4 * math.pi, le=4 * math.pi)]


class ControlMsg(_Message):
    """start / stop / estop / reset for one participant; acknowledged on its ``ack`` topic."""

    type: Literal["control"] = "control"
    cmd_id: Annotated[str, Field(min_length=1, max_length=64)]
    action: Action
    run_id: Annotated[int, Field(ge=1)] | None = None
    pose: Pose | None = None
    place: bool = False
    cruise_speed_mps: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=40.0)] | None = None

    @field_validator("pose")
    @classmethod
    def _pose_only_for_reset(cls, pose: Pose | None, info: Any) -> Pose | None:
        if pose is not None and info.data.get("action") != "reset":
            raise ValueError("pose is only allowed with action 'reset'")
        return pose


class AckMsg(_Message):
    type: Literal["ack"] = "ack"
    cmd_id: Annotated[str, Field(min_length=1, max_length=64)]
    ok: bool
    detail: Annotated[str, Field(max_length=500)] | None = None


class PlannerMsg(_Message):
    """The planner's decision this cycle, for the live view (``participant`` = the target)."""

    type: Literal["planner"] = "planner"
    run_id: Annotated[int, Field(ge=1)]
    predicted_pet_s: Finite | None = None
    predicted_psi_s: Finite | None = None
    """The predicted signed PET ψ (s; > 0: the VUT passes first), beside the unsigned PET."""
    strategy: Annotated[str, Field(max_length=32)] | None = None
    plan_xy: Annotated[list[tuple[Coordinate, Coordinate]], Field(max_length=MAX_TRAJECTORY_POINTS)]
    cycle_ms: Annotated[float, Field(allow_inf_nan=False, ge=0.0)] | None = None
    alarm: Annotated[str, Field(max_length=200)] | None = None
    """Something the operator must see now (e.g. a standoff at the conflict area), or None."""


class RunControlMsg(_Message):
    """Backend to worker: stop or e-stop the running run (``participant`` = the sender, 'cloud')."""

    type: Literal["run_control"] = "run_control"
    run_id: Annotated[int, Field(ge=1)]
    action: Literal["stop", "estop"]
    reason: Annotated[str, Field(max_length=500)] | None = None


Message = StateMsg | StatusMsg | TrajectoryMsg | ControlMsg | AckMsg | PlannerMsg | RunControlMsg
_BY_TYPE: dict[str, type[_Message]] = {
    "state": StateMsg,
    "status": StatusMsg,
    "trajectory": TrajectoryMsg,
    "control": ControlMsg,
    "ack": AckMsg,
    "planner": PlannerMsg,
    "run_control": RunControlMsg,
}
# Which message types may appear on which channel, and whether the topic names the sender.
_CHANNEL_TYPES: dict[str, frozenset[str]] = {
    "state": frozenset({"state"}),
    "status": frozenset({"status"}),
    "cmd": frozenset({"trajectory", "control"}),
    "ack": frozenset({"ack"}),
    "planner": frozenset({"planner"}),
    "run_control": frozenset({"run_control"}),
}


def encode(message: Message) -> bytes:
    return message.model_dump_json(exclude_none=True).encode()


# A JSON string, possessively matched and always matching from an opening quote (to the closing
# one, or to the end of an unterminated string): linear time on any input, no backtracking.
_JSON_STRING = re.compile(rb'"(?:[^"\\]++|\\.)*+(?:"|\\?\Z)', re.DOTALL)
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")
_ONE_BRACKET_KIND = bytes.maketrans(b"{}", b"[]")


def nesting_depth_exceeds(payload: bytes, limit: int = MAX_NESTING_DEPTH) -> bool:
    """Whether the JSON text nests arrays/objects deeper than ``limit`` (or its brackets do not
    balance), outside strings; without parsing it, in time linear in its length.

    Each pass of ``replace("[]", "")`` removes every innermost pair, i.e. lowers the nesting by
    exactly one, so ``limit`` passes leave nothing iff the depth is at most ``limit``."""
    brackets = _JSON_STRING.sub(b"", payload).translate(_ONE_BRACKET_KIND, _NOT_BRACKETS)
    for _ in range(limit):
        if not brackets:
            return False
        brackets = brackets.replace(b"[]", b"")
    return bool(brackets)


def _object_without_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise ProtocolError(f"payload repeats the key {key!r}")
            seen.add(key)
    return obj


def _has_lone_surrogate(value: object) -> bool:
    """Whether any string (key or value) of a parsed payload holds a lone UTF-16 surrogate
    (``"\\ud800"``): valid JSON, but no valid Unicode text."""
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            return True
        return False
    if isinstance(value, dict):
        return any(_has_lone_surrogate(k) or _has_lone_surrogate(v) for k, v in value.items())
    if isinstance(value, list):
        return any(_has_lone_surrogate(v) for v in value)
    return False


def _parse(payload: bytes) -> dict[str, Any]:
    """The payload as a JSON object, after the checks that must come before any parser."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ProtocolError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    if nesting_depth_exceeds(payload):
        raise ProtocolError(
            f"payload nests deeper than {MAX_NESTING_DEPTH} levels (or its brackets do not balance)"
        )
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError(
            f"payload is not JSON: not UTF-8 ({exc.reason} at byte {exc.start})"
        ) from None
    try:
        raw = json.loads(text, object_pairs_hook=_object_without_duplicates)
    except ProtocolError:
        raise
    except ValueError as exc:  # JSONDecodeError, and integers longer than 4300 digits
        raise ProtocolError(f"payload is not JSON: {exc}") from None
    if not isinstance(raw, dict):
        raise ProtocolError("payload must be a JSON object")
    if "\\u" in text and _has_lone_surrogate(raw):
        raise ProtocolError("payload has a lone UTF-16 surrogate escape in a string")
    return raw


def decode(payload: bytes) -> Message:
    """Parse and validate one payload, whatever its topic.  Raises only ``ProtocolError``."""
    raw = _parse(payload)
    version = raw.get("v")
    # type() and not ==: True == 1 and 1.0 == 1 in Python, and neither is version 1.
    if type(version) is not int or version != PROTOCOL_VERSION:
        raise ProtocolError(f"protocol version {version!r} is not supported (expected 1)")
    kind = raw.get("type")
    model = _BY_TYPE.get(kind) if type(kind) is str else None
    if model is None:
        raise ProtocolError(f"unknown message type {kind!r}")
    try:
        # JSON mode, strict: a JSON array is a tuple (plan_xy), nothing else is coerced.
        return model.model_validate_json(payload, strict=True)  # type: ignore[return-value]
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or kind}: {err['msg']}"
            for err in exc.errors()[:5]
        )
        raise ProtocolError(f"invalid {kind} message: {problems}") from None


def decode_for_topic(topic: str, payload: bytes) -> tuple[Topic, Message]:
    """Parse a payload received on ``topic`` and check it belongs there."""
    try:
        parsed = Topic.parse(topic)
    except TopicError as exc:
        raise ProtocolError(str(exc)) from None
    message = decode(payload)
    if message.type not in _CHANNEL_TYPES[parsed.channel]:
        raise ProtocolError(f"a {message.type} message does not belong on {topic}")
    if parsed.participant is not None and message.participant != parsed.participant:
        raise ProtocolError(
            f"message for participant {message.participant!r} arrived on {parsed.participant!r}'s"
            " topic"
        )
    return parsed, message
