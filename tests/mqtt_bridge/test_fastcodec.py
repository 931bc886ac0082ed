import json
import random
from pathlib import Path

import pytest

from mqtt_bridge.fastcodec import decode_state_wire, parse_topic
from mqtt_bridge.protocol import ProtocolError, decode_for_topic
from tests.mqtt_bridge.helpers import decode_for_topic_fast

VECTORS = json.loads((Path(__file__).parents[1] / "vectors" / "protocol_v1.json").read_text())
TOPIC = "tm/v1/field1/vut/state"
STATE = {
    "v": 1,
    "type": "state",
    "participant": "vut",
    "seq": 42,
    "t": 1797000000.05,
    "x_m": 1.75,
    "y_m": -65.97,
    "yaw_rad": 1.5708,
    "speed_mps": 7.9,
    "accel_mps2": -0.2,
    "fix": "rtk_fixed",
}


def _payload(case: dict) -> bytes:
    return case["raw"].encode() if "raw" in case else json.dumps(case["payload"]).encode()


def _outcome(decoder, topic: str, payload: bytes) -> tuple[str, object]:
    try:
        _, message = decoder(topic, payload)
    except ProtocolError as exc:
        return "rejected", str(exc)
    return "accepted", message


@pytest.mark.parametrize("case", VECTORS["valid"], ids=lambda c: c["payload"]["type"])
def test_valid_vectors_decode_as_the_codec_does(case: dict) -> None:
    payload = _payload(case)
    assert _outcome(decode_for_topic_fast, case["topic"], payload) == _outcome(
        decode_for_topic, case["topic"], payload
    )


@pytest.mark.parametrize("case", VECTORS["invalid"], ids=lambda c: c["error"])
def test_invalid_vectors_are_rejected_with_the_codecs_reason(case: dict) -> None:
    with pytest.raises(ProtocolError) as info:
        decode_for_topic_fast(case["topic"], _payload(case))
    assert case["error"] in str(info.value)
    expected = _outcome(decode_for_topic, case["topic"], _payload(case))
    assert expected == ("rejected", info.value.args[0])


def test_the_fast_path_takes_a_plain_state() -> None:
    state = decode_state_wire(parse_topic(TOPIC), json.dumps(STATE).encode())
    assert state is not None and state.seq == 42 and state.fix == "rtk_fixed"


EDGE_CASES = [
    {"seq": 5.0},  # lax types: both refuse them (issue 13, item 7)
    {"seq": True},
    {"v": True},
    {"v": 1.0},
    {"x_m": True},
    {"x_m": "1.5"},
    {"x_m": "10"},
    {"x_m": 10},  # an integer for a float is valid for both
    {"accel_mps2": None},
    {"x_m": 10**400},
    {"t": 0},
    {"t": 1e308 * 10},
    {"participant": "vut\n"},
    {"participant": "VUT"},
    {"fix": "RTK"},
    {"yaw_rad": 12.566370614359172},
    {"yaw_rad": 12.566370614359174},
    {"speed_mps": -5},
    {"seq": 2**63},
    {"seq": 2**63 - 1},
]


@pytest.mark.parametrize("change", EDGE_CASES, ids=repr)
def test_edge_cases_match_the_codec(change: dict) -> None:
    payload = json.dumps({**STATE, **change}).encode()
    assert _outcome(decode_for_topic_fast, TOPIC, payload) == _outcome(
        decode_for_topic, TOPIC, payload
    )


def test_a_state_without_fix_is_valid_through_the_codec() -> None:
    payload = json.dumps({k: v for k, v in STATE.items() if k != "fix"}).encode()
    assert decode_state_wire(parse_topic(TOPIC), payload) is None
    _, message = decode_for_topic_fast(TOPIC, payload)
    assert message.fix == "rtk_fixed"  # type: ignore[union-attr]


def test_repeated_keys_are_refused_by_both() -> None:
    """msgspec alone takes the last value; the fast path must not accept what the codec
    refuses, even when the repeat is spelled with an escape or replaces the optional fix."""
    text = json.dumps(STATE)
    no_fix = json.dumps({k: v for k, v in STATE.items() if k != "fix"})
    for raw in (
        text[:-1] + ', "x_m": 2.0}',
        text[:-1] + ', "x\\u005fm": 2.0}',
        no_fix[:-1] + ', "seq": 43}',
    ):
        assert decode_state_wire(parse_topic(TOPIC), raw.encode()) is None
        with pytest.raises(ProtocolError, match="repeats the key"):
            decode_for_topic_fast(TOPIC, raw.encode())


def test_duplicate_keys_match_the_codec() -> None:
    for raw in (
        b'{"v":1,"type":"state","participant":"vut","seq":1,"t":1,"x_m":1,"x_m":2e9,'
        b'"y_m":0,"yaw_rad":0,"speed_mps":0,"accel_mps2":0}',
        b'{"v":1,"type":"state","participant":"vut","seq":1,"t":1,"x_m":2e9,"x_m":1,'
        b'"y_m":0,"yaw_rad":0,"speed_mps":0,"accel_mps2":0}',
    ):
        assert _outcome(decode_for_topic_fast, TOPIC, raw) == _outcome(decode_for_topic, TOPIC, raw)


def test_random_mutations_match_the_codec() -> None:
    """Differential fuzzing: drop, add or replace fields; flip bytes; both decoders agree."""
    rng = random.Random(7)
    values = [None, True, 0, -1, 1.5, 1e7, -1e7, 2**64, "", "x", [], {}, "rtk_float", 4.0]
    base = json.dumps(STATE).encode()
    for _ in range(3000):
        state = dict(STATE)
        for _ in range(rng.randint(1, 3)):
            key = rng.choice([*STATE, "extra"])
            if rng.random() < 0.2:
                state.pop(key, None)
            else:
                state[key] = rng.choice(values)
        payload = json.dumps(state).encode()
        if rng.random() < 0.2:
            raw = bytearray(base)
            raw[rng.randrange(len(raw))] = rng.randrange(256)
            payload = bytes(raw)
        assert _outcome(decode_for_topic_fast, TOPIC, payload) == _outcome(
            decode_for_topic, TOPIC, payload
        ), payload
