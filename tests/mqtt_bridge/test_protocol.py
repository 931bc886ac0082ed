import json
from pathlib import Path

import pytest

from mqtt_bridge.protocol import (
    MAX_PAYLOAD_BYTES,
    ProtocolError,
    StateMsg,
    decode,
    decode_for_topic,
    encode,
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
