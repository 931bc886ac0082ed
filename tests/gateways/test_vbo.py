"""gateways/vbo.py and gateways/states.py: a VBO log of a known trajectory comes out in the
map frame within the issue's bounds; a broken line is skipped with its line and reason."""

from __future__ import annotations

import dataclasses
import datetime as dt

import numpy as np
import pytest

from gateways.fix import DeviceFormatError, GnssFix, Rejected
from gateways.states import StateEstimator
from gateways.vbo import read_vbo
from tests.gateways.trajectories import SITE, assert_within_bounds, left_turn, states_of, vbo_text

# Racelogic's published example (VBOX II user guide): velocity in knots in that header.
MANUAL_EXAMPLE = """File created on 15/04/2004 @ 08:21
[header]
satellites
time
latitude
longitude
velocity knots
heading
height
Vertical velocity m/s
[channel units]
[comments]
(c)2003 Racelogic
VBoxII Version4.2d
Serial Number: 004866
Log Rate (Hz) : 20.00
Software Version :-8.1.4 (build45)
[column names]
sats time lat long velocity heading height vert-vel
[data]
004 072148.26 +3119.408424 +00062.635139 015.13 356.06 +00155.27 -00000.22
004 072148.27 +3119.408592 +00062.635104 015.17 356.02 +00147.93 -00000.37
"""


def test_the_published_example_reads_as_the_manual_says() -> None:
    fixes = list(read_vbo(MANUAL_EXAMPLE.splitlines(), name="example.vbo"))
    first = fixes[0]
    assert isinstance(first, GnssFix)
    assert first.lat_deg == pytest.approx(3119.408424 / 60)  # 51.99014° N
    assert first.lon_deg == pytest.approx(-62.635139 / 60)  # positive west: 1.04392° W
    assert first.speed_mps == pytest.approx(15.13 * 1852 / 3600)  # knots, as the header says
    assert first.heading_deg == pytest.approx(356.06)
    assert first.alt_m == pytest.approx(155.27)
    assert first.satellites == 4
    # 07:21:48.26 UTC on 15 April 2004, from the "File created" line.
    assert first.t == pytest.approx(1082013708.26)
    assert isinstance(fixes[1], GnssFix) and fixes[1].t - first.t == pytest.approx(0.01)
    assert first.where == "example.vbo:21"


def test_a_known_trajectory_comes_out_within_the_bounds() -> None:
    truth = left_turn()
    fixes = list(read_vbo(vbo_text(truth).splitlines(), name="turn.vbo"))
    assert all(isinstance(f, GnssFix) for f in fixes) and len(fixes) == len(truth.t)
    states = states_of(fixes)
    assert len(states) == pytest.approx(len(truth.t) / 5, abs=1)  # 100 Hz in, 20 Hz out
    index = assert_within_bounds(truth, states)  # across midnight UTC
    assert np.abs(truth.accel[index] - [s.accel_mps2 for s in states]).max() <= 0.01
    assert all(s.fix == "rtk_fixed" and not s.accel_estimated for s in states)


def test_without_measured_acceleration_it_is_estimated_and_marked() -> None:
    truth = left_turn()
    text = vbo_text(truth).replace(" Longacc", " unused")
    states = states_of(list(read_vbo(text.splitlines())))
    assert all(s.accel_estimated for s in states)
    steady = [s for s in states if 1.0 < s.t - truth.t[0] < 7.5]
    assert np.abs(np.array([s.accel_mps2 for s in steady]) - 1.5).max() < 0.05


def test_broken_lines_are_skipped_with_their_line_and_reason() -> None:
    truth = left_turn(duration_s=2.0)
    text = vbo_text(
        truth,
        extra_lines={
            10: "013 000001.00 +3122.33 +00032.17",  # truncated
            20: "013 000001.00 +31x2.33 +00032.17 010.0 090.00 +130.0 +0.0 4",
            30: "013 256001.00 +3122.33 +00032.17 010.0 090.00 +130.0 +0.0 4",
        },
    )
    out = list(read_vbo(text.splitlines(), name="broken.vbo"))
    rejected = [r for r in out if isinstance(r, Rejected)]
    assert [r.where for r in rejected] == ["broken.vbo:32", "broken.vbo:43", "broken.vbo:54"]
    assert "truncated" in rejected[0].reason
    assert "lat" in rejected[1].reason and "not a number" in rejected[1].reason
    assert "time" in rejected[2].reason
    assert sum(isinstance(f, GnssFix) for f in out) == len(truth.t)


def test_a_jump_and_a_lost_fix_are_not_states() -> None:
    truth = left_turn(duration_s=2.0)
    fixes = [f for f in read_vbo(vbo_text(truth).splitlines()) if isinstance(f, GnssFix)]
    bad_jump = dataclasses.replace(fixes[50], lat_deg=fixes[50].lat_deg + 1e-3)
    no_fix = dataclasses.replace(fixes[60], quality="none")
    estimator = StateEstimator(SITE, rate_hz=100.0)
    answers = [estimator.push(f) for f in [*fixes[:50], bad_jump, *fixes[51:60], no_fix]]
    assert isinstance(answers[50], str) and answers[50].startswith("position jump: 111")
    assert answers[-1] == "no fix"
    assert estimator.rejected == {"position jump": 1, "no fix": 1}


def test_not_a_vbo_file_is_a_clear_error() -> None:
    with pytest.raises(DeviceFormatError, match="no \\[column names\\]"):
        list(read_vbo(["hello", "world"], name="x.txt"))
    no_date = MANUAL_EXAMPLE.replace("File created on 15/04/2004 @ 08:21", "")
    with pytest.raises(DeviceFormatError, match="no date in the file"):
        list(read_vbo(no_date.splitlines()))
    given = next(iter(read_vbo(no_date.splitlines(), date=dt.date(2004, 4, 15))))
    assert isinstance(given, GnssFix) and given.t == pytest.approx(1082013708.26)
