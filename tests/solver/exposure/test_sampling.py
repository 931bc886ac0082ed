"""Concrete scenarios from the exposure model: modes, weights, and the starts that place ψ*."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver import catalog
from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import NormalProposal
from solver.exposure.sampling import (
    Kinematics,
    NominalMotion,
    SamplingError,
    draw_concrete,
    nominal_psi,
    start_distance_for,
)
from solver.pet import passage, pet
from solver.scenario import ScenarioError

SCENARIO = catalog.get("left-turn")
PARAMS = SCENARIO.validate_params({})


@pytest.fixture(scope="module")
def density() -> NaturalisticDensity:
    rng = np.random.default_rng(11)
    return NaturalisticDensity.fit(np.r_[rng.normal(-3.0, 1.0, 300), rng.normal(3.5, 1.2, 150)])


def test_naturalistic_mode_has_weight_one(density: NaturalisticDensity) -> None:
    runs = draw_concrete(
        density=density, proposal=NormalProposal(), mode="naturalistic", n=50, seed=1
    )
    assert len(runs) == 50 and [r.index for r in runs] == list(range(50))
    assert all(r.weight == 1.0 and r.q_density is None for r in runs)
    psi = np.array([r.psi_target_s for r in runs])
    np.testing.assert_array_equal(psi, density.sample(50, np.random.default_rng(1)))


def test_proposal_mode_weights_are_p_over_q(density: NaturalisticDensity) -> None:
    q = NormalProposal(0.0, 1.4)
    runs = draw_concrete(density=density, proposal=q, mode="proposal", n=40, seed=2)
    for r in runs:
        assert r.p_density == pytest.approx(float(density.pdf(r.psi_target_s)))
        assert r.q_density == pytest.approx(float(q.pdf(r.psi_target_s)))
        assert r.weight == pytest.approx(r.p_density / r.q_density)
    psi = np.array([r.psi_target_s for r in runs])
    np.testing.assert_array_equal(psi, q.sample(40, np.random.default_rng(2)))


def test_fixed_mode_repeats_psi_without_weight(density: NaturalisticDensity) -> None:
    runs = draw_concrete(
        density=density, proposal=NormalProposal(), mode="fixed", n=3, seed=0, psi_fixed=-1.5
    )
    assert [r.psi_target_s for r in runs] == [-1.5] * 3
    assert all(r.weight is None and r.q_density is None for r in runs)
    assert len({r.params["target_start_distance_m"] for r in runs}) == 1


def test_same_seed_same_campaign(density: NaturalisticDensity) -> None:
    a = draw_concrete(density=density, proposal=NormalProposal(), mode="proposal", n=10, seed=5)
    b = draw_concrete(density=density, proposal=NormalProposal(), mode="proposal", n=10, seed=5)
    assert [r.to_dict() for r in a] == [r.to_dict() for r in b]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "random", "n": 1}, "not one of"),
        ({"mode": "proposal", "n": 0}, "at least one run"),
        ({"mode": "fixed", "n": 1}, "needs a finite psi_fixed"),
        ({"mode": "fixed", "n": 1, "psi_fixed": math.nan}, "needs a finite psi_fixed"),
        ({"mode": "naturalistic", "n": 1, "psi_fixed": 1.0}, "only used in fixed mode"),
    ],
)
def test_bad_requests(density: NaturalisticDensity, kwargs: dict, message: str) -> None:
    with pytest.raises(SamplingError, match=message):
        draw_concrete(density=density, proposal=NormalProposal(), seed=0, **kwargs)


def test_bad_parameters_are_the_scenarios_errors(density: NaturalisticDensity) -> None:
    with pytest.raises(ScenarioError, match="vut_cruise_speed_mps"):
        draw_concrete(
            density=density,
            proposal=NormalProposal(),
            mode="proposal",
            n=1,
            seed=0,
            base_params={"vut_cruise_speed_mps": 40.0},
        )


@pytest.mark.parametrize("psi", [-6.0, -3.0, -0.4, 0.0, 0.3, 2.32, 5.5])
def test_start_distance_round_trips(psi: float) -> None:
    d = start_distance_for(psi, scenario=SCENARIO, params=PARAMS)
    assert 6.0 <= d <= 60.0
    assert nominal_psi(d, scenario=SCENARIO, params=PARAMS) == pytest.approx(psi, abs=1e-9)


def _simulated_psi(
    start_distance_m: float, params: dict[str, float], motion: NominalMotion
) -> float:
    """Integrate the nominal motion at 1 ms and measure PET as solver/pet.py does."""
    t = np.arange(0.0, 40.0, 1e-3)
    result = []
    for pid, kin, d0 in (
        (
            "vut",
            motion.vut(params["vut_cruise_speed_mps"]),
            SCENARIO.vut.start_distance_to_conflict_m,
        ),
        ("t1", motion.target(params["target_speed_mps"]), start_distance_m),
    ):
        v = np.minimum(kin.start_speed_mps + kin.accel_mps2 * t, kin.cruise_speed_mps)
        s = (
            SCENARIO.occupancy(pid).s_point_m
            - d0
            + np.r_[0.0, np.cumsum(0.5 * (v[1:] + v[:-1]) * 1e-3)]
        )
        result.append(passage(t, s, SCENARIO.occupancy(pid, "t1" if pid == "vut" else None)))
    measured = pet(result[0], result[1])
    assert measured is not None
    return measured.signed_pet_s


@pytest.mark.parametrize("psi", [-5.0, -1.0, 1.0, 4.0])
@pytest.mark.parametrize(
    "motion", [NominalMotion(), NominalMotion(vut_start_speed_mps=5.0, target_accel_mps2=0.8)]
)
def test_start_distance_gives_psi_in_an_independent_integration(
    psi: float, motion: NominalMotion
) -> None:
    d = start_distance_for(psi, scenario=SCENARIO, params=PARAMS, motion=motion)
    assert _simulated_psi(d, PARAMS, motion) == pytest.approx(psi, abs=0.01)


def test_out_of_range_psi_is_clipped_and_flagged(density: NaturalisticDensity) -> None:
    runs = draw_concrete(
        density=density, proposal=NormalProposal(), mode="fixed", n=1, seed=0, psi_fixed=-9.0
    )
    (r,) = runs
    assert r.clipped
    assert r.params["target_start_distance_m"] == 6.0
    assert r.unclipped_start_distance_m < 6.0
    assert r.psi_nominal_s == pytest.approx(
        nominal_psi(6.0, scenario=SCENARIO, params=r.params), abs=1e-12
    )
    assert r.psi_nominal_s > -9.0  # the start is as close as the range allows
    assert r.psi_target_s == -9.0  # the planner still gets what was drawn
    assert r.concrete(SCENARIO).start_s["t1"] > 0.0


def test_psi_too_negative_for_any_start_is_minus_infinity() -> None:
    # The target would have to leave the area before the run starts.
    assert start_distance_for(-30.0, scenario=SCENARIO, params=PARAMS) == -math.inf


def test_in_range_draws_are_not_clipped(density: NaturalisticDensity) -> None:
    runs = draw_concrete(density=density, proposal=NormalProposal(), mode="proposal", n=200, seed=3)
    for r in runs:
        if -6.0 <= r.psi_target_s <= 6.0:
            assert not r.clipped
            assert r.psi_nominal_s == pytest.approx(r.psi_target_s, abs=1e-9)
    assert all(6.0 <= r.params["target_start_distance_m"] <= 60.0 for r in runs)


def test_faster_vut_moves_the_target_closer(density: NaturalisticDensity) -> None:
    slow = start_distance_for(
        1.0, scenario=SCENARIO, params={**PARAMS, "vut_cruise_speed_mps": 6.0}
    )
    fast = start_distance_for(
        1.0, scenario=SCENARIO, params={**PARAMS, "vut_cruise_speed_mps": 10.0}
    )
    assert fast < slow


def test_kinematics() -> None:
    k = Kinematics(start_speed_mps=0.0, accel_mps2=2.0, cruise_speed_mps=8.0)
    assert k.time_to_cover(16.0) == pytest.approx(4.0)  # the ramp: 8²/(2·2) m in 4 s
    assert k.time_to_cover(32.0) == pytest.approx(6.0)
    for t in (0.5, 4.0, 9.0):
        assert k.time_to_cover(k.distance_after(t)) == pytest.approx(t)
    with pytest.raises(SamplingError):
        Kinematics(start_speed_mps=9.0, accel_mps2=1.0, cruise_speed_mps=8.0)
    with pytest.raises(SamplingError):
        k.time_to_cover(-1.0)


def test_to_dict_is_json_ready(density: NaturalisticDensity) -> None:
    import json

    (r,) = draw_concrete(
        density=density, proposal=NormalProposal(), mode="fixed", n=1, seed=0, psi_fixed=-30.0
    )
    record = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert record["unclipped_start_distance_m"] is None and record["clipped"]


def test_start_spread_moves_starts_but_not_psi_or_weights(density: NaturalisticDensity) -> None:
    q = NormalProposal(0.0, 1.4)
    plain = draw_concrete(density=density, proposal=q, mode="proposal", n=300, seed=5)
    spread = draw_concrete(
        density=density, proposal=q, mode="proposal", n=300, seed=5, start_spread_m=12.0
    )
    # Same seed, same ψ* and weights: the offset has its own stream and cancels from p/q.
    assert [r.psi_target_s for r in spread] == [r.psi_target_s for r in plain]
    assert [r.weight for r in spread] == [r.weight for r in plain]
    offsets = np.array([r.start_offset_m for r in spread])
    assert np.all(np.abs(offsets) <= 12.0)
    # Uniform on ±12 m: mean 0 (se 0.4 m), sd 12/√3 = 6.93 m.
    assert abs(offsets.mean()) < 1.6 and offsets.std() == pytest.approx(6.93, rel=0.1)
    assert np.corrcoef(offsets, [r.psi_target_s for r in spread])[0, 1] == pytest.approx(0, abs=0.2)
    for a, b in zip(plain, spread, strict=True):
        assert b.unclipped_start_distance_m == pytest.approx(
            a.unclipped_start_distance_m + b.start_offset_m
        ) or not math.isfinite(a.unclipped_start_distance_m)
        d = b.params["target_start_distance_m"]
        assert 6.0 <= d <= 60.0
        assert b.clipped == (d != b.unclipped_start_distance_m)
        # The nominal ψ is that of the start actually used: the offset shows there.
        assert b.psi_nominal_s == pytest.approx(
            nominal_psi(d, scenario=SCENARIO, params=b.params), abs=1e-12
        )
    # Farther out, later: a positive offset makes the nominal ψ larger, as long as it does not
    # shift the target's passage (at most 3 m/s) across the VUT's into an overlap.
    moved = [
        b
        for a, b in zip(plain, spread, strict=True)
        if not (a.clipped or b.clipped) and abs(b.start_offset_m) < 2.0 * abs(b.psi_target_s)
    ]
    assert len(moved) > 30
    assert all((b.psi_nominal_s > b.psi_target_s) == (b.start_offset_m > 0) for b in moved)
    assert all(r.start_offset_m == 0.0 for r in plain)


@pytest.mark.parametrize("bad", [-1.0, 30.5, math.nan, math.inf])
def test_impossible_start_spread_is_refused(density: NaturalisticDensity, bad: float) -> None:
    with pytest.raises(SamplingError, match="start spread"):
        draw_concrete(
            density=density,
            proposal=NormalProposal(),
            mode="naturalistic",
            n=2,
            seed=0,
            start_spread_m=bad,
        )
