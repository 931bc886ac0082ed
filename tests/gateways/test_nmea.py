"""gateways/nmea.py: NMEA 0183 of a known trajectory comes out in the map frame within the
issue's bounds; bad checksums and broken sentences are skipped with line and reason."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from gateways.fix import GnssFix, Rejected
from gateways.nmea import read_nmea
from gateways.states import StateEstimator
from tests.gateways.trajectories import (
    SITE,
    _nmea,
    assert_within_bounds,
    left_turn,
    nmea_lines,
    states_of,
)


def test_a_known_trajectory_comes_out_within_the_bounds() -> None:
    truth = left_turn()
    fixes = list(read_nmea(nmea_lines(truth), name="turn.nmea"))
    assert all(isinstance(f, GnssFix) for f in fixes) and len(fixes) == len(truth.t)
    states = states_of(fixes)
    assert_within_bounds(truth, states)  # across midnight UTC
    assert all(s.fix == "rtk_fixed" and s.accel_estimated for s in states)
    steady = [s for s in states if 1.0 < s.t - truth.t[0] < 7.5]
    assert np.abs(np.array([s.accel_mps2 for s in steady]) - 1.5).max() < 0.05
    # The ellipsoidal height is MSL + geoid separation.
    assert isinstance(fixes[0], GnssFix) and fixes[0].alt_m == pytest.approx(truth.alt[0], abs=1e-3)


@pytest.mark.parametrize(
    ("quality", "fix"),
    [(4, "rtk_fixed"), (5, "rtk_float"), (2, "dgps"), (1, "gps"), (6, "dead_reckoning")],
)
def test_gga_quality_is_the_fix(quality: int, fix: str) -> None:
    fixes = list(read_nmea(nmea_lines(left_turn(duration_s=0.05), quality=quality)))
    assert {f.quality for f in fixes if isinstance(f, GnssFix)} == {fix}


def test_no_fix_is_no_state() -> None:
    fixes = list(read_nmea(nmea_lines(left_turn(duration_s=0.05), quality=0)))
    estimator = StateEstimator(SITE)
    assert [estimator.push(f) for f in fixes if isinstance(f, GnssFix)] == ["no fix"] * 5


def test_bad_sentences_are_skipped_with_their_line_and_reason() -> None:
    lines = nmea_lines(left_turn(duration_s=0.1))
    good = lines[3]
    lines[3] = good[:-2] + ("00" if good[-2:] != "00" else "11")  # wrong checksum
    lines[7] = lines[7].split("*")[0]  # no checksum at all
    lines[10] = "$GNGGA,123"  # truncated
    lines.insert(12, "garbage \x00\xff")
    lines.insert(13, _nmea("GNGSV,3,1,12,01,40,083,46"))  # ignored, not rejected
    out = list(read_nmea(lines, name="bad.nmea"))
    rejected = [r for r in out if isinstance(r, Rejected)]
    assert [r.where for r in rejected] == ["bad.nmea:4", "bad.nmea:8", "bad.nmea:11", "bad.nmea:13"]
    assert "checksum does not match" in rejected[0].reason
    assert "checksum missing" in rejected[1].reason
    assert "not an NMEA sentence" in rejected[3].reason
    # Each broken epoch still gives a (partial) solution from its other sentence.
    assert sum(isinstance(f, GnssFix) for f in out) == 10


def test_before_any_rmc_the_date_must_be_given() -> None:
    lines = [line for line in nmea_lines(left_turn(duration_s=0.03)) if "RMC" not in line]
    out = list(read_nmea(lines))
    assert all(isinstance(r, Rejected) and "no date yet" in r.reason for r in out)
    dated = list(read_nmea(lines, date=dt.date(2026, 12, 18)))
    assert all(isinstance(f, GnssFix) and f.speed_mps is not None for f in dated)  # from VTG
