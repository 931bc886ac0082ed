"""gateways/ncom.py: NCOM of a known trajectory comes out in the map frame within the issue's
bounds; damaged, truncated and stray bytes, packets before the GPS time and packets of an INS
not yet real-time are skipped with their byte offset and the reason."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from gateways.fix import GnssFix, Rejected
from gateways.ncom import NcomReader, read_ncom
from tests.gateways.ncom_packets import channel_0, ncom_log, packet
from tests.gateways.trajectories import SITE, assert_within_bounds, left_turn, states_of

# One packet laid out by hand from the published description (bytes in order, little-endian):
HAND_PACKET = bytes.fromhex(
    "E7"
    "3930"  # time: 0x3039 = 12,345 ms into the GPS minute
    "983A00"  # acceleration x: 0x003A98 = 15,000 × 1e-4 = 1.5 m/s²
    "000000"  # acceleration y
    "F0D8FF"  # acceleration z: 0xFFD8F0 = -10,000 → -1.0 m/s²
    "000000000000"  # angular rate x, y
    "78ECFF"  # angular rate z: 0xFFEC78 = -5,000 × 1e-5 = -0.05 rad/s
    "04"  # navigation status: locked, real-time
    "69"  # checksum 1: bytes 1-21 sum to 0x469
    "0000000000000000"  # latitude 0.0 rad
    "0000000000000000"  # longitude 0.0 rad
    "0000803F"  # altitude: float32 1.0 m
    "40E201"  # velocity north: 0x01E240 = 123,456 × 1e-4 = 12.3456 m/s
    "D08AFF"  # velocity east: 0xFF8AD0 = -30,000 → -3.0 m/s
    "000000"  # velocity down
    "1408E8"  # heading: 0xE80814 = -1,570,796 × 1e-6 rad = -90.0000°
    "000000000000"  # pitch, roll
    "11"  # checksum 2: bytes 1-60, checksum 1 included
    "00"  # status channel 0:
    "00366E01"  # GPS minutes 0x016E3600 = 24,000,000
    "0E"  # 14 satellites
    "06"  # position mode 6: RTK integer
    "0680"  # velocity mode, attitude mode (not valid)
    "61"  # checksum 3: bytes 1-70
)


def test_a_packet_laid_out_by_hand_reads_as_the_description_says() -> None:
    (fix,) = list(read_ncom(HAND_PACKET, name="hand.ncom"))
    assert isinstance(fix, GnssFix), fix
    # 1980-01-06 + 24,000,000 min + 12.345 s, less GPS-UTC (18 s, no channel 16 yet).
    assert fix.t == pytest.approx(315964800 + 24_000_000 * 60 + 12.345 - 18, abs=1e-6)
    assert (fix.lat_deg, fix.lon_deg, fix.alt_m) == (0.0, 0.0, 1.0)
    assert fix.speed_mps == pytest.approx(math.hypot(12.3456, 3.0), abs=1e-9)
    assert fix.heading_deg == pytest.approx(270.0, abs=1e-4)
    assert fix.accel_mps2 == pytest.approx(1.5, abs=1e-9)  # level: no gravity along x
    assert fix.yaw_rate_dps == pytest.approx(math.degrees(-0.05), abs=1e-9)
    assert (fix.quality, fix.satellites, fix.where) == ("rtk_fixed", 14, "hand.ncom@0")


def test_a_known_trajectory_comes_out_within_the_bounds() -> None:
    truth = left_turn()
    data = b"".join(ncom_log(truth))
    fixes = list(read_ncom(data, name="turn.ncom"))
    assert all(isinstance(f, GnssFix) for f in fixes) and len(fixes) == len(truth.t)
    states = states_of(fixes)
    assert len(states) == pytest.approx(len(truth.t) / 5, abs=1)  # 100 Hz in, 20 Hz out
    index = assert_within_bounds(truth, states)  # across midnight UTC
    # Measured, with the gravity of the 1% grade taken out of the specific force.
    assert all(s.fix == "rtk_fixed" and not s.accel_estimated for s in states)
    assert np.abs(truth.accel[index] - [s.accel_mps2 for s in states]).max() <= 0.01
    heading_rate = -np.degrees(np.gradient(np.unwrap(truth.yaw), truth.t))
    rates = np.array([f.yaw_rate_dps for f in fixes if isinstance(f, GnssFix)])
    assert np.abs(rates - heading_rate).max() < 0.01
    assert all(isinstance(f, GnssFix) and f.satellites == 14 for f in fixes)


@pytest.mark.parametrize(
    ("mode", "fix"),
    [
        (6, "rtk_fixed"),
        (5, "rtk_float"),
        (4, "dgps"),
        (3, "gps"),
        (7, "dgps"),
        (0, "dead_reckoning"),
        (11, "dead_reckoning"),
        (16, "rtk_fixed"),
        (28, "rtk_float"),
    ],
)
def test_the_position_mode_is_the_fix(mode: int, fix: str) -> None:
    data = b"".join(ncom_log(left_turn(duration_s=0.1), position_mode=mode))
    assert {f.quality for f in read_ncom(data) if isinstance(f, GnssFix)} == {fix}


def test_a_flipped_byte_is_a_checksum_rejection_at_its_offset() -> None:
    packets = [bytearray(p) for p in ncom_log(left_turn(duration_s=0.2))]
    packets[3][5] ^= 0x10  # acceleration x: batch A
    packets[7][45] ^= 0x01  # velocity north: batch B
    packets[11][66] ^= 0x80  # a status byte: batch S
    packets[15][22] ^= 0xFF  # checksum 1 itself
    out = list(read_ncom(b"".join(packets), name="flip.ncom"))
    rejected = [r for r in out if isinstance(r, Rejected)]
    assert [r.where for r in rejected] == [f"flip.ncom@{72 * i}" for i in (3, 7, 11, 15)]
    assert [r.reason.split(" (")[0] for r in rejected] == [
        "checksum 1",
        "checksum 2",
        "checksum 3",
        "checksum 1",
    ]
    assert "batch A is damaged" in rejected[0].reason
    assert sum(isinstance(f, GnssFix) for f in out) == 20 - 4


def test_garbage_and_truncated_packets_cost_only_themselves() -> None:
    packets = ncom_log(left_turn(duration_s=0.1))
    garbage = b"\x00\xe7\xff\xe7" * 10 + b"\x12"  # stray sync bytes among them
    cut = packets[6][:30]  # a packet cut short, the next one whole after it
    data = b"".join([*packets[:3], garbage, *packets[3:6], cut, *packets[6:], packets[9][:50]])
    out = list(read_ncom(data, name="noisy.ncom"))
    rejected = [r for r in out if isinstance(r, Rejected)]
    fixes = [f for f in out if isinstance(f, GnssFix)]
    garbage_at = 3 * 72
    cut_at = garbage_at + len(garbage) + 3 * 72
    tail_at = cut_at + 30 + 4 * 72
    assert [r.where for r in rejected] == [
        f"noisy.ncom@{garbage_at}",
        f"noisy.ncom@{cut_at}",
        f"noisy.ncom@{tail_at}",
    ]
    assert rejected[0].reason == "41 bytes skipped: no NCOM packet in them"
    assert rejected[1].reason == "truncated packet: 30 of 72 bytes"
    assert rejected[2].reason == "truncated packet: 50 of 72 bytes"
    assert len(fixes) == 10 and all(b.t > a.t for a, b in itertools.pairwise(fixes))


def test_packets_before_the_gps_time_is_known_are_rejected() -> None:
    truth = left_turn(duration_s=0.2)
    data = b"".join(ncom_log(truth, first_channel_0=5))
    out = list(read_ncom(data, name="early.ncom"))
    assert all(isinstance(r, Rejected) for r in out[:5])
    assert [r.where for r in out[:5]] == [f"early.ncom@{72 * i}" for i in range(5)]
    assert all(isinstance(r, Rejected) and "no GPS time yet" in r.reason for r in out[:5])
    fixes = out[5:]
    assert all(isinstance(f, GnssFix) for f in fixes)
    assert (
        np.abs(np.array([f.t for f in fixes if isinstance(f, GnssFix)]) - truth.t[5:]).max() < 1e-6
    )


def test_an_ins_not_yet_real_time_is_rejected_with_its_status() -> None:
    truth = left_turn(duration_s=0.2)
    navigation = [2] * 4 + [3] * 4 + [10, 21] + [4] * 10
    out = list(read_ncom(b"".join(ncom_log(truth, navigation=navigation)), name="init.ncom"))
    rejected = [r for r in out if isinstance(r, Rejected)]
    assert [r.reason for r in rejected] == (
        ["navigation status 2 (initialising): not real-time"] * 4
        + ["navigation status 3 (locking): not real-time"] * 4
        + ["navigation status 10 (status only): not real-time"]
    )
    assert rejected[-1].where == f"init.ncom@{72 * 8}"
    # The trigger packet (21) is an event between regular packets: skipped, not counted.
    fixes = [f for f in out if isinstance(f, GnssFix)]
    assert len(fixes) == 10 and fixes[0].where == f"init.ncom@{72 * 10}"
    # Time came from the channel 0 of the initialising packets.
    assert fixes[0].t == pytest.approx(truth.t[10], abs=1e-6)


def test_gps_minus_utc_and_the_minute_are_kept() -> None:
    # 70 s with channel 0 in the first packet only: the minute is counted on from the ms
    # field wrapping round (52 s in), and GPS-UTC is the default 18 s until channel 16 says 19.
    truth = left_turn(rate_hz=10.0, duration_s=70.0)
    packets = ncom_log(truth, channel_0_every=10**6, send_utc_offset=False)
    out = [f for f in read_ncom(b"".join(packets)) if isinstance(f, GnssFix)]
    assert len(out) == len(truth.t)
    assert np.abs(np.array([f.t for f in out]) - truth.t).max() < 1e-6
    later = ncom_log(truth, gps_minus_utc_s=19, channel_0_every=4)
    shifted = [f for f in read_ncom(b"".join(later)) if isinstance(f, GnssFix)]
    assert shifted[0].t == pytest.approx(truth.t[0] + 1.0, abs=1e-6)  # 18 s assumed: 1 s out
    assert np.abs(np.array([f.t for f in shifted[2:]]) - truth.t[2:]).max() < 1e-6


def test_udp_datagrams_one_packet_each() -> None:
    reader = NcomReader()
    truth = left_turn(duration_s=0.05)
    packets = ncom_log(truth)
    out = [item for p in packets for item in reader.push(p, "udp:3000")]
    assert all(isinstance(f, GnssFix) and f.where == "udp:3000" for f in out)
    assert len(states_of(out, site=SITE)) >= 1
    assert list(reader.push(packets[0][:40], "udp:3000")) == [
        Rejected("udp:3000", "40 bytes: an NCOM packet is 72")
    ]
    (bad,) = reader.push(b"\x00" + packets[1][1:], "udp:3000")
    assert isinstance(bad, Rejected) and "not the sync byte" in bad.reason


def test_a_position_off_the_earth_is_rejected() -> None:
    bad = packet(ms=1000, lat_rad=2.0, lon_rad=0.0, alt_m=0.0, channel=channel_0(24_000_000))
    (out,) = read_ncom(bad, name="x.ncom")
    assert isinstance(out, Rejected) and "not on Earth" in out.reason


def test_random_damage_never_raises() -> None:
    rng = np.random.default_rng(15)
    log = bytearray(b"".join(ncom_log(left_turn(duration_s=1.0))))
    for at in rng.integers(0, len(log), 60):
        log[at] = int(rng.integers(0, 256))
    noise = rng.integers(0, 256, 3000, dtype=np.uint8).tobytes()
    out = list(read_ncom(noise + bytes(log) + noise[:100], name="fuzz.ncom"))
    assert all(isinstance(item, GnssFix | Rejected) for item in out)
    assert 30 <= sum(isinstance(f, GnssFix) for f in out) < 100
    assert all(r.where.startswith("fuzz.ncom@") for r in out if isinstance(r, Rejected))
