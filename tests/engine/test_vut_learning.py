"""A lockstep run's telemetry as the VUT fit's input, and what the fit learns from it."""

from __future__ import annotations

import numpy as np
import pytest

from engine.lockstep import run_lockstep
from engine.vut_learning import run_trace
from solver import catalog
from solver.vut_fit import FollowerParams, VutFitError, VutPosterior, fit_run


@pytest.fixture(scope="module")
def cautious_refusal() -> tuple[object, object]:
    scenario = catalog.get("left-turn")
    params = {p.name: (p.min + p.max) / 2 for p in scenario.parameters}
    concrete = scenario.concrete({**params, "target_pet_s": -1.5})
    return concrete, run_lockstep(concrete, method="troublemaker", vut="cautious", seed=1)


def test_the_trace_follows_both_vehicles_through_the_area_in_the_runs_order(
    cautious_refusal: tuple,
) -> None:
    concrete, run = cautious_refusal
    trace = run_trace(concrete.scenario, concrete.params, run.samples)
    assert trace.t_s[0] == 0.0 and np.all(np.diff(trace.vut_s_m) >= 0.0)
    g = trace.geometry
    assert trace.vut_s_m[-1] > g.follower_out_m and trace.target_s_m[-1] > g.leader_out_m
    # The trace's passing order is the measured PET's sign (target first: rush).
    assert run.result.signed_pet_s < 0.0 and trace.order() == "rush"
    assert trace.set_speed_mps == concrete.params["vut_cruise_speed_mps"]


def test_a_vut_that_waits_long_behind_the_target_is_learnt_to(cautious_refusal: tuple) -> None:
    concrete, run = cautious_refusal
    fit = fit_run(run_trace(concrete.scenario, concrete.params, run.samples))
    learnt = VutPosterior.prior().observe(fit).estimate()
    # It let ~4 s pass behind the target where the paper's driver keeps 1 s.
    assert abs(run.result.signed_pet_s) > 3.0
    assert learnt.pet_behind_s >= 3.0 > FollowerParams().pet_behind_s
    assert learnt.pet_front_s == FollowerParams().pet_front_s


def test_a_run_without_telemetry_of_a_participant_is_refused(cautious_refusal: tuple) -> None:
    concrete, run = cautious_refusal
    samples = {k: v for k, v in run.samples.items() if k == concrete.scenario.vut.id}
    with pytest.raises(VutFitError, match="no telemetry of t1"):
        run_trace(concrete.scenario, concrete.params, samples)
