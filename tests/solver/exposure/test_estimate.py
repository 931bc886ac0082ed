"""Importance-sampling estimates: formulas, intervals, and agreement with plain Monte Carlo.

The toy response stands in for the closed loop: a run asked for ψ* realises ψ = ψ* + ε with
ε ~ N(0, 0.5²) (about the paper's 0.73 s mean PET error), and the quantity is P(severe) =
P(|ψ| < 2.32 s) with ψ* ~ p.  For a Gaussian KDE p with bandwidth h that is exact:
ψ ~ KDE with bandwidth sqrt(h² + 0.5²).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from solver.exposure.estimate import (
    EstimateError,
    expected_risk,
    importance_estimate,
    severe_probability,
    wilson_interval,
)
from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import DefensiveMixture, NormalProposal, TwoSidedNormalProposal
from solver.risk import risk_value

NOISE_S = 0.5
SEEDS = 300
RUNS = 200


@pytest.fixture(scope="module")
def density() -> NaturalisticDensity:
    rng = np.random.default_rng(2024)
    yield_ = -np.abs(rng.gamma(6.0, 0.55, 420)) - 0.4
    rush = np.abs(rng.gamma(5.0, 0.75, 180)) + 0.6
    return NaturalisticDensity.fit(np.r_[yield_, rush])


def true_severe(density: NaturalisticDensity) -> float:
    s = np.hypot(density.bandwidth_s, NOISE_S)
    x = density.data_s
    return float(np.mean(stats.norm.cdf((2.32 - x) / s) - stats.norm.cdf((-2.32 - x) / s)))


def realised(psi_star: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return psi_star + rng.normal(0.0, NOISE_S, psi_star.size)


def test_plain_and_self_normalised_by_hand() -> None:
    y = np.array([1.0, 0.0, 1.0, 0.0])
    w = np.array([0.5, 2.0, 1.5, 0.0])
    est = importance_estimate(y, w)
    assert est.value == pytest.approx((0.5 + 1.5) / 4)
    assert est.std_error == pytest.approx(np.std([0.5, 0.0, 1.5, 0.0], ddof=1) / 2)
    assert est.self_normalised_value == pytest.approx(2.0 / 4.0)
    assert est.effective_n == pytest.approx(16.0 / (0.25 + 4 + 2.25))
    z = stats.norm.ppf(0.975)
    assert (est.ci_low, est.ci_high) == pytest.approx(
        (est.value - z * est.std_error, est.value + z * est.std_error)
    )
    sn = importance_estimate(y, w, estimator="self-normalised")
    assert sn.value == pytest.approx(0.5)
    assert sn.std_error == pytest.approx(np.sqrt(np.sum(w**2 * (y - 0.5) ** 2)) / w.sum())
    assert sn.interval == "normal"


def test_unweighted_rate_uses_wilson() -> None:
    y = np.r_[np.ones(4), np.zeros(16)]
    est = importance_estimate(y, np.ones(20))
    assert est.interval == "wilson" and est.value == 0.2
    # Wilson 95 % for 4/20, by hand: centre (0.2 + 1.96²/40)/(1 + 1.96²/20) = 0.2641,
    # half-width 1.96·sqrt(0.2·0.8/20 + 1.96²/1600)/(1 + 1.96²/20) = 0.1834.
    assert (est.ci_low, est.ci_high) == pytest.approx((0.0807, 0.4160), abs=2e-4)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(0, 20)[1] > 0.1


@pytest.mark.parametrize(
    ("y", "w", "kwargs", "message"),
    [
        ([1.0], [1.0], {}, "at least 2 runs"),
        ([1.0, 0.0], [1.0], {}, "1 weights"),
        ([1.0, np.nan], [1.0, 1.0], {}, "finite"),
        ([1.0, 0.0], [-1.0, 1.0], {}, "non-negative"),
        ([1.0, 0.0], [0.0, 0.0], {}, "not all zero"),
        ([1.0, 0.0], [1.0, 1.0], {"confidence": 1.0}, "confidence"),
        ([1.0, 0.0], [1.0, 1.0], {"estimator": "biased"}, "unknown estimator"),
    ],
)
def test_bad_inputs(y: list, w: list, kwargs: dict, message: str) -> None:
    with pytest.raises(EstimateError, match=message):
        importance_estimate(np.array(y), np.array(w), **kwargs)


def test_severe_probability_and_expected_risk_use_the_risk_value() -> None:
    psi = np.array([-3.0, -2.0, 0.5, 2.4, 6.5])
    w = np.array([1.0, 2.0, 0.5, 1.0, 1.0])
    assert severe_probability(psi, w).value == pytest.approx((2.0 + 0.5) / 5)
    assert expected_risk(psi, w).value == pytest.approx(float(np.mean(w * risk_value(psi))))


def test_is_interval_covers_the_truth(density: NaturalisticDensity) -> None:
    """95 % intervals from 300 independent campaigns of 200 runs: coverage >= 0.92 (the binomial
    standard deviation of the coverage is 0.013, so 0.92 is 2.4 of them below 0.95)."""
    truth = true_severe(density)
    q = NormalProposal()
    covered = 0
    for seed in range(SEEDS):
        rng = np.random.default_rng(seed)
        psi_star = q.sample(RUNS, rng)
        w = density.pdf(psi_star) / q.pdf(psi_star)
        est = severe_probability(realised(psi_star, rng), w)
        covered += est.ci_low <= truth <= est.ci_high
    assert covered / SEEDS >= 0.92


def test_is_agrees_with_plain_monte_carlo_under_p(density: NaturalisticDensity) -> None:
    """Per seed, a proposal campaign and a naturalistic campaign (200 runs each) estimate the same
    P(severe): their difference lies within 1.96 combined standard errors in >= 92 % of 300 seeds,
    and the averages over seeds agree with each other and with the exact value to 0.005."""
    q = NormalProposal()
    agree, is_values, mc_values = 0, [], []
    for seed in range(SEEDS):
        rng = np.random.default_rng(10_000 + seed)
        psi_q = q.sample(RUNS, rng)
        est_is = severe_probability(realised(psi_q, rng), density.pdf(psi_q) / q.pdf(psi_q))
        psi_p = density.sample(RUNS, rng)
        est_mc = severe_probability(realised(psi_p, rng), np.ones(RUNS))
        se = np.hypot(est_is.std_error, est_mc.std_error)
        agree += abs(est_is.value - est_mc.value) <= 1.96 * se
        is_values.append(est_is.value)
        mc_values.append(est_mc.value)
    assert agree / SEEDS >= 0.92
    truth = true_severe(density)
    assert np.mean(is_values) == pytest.approx(truth, abs=0.005)
    assert np.mean(mc_values) == pytest.approx(truth, abs=0.005)
    # The proposal puts most runs in the severe region (the point of the exercise).
    assert np.mean(np.abs(q.sample(10_000, np.random.default_rng(0))) < 2.32) > 0.88


def test_campaign_proposal_is_unbiased_and_beats_plain_monte_carlo(
    density: NaturalisticDensity,
) -> None:
    """The campaigns' two-sided proposal, with the closed loop's realisation error (ε ~ N(0,
    0.2²): ψ* is realised to 0.05-0.2 s where the VUT takes the gap, docs/method.md §8): over 300
    campaigns of 200 runs the estimates average to the exact P(severe) within 0.005, the 95 %
    intervals cover it in >= 90 % (measured 0.913; at ε = 0.5 s it is 0.79: its weights have
    heavier tails than a wide normal's, so a closed loop that misses by that much wants a wider
    q, docs/exposure.md), and its standard error is below plain Monte Carlo's (0.62 of it)."""
    q = TwoSidedNormalProposal()
    noise = 0.2
    s = np.hypot(density.bandwidth_s, noise)
    x = density.data_s
    truth = float(np.mean(stats.norm.cdf((2.32 - x) / s) - stats.norm.cdf((-2.32 - x) / s)))
    covered, values, errors = 0, [], []
    for seed in range(SEEDS):
        rng = np.random.default_rng(20_000 + seed)
        psi_q = q.sample(RUNS, rng)
        psi = psi_q + rng.normal(0.0, noise, RUNS)
        est = severe_probability(psi, density.pdf(psi_q) / q.pdf(psi_q))
        covered += est.ci_low <= truth <= est.ci_high
        values.append(est.value)
        errors.append(est.std_error)
    assert np.mean(values) == pytest.approx(truth, abs=0.005)
    assert covered / SEEDS >= 0.90
    assert np.mean(errors) < np.sqrt(truth * (1.0 - truth) / RUNS)


def test_expected_risk_with_a_defensive_mixture(density: NaturalisticDensity) -> None:
    """E_p[r(ψ)] needs q to cover all of [-6, 6]: the defensive mixture bounds the weights."""
    smeared = NaturalisticDensity.fit(
        density.data_s, bandwidth_s=float(np.hypot(density.bandwidth_s, NOISE_S))
    )  # the law of ψ* + ε
    truth, _ = integrate.quad(lambda x: float(risk_value(x) * smeared.pdf(x)), -6, 6, limit=200)
    q = DefensiveMixture(density, NormalProposal(), alpha=0.3)
    covered = 0
    for seed in range(200):
        rng = np.random.default_rng(seed)
        psi_star = q.sample(RUNS, rng)
        w = density.pdf(psi_star) / q.pdf(psi_star)
        assert w.max() <= 1 / 0.3 + 1e-9
        est = expected_risk(realised(psi_star, rng), w)
        covered += est.ci_low <= truth <= est.ci_high
    assert covered / 200 >= 0.91
