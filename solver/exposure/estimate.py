"""Importance-sampling estimates of naturalistic quantities from a campaign's runs (Eq. 20).

Each run i had a requested ψ*_i drawn from q and weight w_i = p(ψ*_i)/q(ψ*_i); its response y_i
is measured on the run (the measured signed PET's risk value, or whether it was severe).  Then
E_p[y] = ∫ y p = E_q[y p/q] is estimated by

* ``plain``:           μ̂ = (1/n) Σ w_i y_i,   se = sd(w y)/√n (ddof 1);
* ``self-normalised``: μ̃ = Σ w_i y_i / Σ w_i, se from the delta method,
                       sqrt(Σ w_i² (y_i - μ̃)²) / Σ w_i.

The **plain** estimate is the one reported.  p (a KDE) and q are both normalised densities, so
the normalisation that the self-normalised form repairs is not missing; plain is unbiased, while
the self-normalised ratio is biased by O(1/n) and, for P(severe), it divides by Σ w_i, which
carries the large weights of draws far outside the severe region, whereas the plain estimate
only sees the weights of the severe draws (bounded for the default proposal).  The
self-normalised value is computed too, as a diagnostic: a large gap between the two, or a small
Kish effective sample size (Σw)²/Σw², says the proposal does not cover p where it matters.

Intervals: normal (Wald) at the given confidence.  When every weight is 1 and the responses are
0/1 (plain Monte Carlo of a rate) the Wilson score interval is used instead, which stays inside
[0, 1] and is not degenerate at 0 or n successes.  With few runs (the paper's 20) the normal
interval of a weighted estimate is approximate; the tests check its coverage.

Invalid runs (docs/metrics.md) carry no response: callers exclude them and report how many; the
estimate is then conditional on validity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import stats

from solver.risk import RISK_M_S, RISK_N_S, SEVERE_RISK, FloatArray, risk_value

Estimator = Literal["plain", "self-normalised"]


class EstimateError(ValueError):
    """Inputs from which no estimate can be formed."""


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its standard error and a two-sided confidence interval."""

    value: float
    std_error: float
    ci_low: float
    ci_high: float
    confidence: float
    n: int
    effective_n: float
    """Kish effective sample size (Σw)²/Σw² (= n for equal weights)."""
    estimator: Estimator
    interval: Literal["normal", "wilson"]
    self_normalised_value: float
    """The self-normalised estimate, reported next to the plain one as a diagnostic."""

    def to_dict(self) -> dict[str, float | int | str]:
        return {
            "value": self.value,
            "std_error": self.std_error,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "confidence": self.confidence,
            "n": self.n,
            "effective_n": self.effective_n,
            "estimator": self.estimator,
            "interval": self.interval,
            "self_normalised_value": self.self_normalised_value,
        }


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion."""
    if n < 1 or not 0 <= successes <= n:
        raise EstimateError(f"need 0 <= successes <= n and n >= 1, got {successes}/{n}")
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def importance_estimate(
    values: FloatArray,
    weights: FloatArray,
    *,
    confidence: float = 0.95,
    estimator: Estimator = "plain",
) -> Estimate:
    """Estimate of E_p[y] from responses y_i and weights w_i = p/q (all 1 for draws from p)."""
    y = np.asarray(values, dtype=float).ravel()
    w = np.asarray(weights, dtype=float).ravel()
    if y.shape != w.shape:
        raise EstimateError(f"{y.size} responses for {w.size} weights")
    if y.size < 2:
        raise EstimateError(f"an estimate with an interval needs at least 2 runs, got {y.size}")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(w))):
        raise EstimateError("responses and weights must be finite")
    if np.any(w < 0.0) or w.sum() <= 0.0:
        raise EstimateError("weights must be non-negative and not all zero")
    if not 0.0 < confidence < 1.0:
        raise EstimateError(f"confidence must be in (0, 1), got {confidence}")
    if estimator not in ("plain", "self-normalised"):
        raise EstimateError(f"unknown estimator {estimator!r}")
    n = y.size
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    wy = w * y
    sn = float(wy.sum() / w.sum())
    ess = float(w.sum() ** 2 / np.sum(w * w))
    if estimator == "plain":
        value = float(wy.mean())
        se = float(wy.std(ddof=1) / math.sqrt(n))
    else:
        value = sn
        se = float(math.sqrt(np.sum(w * w * (y - sn) ** 2)) / w.sum())
    binary = bool(np.all((y == 0.0) | (y == 1.0)))
    if binary and np.all(w == 1.0):
        lo, hi = wilson_interval(int(y.sum()), n, confidence)
        interval: Literal["normal", "wilson"] = "wilson"
    else:
        lo, hi = value - z * se, value + z * se
        interval = "normal"
    return Estimate(value, se, lo, hi, confidence, n, ess, estimator, interval, sn)


def severe_probability(
    signed_pet_s: FloatArray,
    weights: FloatArray,
    *,
    m_s: float = RISK_M_S,
    n_s: float = RISK_N_S,
    confidence: float = 0.95,
    estimator: Estimator = "plain",
) -> Estimate:
    """P(severe) under p: the runs' measured ψ are severe when r(ψ) > 0.85 (paper Sec. V)."""
    severe = (risk_value(np.asarray(signed_pet_s, dtype=float), m_s, n_s) > SEVERE_RISK).astype(
        float
    )
    return importance_estimate(severe, weights, confidence=confidence, estimator=estimator)


def expected_risk(
    signed_pet_s: FloatArray,
    weights: FloatArray,
    *,
    m_s: float = RISK_M_S,
    n_s: float = RISK_N_S,
    confidence: float = 0.95,
    estimator: Estimator = "plain",
) -> Estimate:
    """E_p[r(ψ)], the paper's E(R'_h) = ∫ h p of Eq. 20 with h read as the risk value r."""
    r = risk_value(np.asarray(signed_pet_s, dtype=float), m_s, n_s)
    return importance_estimate(r, weights, confidence=confidence, estimator=estimator)
