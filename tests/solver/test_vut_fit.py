"""The VUT fit: a VUT that *is* the follower model with known parameters is recognised."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from solver.game.follower import FollowerQP, gate_time
from solver.game.reference import FollowerReference, RouteSpeed
from solver.game.types import ConflictGeometry, GameConfig, Strategy
from solver.vut_fit import (
    PET_GRID_S,
    FollowerParams,
    RunTrace,
    VutFitError,
    VutPosterior,
    fit_run,
)

GEOMETRY = ConflictGeometry(
    follower_in_m=40.0, follower_out_m=45.0, leader_in_m=30.0, leader_out_m=35.0
)
SET_SPEED = 8.0
ROUTE_S = np.linspace(0.0, 120.0, 121)
STRAIGHT = np.zeros_like(ROUTE_S)


def _model_vut(
    params: FollowerParams,
    *,
    strategy: Strategy,
    target_speed: float,
    target_s0: float,
    duration_s: float = 14.0,
) -> RunTrace:
    """A VUT that is the follower model: every 0.2 s it solves the model's QP and carries out the
    first acceleration it is free to choose after its reaction time, as a driver would."""
    cfg = params.config(GameConfig())
    qp = FollowerQP(cfg)
    cruise = params.cruise_scale * SET_SPEED
    route = RouteSpeed.build(ROUTE_S, STRAIGHT, cruise_mps=cruise, config=cfg)
    mark = GEOMETRY.leader_out_m if strategy == "rush" else GEOMETRY.leader_in_m
    crossing = (mark - target_s0) / target_speed
    dt = 0.05
    steps = round(duration_s / dt)
    decide_every = round(cfg.dt_s / dt)
    delay = round(cfg.follower_reaction_s / dt)
    pending: dict[int, float] = {}
    s, v, a = 0.0, SET_SPEED * params.cruise_scale, 0.0
    rows = []
    for k in range(steps):
        t = k * dt
        if k % decide_every == 0:
            ref = FollowerReference.build(
                s0_m=s, v0_mps=v, cruise_mps=cruise, config=cfg, route=route
            )
            sit = qp.situation(s_m=s, v_mps=v, accel_mps2=a, reference=ref)
            gate = gate_time(strategy, crossing - t, cfg)
            response = qp.respond(strategy, sit, gate_s=gate, geometry=GEOMETRY)
            for j in range(decide_every):
                pending[k + delay + j] = float(response.controls[qp.reaction_steps])
        a = pending.pop(k, a)
        if v <= 0.0 and a < 0.0:
            a = 0.0
        rows.append((t, s, v, a, target_s0 + target_speed * t))
        s += v * dt + 0.5 * a * dt * dt
        v = max(v + a * dt, 0.0)
    arr = np.asarray(rows)
    return RunTrace(
        t_s=arr[:, 0],
        vut_s_m=arr[:, 1],
        vut_v_mps=arr[:, 2],
        vut_a_mps2=arr[:, 3],
        target_s_m=arr[:, 4],
        geometry=GEOMETRY,
        set_speed_mps=SET_SPEED,
        curvature_s_m=ROUTE_S,
        curvature=STRAIGHT,
    )


def _target_first() -> dict[str, float]:
    # The target leaves its area at 3.5 s; the VUT at its set speed would enter at 5 s.
    return {"target_speed": 5.0, "target_s0": 35.0 - 5.0 * 3.5}


def _vut_first() -> dict[str, float]:
    # The VUT leaves at ~5.6 s at its set speed; the target enters at 8.5 s.
    return {"target_speed": 5.0, "target_s0": 30.0 - 5.0 * 8.5}


@pytest.mark.parametrize(
    "truth",
    [
        FollowerParams(reaction_s=0.4, pet_behind_s=2.5),
        FollowerParams(reaction_s=1.0, pet_behind_s=1.5),
        FollowerParams(reaction_s=0.6, pet_behind_s=4.0),
    ],
)
def test_the_margin_a_waiting_vut_keeps_behind_the_target_is_recovered(
    truth: FollowerParams,
) -> None:
    trace = _model_vut(truth, strategy="rush", **_target_first())
    assert trace.order() == "rush"
    fit = fit_run(trace)
    assert fit.strategy == "rush"
    estimate = VutPosterior.prior().observe(fit).estimate()
    assert estimate.pet_behind_s == pytest.approx(truth.pet_behind_s, abs=0.5)
    # The run said nothing about the other passing order: it stays the paper's driver.
    assert estimate.pet_front_s == FollowerParams().pet_front_s
    # The true margin explains the run as well as any other does.  The reaction time need not:
    # behind a target, a later reaction and a larger margin both delay the start, and the model
    # VUT carries its decisions out on a finer clock than the replay (docs/method.md).
    j = PET_GRID_S.index(truth.pet_behind_s)
    assert fit.loglik.max() - fit.loglik[:, j].max() < 1.0


def test_a_vut_that_passes_first_teaches_the_margin_it_keeps_ahead() -> None:
    truth = FollowerParams(reaction_s=0.4, pet_front_s=2.0)
    trace = _model_vut(truth, strategy="yield", **_vut_first())
    assert trace.order() == "yield"
    posterior = VutPosterior.prior().observe(fit_run(trace))
    assert posterior.estimate().pet_behind_s == FollowerParams().pet_behind_s
    # A VUT well ahead is not gated: the margin is bounded, not pinned; the posterior must not
    # move towards margins the VUT visibly did not keep.
    fitted = posterior.estimate().pet_front_s
    assert fitted <= 3.0


def test_a_vut_that_drives_slower_than_its_set_speed_is_seen_to() -> None:
    truth = FollowerParams(cruise_scale=0.7)
    trace = _model_vut(truth, strategy="rush", target_speed=5.0, target_s0=-200.0)
    fit = fit_run(trace, until_s=4.0)
    assert fit.cruise_scale == pytest.approx(0.7, abs=0.1)


def test_runs_add_up_and_the_prior_is_the_papers_driver() -> None:
    assert VutPosterior().estimate() == FollowerParams()
    assert VutPosterior.prior().estimate() == FollowerParams()
    truth = FollowerParams(reaction_s=0.8, pet_behind_s=3.0)
    fits = [
        fit_run(_model_vut(truth, strategy="rush", target_speed=5.0, target_s0=s0))
        for s0 in (17.5, 15.0)
    ]
    once = VutPosterior.prior().observe(fits[0])
    twice = once.observe(fits[1])
    assert twice.runs == 2
    # Each run's evidence is added, never averaged away.
    assert np.ptp(twice.behind) > np.ptp(once.behind)
    assert twice.estimate().pet_behind_s == pytest.approx(3.0, abs=0.5)


def test_the_posterior_round_trips_through_json_and_refuses_other_grids() -> None:
    trace = _model_vut(FollowerParams(pet_behind_s=2.0), strategy="rush", **_target_first())
    posterior = VutPosterior.prior().observe(fit_run(trace))
    again = VutPosterior.from_json(posterior.to_json())
    assert again.estimate() == posterior.estimate() and again.runs == 1
    stored = posterior.to_json()
    with pytest.raises(VutFitError, match="other grids"):
        VutPosterior.from_json({**stored, "pet_grid_s": [1.0, 2.0]})
    with pytest.raises(VutFitError, match="tables must be"):
        VutPosterior.from_json({**stored, "behind": [[0.0]]})


def test_a_broken_trace_says_what_is_wrong() -> None:
    good = _model_vut(FollowerParams(), strategy="rush", **_target_first())
    with pytest.raises(VutFitError, match="non-finite"):
        replace(good, vut_s_m=np.where(good.t_s > 1.0, np.nan, good.vut_s_m))
    with pytest.raises(VutFitError, match="time must increase"):
        replace(good, t_s=good.t_s[::-1].copy())
    with pytest.raises(VutFitError, match="too short"):
        fit_run(good, until_s=float(good.t_s[0]) + 0.4)


def test_the_closed_loop_builds_its_follower_from_a_learnt_model() -> None:
    from solver import catalog
    from solver.closedloop import RunLoop

    concrete = catalog.get("left-turn").concrete({"vut_cruise_speed_mps": 8.0})
    learnt = FollowerParams(reaction_s=1.0, pet_behind_s=3.0, pet_front_s=2.0, cruise_scale=0.75)
    loop = RunLoop(concrete, method="troublemaker", t_start_s=0.0, vut_model=learnt)
    plain = RunLoop(concrete, method="troublemaker", t_start_s=0.0)
    config = next(iter(loop._games.values())).planner.config
    assert (config.follower_pet("rush"), config.follower_pet("yield")) == (3.0, 2.0)
    assert config.follower_reaction_s == 1.0
    assert loop.vut_cruise_mps == plain.vut_cruise_mps == 8.0  # the VUT is still sent its speed
    assert loop.model_cruise_mps == 6.0 and plain.model_cruise_mps == 8.0
    default = next(iter(plain._games.values())).planner.config
    assert default.follower_pet("rush") == default.follower_pet("yield") == 1.0
