"""The adaptive proposal: it finds the side where a VUT admits severe conflicts, and the
estimate of P(severe) stays unbiased with weights against the proposal each run was drawn from.

The toy VUT takes the gap only where it passes first: asked for ψ* > 0 it realises
ψ = ψ* + N(0, 0.2²); asked for ψ* < 0 it refuses and lets the target go 3 s ahead of what was
asked (never severe).  So P(severe) under p is ∫₀^∞ p(ψ*) P(|ψ* + ε| < 2.32) dψ*, computed
here by quadrature over the KDE.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from solver.exposure.adaptive import AdaptiveSettings, SidedProposal, adapt
from solver.exposure.estimate import severe_probability
from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import ProposalError, TwoSidedNormalProposal
from solver.risk import SEVERE_RISK, risk_value

NOISE_S = 0.2
ROUNDS, PER_ROUND = 5, 6
CAMPAIGNS = 300


@pytest.fixture(scope="module")
def density() -> NaturalisticDensity:
    rng = np.random.default_rng(2024)
    yield_ = -np.abs(rng.gamma(6.0, 0.55, 420)) - 0.4
    rush = np.abs(rng.gamma(5.0, 0.75, 180)) + 0.6
    return NaturalisticDensity.fit(np.r_[yield_, rush])


def one_sided_vut(psi_star: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    eps = rng.normal(0.0, NOISE_S, psi_star.size)
    return np.where(psi_star > 0.0, psi_star + eps, psi_star - 3.0 + eps)


def _severe(psi: np.ndarray) -> np.ndarray:
    return np.asarray(risk_value(psi) > SEVERE_RISK)


def _truth(density: NaturalisticDensity) -> float:
    edge = 2.32  # |ψ| below which r(ψ) > 0.85 for the paper's m = n = 6

    def integrand(x: float) -> float:
        hit = stats.norm.cdf((edge - x) / NOISE_S) - stats.norm.cdf((-edge - x) / NOISE_S)
        return float(density.pdf(x)) * float(hit)

    value, _ = integrate.quad(integrand, 0.0, 12.0, limit=200)
    return float(value)


def _campaign(density: NaturalisticDensity, seed: int, adaptive: bool) -> tuple[float, ...]:
    rng = np.random.default_rng(seed)
    q = SidedProposal.from_two_sided(TwoSidedNormalProposal())
    psi_all, hit_all, w_all = [], [], []
    for _ in range(ROUNDS):
        psi_star = q.sample(PER_ROUND, rng)
        w = density.pdf(psi_star) / q.pdf(psi_star)  # against the proposal of *this* round
        hit = _severe(one_sided_vut(psi_star, rng))
        psi_all += list(psi_star)
        hit_all += list(hit)
        w_all += list(w)
        if adaptive:
            q = adapt(q, psi_all, hit_all, w_all)
    est = severe_probability(
        np.where(hit_all, 0.0, 10.0),  # the estimate only needs severe or not
        np.asarray(w_all),
    )
    return est.value, est.ci_low, est.ci_high, float(np.mean(hit_all)), q.left_weight


def test_the_edge_of_severity_is_where_the_toy_needs_it() -> None:
    assert risk_value(np.array([2.31]))[0] > SEVERE_RISK > risk_value(np.array([2.33]))[0]


def test_it_finds_the_severe_side_and_stays_unbiased(density: NaturalisticDensity) -> None:
    truth = _truth(density)
    fixed = np.array([_campaign(density, 7_000 + s, adaptive=False) for s in range(CAMPAIGNS)])
    moved = np.array([_campaign(density, 7_000 + s, adaptive=True) for s in range(CAMPAIGNS)])
    # Unbiased: the mean of the estimates is the truth within three of its standard errors.
    for runs in (fixed, moved):
        se = runs[:, 0].std(ddof=1) / np.sqrt(CAMPAIGNS)
        assert abs(runs[:, 0].mean() - truth) < 3.0 * se + 1e-3
    # Not noisier than the fixed proposal (measured: sd 0.013 against 0.016).
    assert moved[:, 0].std() <= fixed[:, 0].std()
    # The intervals still cover, approximately: 30 weighted runs, and the rounds are not
    # independent (measured 0.85 against the fixed proposal's 0.90).
    covered = np.mean((moved[:, 1] <= truth) & (truth <= moved[:, 2]))
    assert covered >= 0.8
    # The point of it: far more of the runs are severe, because the side that cannot be is
    # left almost alone (its share goes to the floor).
    assert fixed[:, 3].mean() < 0.6
    assert moved[:, 3].mean() > 0.75
    assert np.median(moved[:, 4]) < 0.15


def test_nothing_moves_without_enough_severe_runs_and_bad_input_is_refused() -> None:
    q = SidedProposal()
    assert adapt(q, [1.0, -1.0], [True, False], [1.0, 1.0]) == q  # one severe run: too few
    with pytest.raises(ProposalError, match="finite"):
        adapt(q, [float("nan"), 1.0], [True, True], [1.0, 1.0])
    with pytest.raises(ProposalError, match="2 ψ\\*, 1 outcomes"):
        adapt(q, [1.0, 2.0], [True], [1.0, 1.0])
    with pytest.raises(ProposalError, match="side floor"):
        AdaptiveSettings(side_floor=0.6)
    with pytest.raises(ProposalError, match="centre weight"):
        SidedProposal(centre_weight=0.0)


def test_the_floors_keep_every_side_alive(density: NaturalisticDensity) -> None:
    q = SidedProposal()
    for _ in range(20):  # every severe run on the right, round after round
        q = adapt(q, [1.5, 1.8, 1.2], [True, True, True], [1.0, 1.0, 1.0])
    assert q.left_weight == pytest.approx(AdaptiveSettings().side_floor)
    assert q.right_std_s >= AdaptiveSettings().std_floor_s
    # Still a density, and over the severe band (|ψ| < 2.32 s) on either side its weights stay
    # within 1/(2 π_min) of the fixed proposal's.
    grid = np.linspace(-12.0, 12.0, 2401)
    assert integrate.trapezoid(q.pdf(grid), grid) == pytest.approx(1.0, abs=1e-3)
    band = np.linspace(-2.32, 2.32, 465)
    fixed = TwoSidedNormalProposal()
    ratio = (density.pdf(band) / q.pdf(band)) / (density.pdf(band) / fixed.pdf(band))
    assert np.max(ratio) <= 1.0 / (2.0 * AdaptiveSettings().side_floor) + 1e-9


def test_sampling_matches_the_density() -> None:
    q = SidedProposal(left_weight=0.2, left_centre_s=2.0, right_centre_s=1.2, right_std_s=0.3)
    x = q.sample(200_000, np.random.default_rng(3))
    hist, edges = np.histogram(x, bins=80, range=(-5.0, 5.0), density=True)
    mids = 0.5 * (edges[1:] + edges[:-1])
    inside = np.mean((x > -5.0) & (x < 5.0))
    assert np.max(np.abs(hist * inside - q.pdf(mids))) < 0.03
    first = q.sample(10, np.random.default_rng(3))
    assert np.array_equal(first, q.sample(10, np.random.default_rng(3)))


def test_the_full_update_also_moves_a_sides_shape_towards_its_severe_draws() -> None:
    settings = AdaptiveSettings(adapt_shape=True, smoothing=1.0)
    q = adapt(
        SidedProposal(), [0.8, 1.0, 1.2, -2.0], [True, True, True, False], [1, 1, 1, 1], settings
    )
    assert q.right_centre_s == pytest.approx(1.0)
    assert q.right_std_s == pytest.approx(max(np.std([0.8, 1.0, 1.2]), settings.std_floor_s))
    assert (q.left_centre_s, q.left_std_s) == (1.6, 0.4)  # nothing severe there: shape kept
    assert q.left_weight == pytest.approx(settings.side_floor)
