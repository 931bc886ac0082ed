"""A fast, validated decode path for ``state`` messages, with the one codec's rules and errors.

At 20 Hz from a thousand participants the pydantic codec (``protocol.decode_for_topic``, about
20 µs per state on this project's 2-core reference machine) costs more than half a core.  This
module decodes a state payload with msgspec against a schema that mirrors ``StateMsg`` field by
field (about 1.5 µs), and caches parsed topics.

The contract: the fast path only ever *accepts* what the codec accepts, with the same values.
Anything it does not accept at once — malformed JSON, a value out of range, NaN, a lax-typed
value such as ``"seq": 5.0``, a payload without ``fix`` — goes to ``protocol.decode_for_topic``,
so a rejection carries the codec's own error text and a payload the codec would accept is still
accepted.  Both are strict (msgspec by default, the codec by pydantic's strict mode), and both
refuse a repeated key: msgspec would take the last value, so the fast path counts the payload's
colons (see ``decode_state_wire``).  Deep nesting cannot reach msgspec's recursion: a state is
one flat object and msgspec stops at the first value of the wrong type.  The shared test
vectors (tests/vectors/protocol_v1.json) run against both.
"""

from __future__ import annotations

import math
import sys
from typing import Annotated, Literal

import msgspec
from msgspec import Meta

from mqtt_bridge.protocol import (
    MAX_PAYLOAD_BYTES,
    FixQuality,
    Message,
    ProtocolError,
    StateMsg,
    decode_for_topic,
)
from mqtt_bridge.topics import Topic, TopicError

# Python's "$" also matches before a trailing newline; the codec's (Rust) regex does not.
_PARTICIPANT = r"^[a-z0-9][a-z0-9_-]{0,31}\Z"
_TOPIC_CACHE_MAX = 100_000


class StateWire(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """``StateMsg`` as msgspec sees it: same fields, same bounds (docs/protocol.md, state)."""

    v: Literal[1]
    type: Literal["state"]
    participant: Annotated[str, Meta(pattern=_PARTICIPANT)]
    seq: Annotated[int, Meta(ge=0, le=2**63 - 1)]
    # The upper bound only excludes infinity, which the codec refuses.
    t: Annotated[float, Meta(gt=0.0, le=sys.float_info.max)]
    x_m: Annotated[float, Meta(ge=-1e6, le=1e6)]
    y_m: Annotated[float, Meta(ge=-1e6, le=1e6)]
    yaw_rad: Annotated[float, Meta(ge=-4 * math.pi, le=4 * math.pi)]
    speed_mps: Annotated[float, Meta(ge=-5.0, le=100.0)]
    accel_mps2: Annotated[float, Meta(ge=-50.0, le=50.0)]
    # Required here (the codec defaults it): see decode_state_wire for why.
    fix: FixQuality


_STATE_FIELDS = len(StateWire.__struct_fields__)


_STATE_DECODER = msgspec.json.Decoder(StateWire)
_topics: dict[str, Topic] = {}


def parse_topic(topic: str) -> Topic:
    """``Topic.parse`` with a cache (a field has a few topics per participant)."""
    parsed = _topics.get(topic)
    if parsed is None:
        try:
            parsed = Topic.parse(topic)
        except TopicError as exc:
            raise ProtocolError(str(exc)) from None
        if len(_topics) >= _TOPIC_CACHE_MAX:
            _topics.clear()
        _topics[topic] = parsed
    return parsed


def decode_state_wire(topic: Topic, payload: bytes) -> StateWire | None:
    """The state on a ``.../state`` topic if the fast path accepts it, else None.

    None means "ask the codec": the payload may still be valid (lax types) or is invalid and
    the codec says why.  Never returns a state that the codec would reject.
    """
    # A payload msgspec accepts holds no ':' inside a string (every string is a known key, a
    # participant id, "state" or a fix literal), so its colons are its key/value pairs.  It also
    # names every field (all are required), so more pairs than fields means a repeated key,
    # which the codec refuses and msgspec would resolve by taking the last one.
    if len(payload) > MAX_PAYLOAD_BYTES or payload.count(b":") != _STATE_FIELDS:
        return None
    try:
        state = _STATE_DECODER.decode(payload)
    except (msgspec.DecodeError, msgspec.ValidationError, UnicodeDecodeError):
        return None
    if state.participant != topic.participant:
        return None
    return state


def to_state_msg(state: StateWire) -> StateMsg:
    """The codec's message for an already validated wire state (no second validation)."""
    return StateMsg.model_construct(
        v=state.v,
        type=state.type,
        participant=state.participant,
        seq=state.seq,
        t=state.t,
        x_m=state.x_m,
        y_m=state.y_m,
        yaw_rad=state.yaw_rad,
        speed_mps=state.speed_mps,
        accel_mps2=state.accel_mps2,
        fix=state.fix,
    )


def decode_fast(topic: str, payload: bytes) -> tuple[Topic, Message | StateWire]:
    """``protocol.decode_for_topic``, except that a state the fast path accepts comes back as
    a ``StateWire`` (no pydantic model is built: the high-rate receivers only read its fields).
    Raises the codec's ``ProtocolError`` for exactly the payloads the codec rejects."""
    parsed = parse_topic(topic)
    if parsed.channel == "state":
        state = decode_state_wire(parsed, payload)
        if state is not None:
            return parsed, state
    return decode_for_topic(topic, payload)
