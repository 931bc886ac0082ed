"""gateways/states.py: what a heading means at rest, and the estimated acceleration."""

from __future__ import annotations

import math

import pytest

from gateways.fix import GnssFix
from gateways.states import GatewayState, StateEstimator
from tests.gateways.trajectories import SITE


def _fix(t: float, heading: float, speed: float, *, attitude: bool) -> GnssFix:
    return GnssFix(
        t=t,
        lat_deg=SITE.origin.lat_deg,
        lon_deg=SITE.origin.lon_deg,
        alt_m=SITE.origin.alt_m,
        speed_mps=speed,
        heading_deg=heading,
        accel_mps2=None,
        heading_is_attitude=attitude,
    )


@pytest.mark.parametrize("attitude", [False, True])
def test_at_rest_a_course_is_held_and_an_attitude_is_taken(attitude: bool) -> None:
    estimator = StateEstimator(SITE, rate_hz=100.0)
    first = estimator.push(_fix(1000.0, 90.0, 2.0, attitude=attitude))
    at_rest = estimator.push(_fix(1000.01, 200.0, 0.0, attitude=attitude))
    assert isinstance(first, GatewayState) and isinstance(at_rest, GatewayState)
    expected = SITE.yaw_from_heading(200.0 if attitude else 90.0)
    assert math.isclose(at_rest.yaw_rad, float(expected), abs_tol=1e-9)
