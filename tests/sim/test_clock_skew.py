"""A participant whose clock is seconds off: the closed loop in lockstep measures the same PET.

Why the tolerance is 1 ms: the skewed and the unskewed run draw the same latencies (same
seeds, same messages), so the cloud's offset estimate differs between them by exactly the
skew and every corrected time is the same up to float rounding at unix-time magnitude
(2.4e-7 s).  Any part of the skew that leaked into a decision would move it by at least one
physics step (10 ms) or one planning cycle (100 ms), and the measured PET with it.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine.lockstep import LockstepRun, run_lockstep
from sim.transport import Impairment
from solver import catalog

LATENCY = {"mean_latency_s": 0.03, "jitter_s": 0.01}
TOLERANCE_S = 1e-3


def run(offsets: dict[str, float]) -> LockstepRun:
    concrete = catalog.get("left-turn").concrete({})
    return run_lockstep(
        concrete, method="baseline", impairment=Impairment(**LATENCY, clock_offsets_s=offsets)
    )


@pytest.fixture(scope="module")
def reference() -> LockstepRun:
    ref = run({})
    assert ref.outcome.state == "completed", ref.outcome
    assert ref.result.signed_pet_s is not None
    return ref


@pytest.mark.parametrize("pid", ["vut", "t1"])
@pytest.mark.parametrize("skew_s", [3.0, -3.0])
def test_a_skewed_clock_does_not_move_the_measured_pet(
    reference: LockstepRun, pid: str, skew_s: float
) -> None:
    skewed = run({pid: skew_s})
    assert skewed.outcome.state == "completed", skewed.outcome
    # The skew is on the wire: every state the participant sent carries its clock.
    n = min(len(reference.samples[pid]["t"]), len(skewed.samples[pid]["t"]))
    shift = np.array(skewed.samples[pid]["t"][:n]) - np.array(reference.samples[pid]["t"][:n])
    assert shift == pytest.approx(skew_s, abs=1e-5)
    for key in ("signed_pet_s", "min_pet_s"):
        assert getattr(skewed.result, key) == pytest.approx(
            getattr(reference.result, key), abs=TOLERANCE_S
        ), key
    assert skewed.result.trigger_t_s == pytest.approx(reference.result.trigger_t_s, abs=TOLERANCE_S)
