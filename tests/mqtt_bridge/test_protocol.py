import json
from pathlib import Path

import pytest

from mqtt_bridge.protocol import (
    MAX_NESTING_DEPTH,
    MAX_PAYLOAD_BYTES,
    ProtocolError,
    StateMsg,
    TrajectoryMsg,
    TrajectoryPoint,
    decode,
    decode_for_topic,
    encode,
    nesting_depth_exceeds,
)

VECTORS = json.loads((Path(__file__).parents[1] / "vectors" / "protocol_v1.json").read_text())


def _payload(case: dict) -> bytes:
    return case["raw"].encode() if "raw" in case else json.dumps(case["payload"]).encode()


@pytest.mark.parametrize("case", VECTORS["valid"], ids=lambda c: c["payload"]["type"])
def test_valid_vectors_round_trip(case: dict) -> None:
    _, message = decode_for_topic(case["topic"], _payload(case))
    assert message.type == case["payload"]["type"]
    again = json.loads(encode(message))
    expected = {k: v for k, v in case["payload"].items()}
    # Encoding drops None fields and fills declared defaults; compare on what the vector gives.
    for key, value in expected.items():
        assert (
            again[key] == pytest.approx(value) if isinstance(value, float) else again[key] == value
        )
    assert decode(encode(message)) == message


@pytest.mark.parametrize("case", VECTORS["invalid"], ids=lambda c: c["error"])
def test_invalid_vectors_are_rejected_with_a_clear_reason(case: dict) -> None:
    with pytest.raises(ProtocolError, match=None) as info:
        decode_for_topic(case["topic"], _payload(case))
    assert case["error"] in str(info.value)


def test_oversized_payload_is_rejected_before_parsing() -> None:
    with pytest.raises(ProtocolError, match="exceeds"):
        decode(b"{" + b" " * MAX_PAYLOAD_BYTES + b"}")


def test_encoding_is_compact_json_with_version() -> None:
    msg = StateMsg(
        participant="vut", seq=1, t=1.0e9, x_m=0, y_m=0, yaw_rad=0, speed_mps=0, accel_mps2=0
    )
    raw = json.loads(encode(msg))
    assert raw["v"] == 1 and raw["type"] == "state"
    assert b" " not in encode(msg)


STATE = VECTORS["valid"][0]["payload"]
STATE_TOPIC = VECTORS["valid"][0]["topic"]


def _state(**changes: object) -> bytes:
    return json.dumps({**STATE, **changes}).encode()


def test_the_40_kb_bracket_bomb_is_a_protocol_error_not_a_recursion_error() -> None:
    """Issue 13, item 1: json.loads raised RecursionError, which killed paho's thread."""
    bomb = b"[" * 20000 + b"]" * 20000
    assert len(bomb) < MAX_PAYLOAD_BYTES
    for payload in (bomb, b"[" * 40000, b'{"v": 1, "x": ' + bomb + b"}", b"{" * 30000):
        with pytest.raises(ProtocolError, match="nests deeper than 3 levels"):
            decode_for_topic("tm/v1/field1/t1/state", payload)


@pytest.mark.parametrize(
    ("text", "deeper"),
    [
        ("{}", False),
        ('{"a": [{"b": 1}]}', False),  # a trajectory's shape
        ('{"a": [[1, 2]]}', False),  # plan_xy's shape
        ('{"a": [{"b": [1]}]}', True),
        ('{"a": "[[[[{{{{"}', False),  # brackets in a string do not nest
        ('{"a": "\\\\"}', False),  # an escaped backslash, then the closing quote
        ('{"a": "\\"[[[["}', False),  # an escaped quote does not close the string
        ('{"a": "\\\\", "b": [[[[]]]]}', True),
        ('{"a": "x\\', True),  # unterminated: the brackets do not balance
        ('{"a": 1', True),
    ],
)
def test_nesting_depth_is_measured_outside_strings(text: str, deeper: bool) -> None:
    assert nesting_depth_exceeds(text.encode(), MAX_NESTING_DEPTH) is deeper


def test_the_depth_check_is_linear_on_hostile_strings() -> None:
    # A regex that backtracked, or retried every quote to the end, would take minutes here.
    import time

    for payload in (b'"' + b'\\"' * 30000, b'"a' * 30000, b'"\\' * 20000):
        started = time.perf_counter()
        nesting_depth_exceeds(payload)
        assert time.perf_counter() - started < 0.1


@pytest.mark.parametrize(
    ("payload", "error"),
    [
        (_state(x_m="10"), "x_m: Input should be a valid number"),
        (_state(seq=True), "seq: Input should be a valid integer"),
        (_state(seq=5.0), "seq: Input should be a valid integer"),
        (_state(v=True), "protocol version True"),
        (_state(yaw_rad=None), "yaw_rad"),
        (b"\xff" + _state(), "not UTF-8"),
        (_state()[:-2] + b'\xc3"}', "not UTF-8"),
        (_state().decode().encode("utf-16"), "not UTF-8"),
        (b"\xef\xbb\xbf" + _state(), "not JSON"),  # a BOM
        (_state(fix="\udc00"), "lone UTF-16 surrogate"),
        (_state(x_m=10**400), "x_m: Input should be a finite number"),
        (_state(seq=10**400), "seq"),
        (_state()[:-1] + b', "seq": ' + b"9" * 4400 + b"}", "not JSON"),
        (_state()[:-1] + b', "seq": 2}', "repeats the key 'seq'"),
    ],
)
def test_hostile_and_lax_payloads_raise_only_protocol_error(payload: bytes, error: str) -> None:
    with pytest.raises(ProtocolError) as info:
        decode_for_topic(STATE_TOPIC, payload)
    assert error in str(info.value)


def test_an_integer_for_a_float_field_stays_valid() -> None:
    _, message = decode_for_topic(STATE_TOPIC, _state(x_m=10, speed_mps=3))
    assert isinstance(message, StateMsg) and message.x_m == 10.0


def test_a_valid_surrogate_pair_is_text() -> None:
    status = VECTORS["valid"][1]
    payload = json.dumps({**status["payload"], "detail": "\U0001f697 parked"}).encode()
    _, message = decode_for_topic(status["topic"], payload)
    assert message.detail == "\U0001f697 parked"  # type: ignore[union-attr]
    assert decode(encode(message)) == message


def test_a_trajectory_point_on_the_path_reads_as_before_the_lateral_offset() -> None:
    on_path = TrajectoryPoint(x_m=1.0, y_m=2.0, yaw_rad=0.0, speed_mps=3.0, accel_mps2=0.0)
    off_path = on_path.model_copy(update={"l_m": -0.25})
    message = TrajectoryMsg(
        participant="t1", seq=1, t=1.0, cmd_id="c", t0=1.0, dt_s=0.1, points=[on_path, off_path]
    )
    points = json.loads(encode(message))["points"]
    assert "l_m" not in points[0] and points[1]["l_m"] == -0.25
    decoded = decode(encode(message))
    assert isinstance(decoded, TrajectoryMsg)
    assert [p.l_m for p in decoded.points] == [0.0, -0.25]
