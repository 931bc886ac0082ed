"""The naturalistic KDE: the paper's bandwidth (Eq. 19) and what scipy is given."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from solver.exposure.kde import DensityError, NaturalisticDensity, paper_bandwidth


def test_bandwidth_on_known_data_by_hand() -> None:
    # 1..10: σ̂ (ddof 1) = sqrt(55/6) = 3.0277; Q1 = 3.25, Q3 = 7.75, IQR/1.34 = 3.3582;
    # min = σ̂; h* = 0.9 · 3.02765 · 10^(-1/5) = 2.72489 · 0.63096 = 1.71929.
    data = np.arange(1.0, 11.0)
    assert paper_bandwidth(data) == pytest.approx(0.9 * np.sqrt(55 / 6) * 10 ** (-0.2), rel=1e-12)
    assert paper_bandwidth(data) == pytest.approx(1.71929, abs=1e-5)


def test_bandwidth_takes_the_iqr_when_it_is_smaller() -> None:
    # A heavy outlier inflates σ̂ but not the IQR.
    data = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 100.0])
    q1, q3 = np.percentile(data, [25, 75])
    expected = 0.9 * min(np.std(data, ddof=1), (q3 - q1) / 1.34) * 6 ** (-0.2)
    assert (q3 - q1) / 1.34 < np.std(data, ddof=1)
    assert paper_bandwidth(data) == pytest.approx(expected, rel=1e-12)


def test_bandwidth_falls_back_to_sigma_when_iqr_is_zero() -> None:
    data = np.array([1.0] * 8 + [0.0, 5.0])
    assert paper_bandwidth(data) == pytest.approx(0.9 * np.std(data, ddof=1) * 10 ** (-0.2))


@pytest.mark.parametrize("bad", [[1.0], [2.0, 2.0, 2.0], [1.0, np.nan]])
def test_bandwidth_refuses_data_without_spread(bad: list[float]) -> None:
    with pytest.raises(DensityError):
        paper_bandwidth(np.array(bad))


def test_scipy_gets_bw_method_h_over_sigma() -> None:
    rng = np.random.default_rng(3)
    data = np.concatenate([rng.normal(-3, 1, 700), rng.normal(3, 1.2, 300)])
    density = NaturalisticDensity.fit(data)
    h = paper_bandwidth(data)
    kde = density.scipy_kde
    assert density.bandwidth_s == pytest.approx(h)
    assert kde.factor == pytest.approx(h / np.std(data, ddof=1), rel=1e-12)
    assert np.sqrt(kde.covariance[0, 0]) == pytest.approx(h, rel=1e-12)  # kernel sd is h*
    # Not scipy's own Silverman rule.
    silverman = stats.gaussian_kde(data, bw_method="silverman")
    assert abs(np.sqrt(silverman.covariance[0, 0]) - h) > 0.01


def test_pdf_is_the_formula_of_eq_18() -> None:
    data = np.array([-3.0, -2.0, 2.5, 4.0])
    density = NaturalisticDensity.fit(data)
    h = density.bandwidth_s
    psi = np.array([-2.5, 0.0, 3.1])
    expected = stats.norm.pdf((psi[:, None] - data[None, :]) / h).sum(axis=1) / (data.size * h)
    np.testing.assert_allclose(density.pdf(psi), expected, rtol=1e-10)
    np.testing.assert_allclose(density.logpdf(psi), np.log(expected), rtol=1e-10)
    np.testing.assert_allclose(density.pdf(psi), density.scipy_kde.evaluate(psi), rtol=1e-10)
    assert density.pdf(1.0).shape == ()
    far = np.array([-60.0, 80.0])  # underflows as a pdf, not as a logpdf
    np.testing.assert_allclose(density.logpdf(far), density.scipy_kde.logpdf(far), rtol=1e-10)


def test_cdf_probability_and_normalisation() -> None:
    rng = np.random.default_rng(4)
    density = NaturalisticDensity.fit(rng.normal(0, 2, 200))
    total, _ = integrate.quad(lambda x: float(density.pdf(x)), -30, 30, limit=200)
    assert total == pytest.approx(1.0, abs=1e-6)
    inner, _ = integrate.quad(lambda x: float(density.pdf(x)), -1, 1.5)
    assert density.probability(-1.0, 1.5) == pytest.approx(inner, abs=1e-8)


def test_explicit_bandwidth_and_its_check() -> None:
    data = np.array([-1.0, 0.0, 2.0])
    assert NaturalisticDensity.fit(data, bandwidth_s=0.3).bandwidth_s == 0.3
    with pytest.raises(DensityError):
        NaturalisticDensity.fit(data, bandwidth_s=0.0)


def test_sampling_is_seeded_and_follows_p() -> None:
    data = np.array([-4.0, -3.0, -2.5, 3.0])
    density = NaturalisticDensity.fit(data)
    a = density.sample(5000, np.random.default_rng(7))
    b = density.sample(5000, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    # Kolmogorov-Smirnov against the KDE's exact CDF.
    assert stats.kstest(a, lambda x: density.cdf(x)).pvalue > 1e-3
    assert not density.data_s.flags.writeable
