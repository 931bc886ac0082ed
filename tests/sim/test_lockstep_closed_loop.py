"""The cloud's closed loop (CloudLoop + RunLoop) on the simulated field in lockstep: the same
objects the real-time worker uses, on a simulated clock."""

from __future__ import annotations

from engine.lockstep import run_lockstep
from sim.transport import Impairment
from solver import catalog


def test_baseline_closed_loop_in_lockstep() -> None:
    run = run_lockstep(catalog.get("left-turn").concrete({}), method="baseline")
    assert run.outcome.state == "completed", run.outcome
    assert run.result.valid, run.result
    assert run.result.trigger_t_s is not None
    assert len(run.samples["vut"]["t"]) > 19 * 5  # 20 Hz states were recorded


def test_closed_loop_survives_injected_latency() -> None:
    run = run_lockstep(
        catalog.get("left-turn").concrete({}),
        method="baseline",
        impairment=Impairment(mean_latency_s=0.05, jitter_s=0.02, loss=0.02),
    )
    assert run.result.valid, run.result


def test_concrete_start_poses_are_used() -> None:
    near = run_lockstep(
        catalog.get("left-turn").concrete({"target_start_distance_m": 8.0}), method="baseline"
    )
    far = run_lockstep(
        catalog.get("left-turn").concrete({"target_start_distance_m": 40.0}), method="baseline"
    )
    assert near.samples["t1"]["y"][0] < far.samples["t1"]["y"][0] - 25.0
