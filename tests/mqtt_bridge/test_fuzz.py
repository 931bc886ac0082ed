"""Hostile payloads: whatever arrives, the codec returns a valid message or a ProtocolError.

Property-based (hypothesis): arbitrary bytes, arbitrary JSON, mutations of the shared valid
vectors (the cases most likely to slip through), deep nesting, and hostile text (surrogate
escapes, invalid UTF-8, huge numbers, repeated keys), >= 10,000 cases in all.  Both decoders
(the codec and the fast path) run on every case: any exception other than ProtocolError fails.
"""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mqtt_bridge.protocol import ProtocolError, decode_for_topic, encode
from tests.mqtt_bridge.helpers import decode_for_topic_fast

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
FEWER = settings(max_examples=600, deadline=None, suppress_health_check=list(HealthCheck))


def _check(topic: str, payload: bytes) -> None:
    try:
        _, fast = decode_for_topic_fast(topic, payload)
    except ProtocolError:
        fast = None
    try:
        _, message = decode_for_topic(topic, payload)
    except ProtocolError:
        assert fast is None, "the fast path accepted what the codec refuses"
        return
    assert fast == message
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


@FEWER
@given(
    case=st.sampled_from(VALID),
    depth=st.integers(min_value=1, max_value=30000),
    opener=st.sampled_from(["[", "{", '{"a":', "[{", '[{"a":']),
    balanced=st.booleans(),
)
def test_deep_nesting(case: dict, depth: int, opener: str, balanced: bool) -> None:
    """Nesting of any depth, alone or as a field's value, never reaches the JSON parser's
    recursion (issue 13, item 1)."""
    closer = {"[": "]", "{": "}", '{"a":': "}", "[{": "}]", '[{"a":': "}]"}[opener]
    nested = (
        opener * depth
        + ("1" if opener.endswith(":") else "")
        + (closer * depth if balanced else "")
    )
    payload = dict(case["payload"])
    for text in (nested, json.dumps(payload)[:-1] + ', "x": ' + nested + "}"):
        raw = text.encode()[: 64 * 1024]
        _check(case["topic"], raw)


HOSTILE_FRAGMENTS = [
    "\\ud800",
    "\\udfff",
    "\\ud83d\\ude97",
    "\\u0000",
    '"',
    "\\",
    "1e400",
    "-1e400",
    "9" * 400,
    "1" * 5000,
    "NaN",
    "Infinity",
    "true",
    "null",
    "[]",
    "{}",
    ",",
    ":",
]


@FEWER
@given(
    case=st.sampled_from(VALID),
    position=st.integers(min_value=0, max_value=400),
    fragment=st.sampled_from(HOSTILE_FRAGMENTS),
    garbage=st.binary(max_size=4),
)
def test_hostile_text_spliced_into_valid_messages(
    case: dict, position: int, fragment: str, garbage: bytes
) -> None:
    text = json.dumps(case["payload"]).encode()
    at = position % (len(text) + 1)
    _check(case["topic"], text[:at] + fragment.encode() + garbage + text[at:])


@settings(max_examples=100, deadline=None)
@given(case=st.sampled_from(VALID), key=st.sampled_from(["v", "type", "seq", "t", "participant"]))
def test_repeated_keys(case: dict, key: str) -> None:
    payload = case["payload"]
    if key not in payload:
        return
    text = json.dumps(payload)
    repeated = f'{text[:-1]}, "{key}": {json.dumps(payload[key])}}}'
    try:
        decode_for_topic(case["topic"], repeated.encode())
    except ProtocolError as exc:
        assert "repeats the key" in str(exc)
    else:
        raise AssertionError("a repeated key was accepted")
    _check(case["topic"], repeated.encode())
