"""Hostile payloads: whatever arrives, the codec returns a valid message or a ProtocolError.

Property-based (hypothesis): arbitrary bytes, arbitrary JSON, and mutations of the shared valid
vectors (the cases most likely to slip through), >= 10,000 cases in all.
"""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mqtt_bridge.protocol import ProtocolError, decode_for_topic, encode

VECTORS = json.loads((Path(__file__).parents[1] / "vectors" / "protocol_v1.json").read_text())
VALID = VECTORS["valid"]
TOPICS = sorted({c["topic"] for c in VALID} | {"tm/v1/field1/t1/cmd", "tm/v1/x/y/z/w", "a/b"})

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=10), inner, max_size=5)
    ),
    max_leaves=20,
)
FUZZ = settings(max_examples=3500, deadline=None, suppress_health_check=list(HealthCheck))


def _check(topic: str, payload: bytes) -> None:
    try:
        _, message = decode_for_topic(topic, payload)
    except ProtocolError:
        return
    # Whatever was accepted is a complete, valid message that survives a round trip.
    _, again = decode_for_topic(topic, encode(message))
    assert again == message


@FUZZ
@given(topic=st.sampled_from(TOPICS), payload=st.binary(max_size=300))
def test_arbitrary_bytes(topic: str, payload: bytes) -> None:
    _check(topic, payload)


@FUZZ
@given(topic=st.sampled_from(TOPICS), value=json_values)
def test_arbitrary_json(topic: str, value: object) -> None:
    _check(topic, json.dumps(value).encode())


@FUZZ
@given(case=st.sampled_from(VALID), key=st.text(max_size=12), value=json_values, drop=st.booleans())
def test_mutated_valid_messages(case: dict, key: str, value: object, drop: bool) -> None:
    payload = dict(case["payload"])
    target = key if not payload or key in payload or not drop else sorted(payload)[0]
    if drop and target in payload:
        del payload[target]
    else:
        payload[key or "v"] = value
    _check(case["topic"], json.dumps(payload).encode())
