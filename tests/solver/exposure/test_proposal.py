"""Proposals q(ψ): the normal default and the defensive mixture."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import (
    DefensiveMixture,
    NormalProposal,
    Proposal,
    ProposalError,
    TwoSidedNormalProposal,
)


def test_normal_proposal_is_a_proposal_and_a_normal() -> None:
    q = NormalProposal(mean_s=0.5, std_s=1.3)
    assert isinstance(q, Proposal)
    psi = np.array([-1.0, 0.5, 2.0])
    np.testing.assert_allclose(q.pdf(psi), stats.norm.pdf(psi, 0.5, 1.3))
    np.testing.assert_allclose(q.logpdf(psi), stats.norm.logpdf(psi, 0.5, 1.3))
    draws = q.sample(4000, np.random.default_rng(1))
    assert abs(draws.mean() - 0.5) < 0.1 and abs(draws.std() - 1.3) < 0.1
    assert q.describe() == {"kind": "normal", "mean_s": 0.5, "std_s": 1.3}


def test_default_puts_most_draws_in_the_severe_region() -> None:
    q = NormalProposal()
    severe = stats.norm.cdf(2.32, q.mean_s, q.std_s) - stats.norm.cdf(-2.32, q.mean_s, q.std_s)
    assert 0.88 < severe < 0.95  # the paper's 0.9 under its proposal


@pytest.mark.parametrize(("mean", "std"), [(0.0, 0.0), (0.0, -1.0), (np.nan, 1.0)])
def test_normal_proposal_validates(mean: float, std: float) -> None:
    with pytest.raises(ProposalError):
        NormalProposal(mean, std)


def test_defensive_mixture_caps_the_weights() -> None:
    p = NaturalisticDensity.fit(np.array([-6.0, -5.0, -3.0, 3.5, 5.0]))
    q = DefensiveMixture(p, NormalProposal(0.0, 1.0), alpha=0.2)
    assert isinstance(q, Proposal)
    psi = np.linspace(-12, 12, 241)
    assert np.all(p.pdf(psi) / q.pdf(psi) <= 1 / 0.2 + 1e-9)
    np.testing.assert_allclose(np.exp(q.logpdf(psi)), q.pdf(psi), rtol=1e-9)
    total, _ = integrate.quad(lambda x: float(q.pdf(x)), -30, 30, limit=200)
    assert total == pytest.approx(1.0, abs=1e-6)
    draws = q.sample(20000, np.random.default_rng(2))
    assert (
        stats.kstest(draws, lambda x: 0.2 * p.cdf(x) + 0.8 * stats.norm.cdf(x, 0.0, 1.0)).pvalue
        > 1e-3
    )
    assert q.describe()["kind"] == "defensive-mixture"
    with pytest.raises(ProposalError):
        DefensiveMixture(p, NormalProposal(), alpha=1.0)


def test_two_sided_proposal_is_a_symmetric_mixture_of_normals() -> None:
    q = TwoSidedNormalProposal(centre_s=1.8, std_s=0.45, centre_weight=0.0)
    assert isinstance(q, Proposal)
    psi = np.array([-2.5, -1.8, 0.0, 0.9, 2.2])
    expected = 0.5 * (stats.norm.pdf(psi, -1.8, 0.45) + stats.norm.pdf(psi, 1.8, 0.45))
    np.testing.assert_allclose(q.pdf(psi), expected)
    np.testing.assert_allclose(np.exp(q.logpdf(psi)), expected)
    total, _ = integrate.quad(lambda x: float(q.pdf(x)), -10.0, 10.0, points=[-1.8, 1.8])
    assert total == pytest.approx(1.0, abs=1e-6)
    draws = q.sample(20_000, np.random.default_rng(2))
    assert abs(np.mean(draws < 0) - 0.5) < 0.02
    assert np.abs(np.abs(draws).mean() - 1.8) < 0.02
    assert np.mean(np.abs(draws) < 2.32) > 0.85
    assert q.describe() == {
        "kind": "two-sided-normal",
        "centre_s": 1.8,
        "std_s": 0.45,
        "centre_weight": 0.0,
        "centre_std_s": 1.0,
    }


def test_the_campaigns_proposal_keeps_a_little_over_the_centre() -> None:
    """The default: 8 % of the draws from N(0, 1), the rest two-sided around ±1.6 s."""
    q = TwoSidedNormalProposal()
    psi = np.array([-2.5, -1.6, -0.2, 0.0, 0.9, 2.2])
    expected = 0.92 * 0.5 * (
        stats.norm.pdf(psi, -1.6, 0.4) + stats.norm.pdf(psi, 1.6, 0.4)
    ) + 0.08 * stats.norm.pdf(psi, 0.0, 1.0)
    np.testing.assert_allclose(q.pdf(psi), expected)
    np.testing.assert_allclose(np.exp(q.logpdf(psi)), expected)
    total, _ = integrate.quad(lambda x: float(q.pdf(x)), -10.0, 10.0, points=[-1.6, 0.0, 1.6])
    assert total == pytest.approx(1.0, abs=1e-6)
    draws = q.sample(40_000, np.random.default_rng(3))
    assert abs(np.mean(np.abs(draws) < 0.4) - float(integrate.quad(q.pdf, -0.4, 0.4)[0])) < 0.01
    assert np.mean(np.abs(draws) < 2.32) > 0.93
    # q(0) is not vanishingly small: the centre's weights p/q stay bounded (docs/exposure.md).
    assert float(q.pdf(0.0)) > 0.03


def test_two_sided_proposal_centred_on_zero_is_the_normal() -> None:
    q, n = TwoSidedNormalProposal(0.0, 1.4, centre_weight=0.0), NormalProposal(0.0, 1.4)
    psi = np.array([-2.0, -0.3, 0.7, 3.0])
    np.testing.assert_allclose(q.pdf(psi), n.pdf(psi))


def test_two_sided_draws_do_not_depend_on_how_many_are_asked_for() -> None:
    q = TwoSidedNormalProposal()
    few = q.sample(3, np.random.default_rng(7))
    many = q.sample(10, np.random.default_rng(7))
    np.testing.assert_array_equal(few, many[:3])


@pytest.mark.parametrize(("centre", "std"), [(1.8, 0.0), (-1.0, 0.3), (np.nan, 0.3), (1.0, -1)])
def test_two_sided_proposal_validates(centre: float, std: float) -> None:
    with pytest.raises(ProposalError):
        TwoSidedNormalProposal(centre, std)


@pytest.mark.parametrize(("weight", "std"), [(1.0, 1.0), (-0.1, 1.0), (0.1, 0.0)])
def test_two_sided_proposal_validates_its_centre(weight: float, std: float) -> None:
    with pytest.raises(ProposalError, match="centre component"):
        TwoSidedNormalProposal(centre_weight=weight, centre_std_s=std)
