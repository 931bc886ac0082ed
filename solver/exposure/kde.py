"""Naturalistic density p(ψ) of the signed PET: a Gaussian KDE with the paper's bandwidth.

Paper Eq. 18-19: p̂(ψ) = 1/(n h) Σ K((ψ - ψ_i)/h), K the standard normal density, and

    h* = 0.9 · min(σ̂, IQR/1.34) · n^(-1/5),   IQR = Q3 - Q1.

σ̂ is the sample standard deviation (ddof = 1) and the quartiles are numpy's default (linear
interpolation).  scipy's ``bw_method="silverman"`` is a different rule ((n·3/4)^(-1/5) · σ̂, no
IQR, no 0.9), so the bandwidth is computed here and handed to ``scipy.stats.gaussian_kde`` as
``bw_method = h*/σ̂``: scipy's kernel standard deviation is its factor times the data's σ̂
(ddof = 1), so the kernel is exactly N(0, h*²).  When the IQR is 0 (more than half the values
tied) the IQR term carries no information and σ̂ alone is used.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from solver.risk import FloatArray

_CHUNK = 512


class DensityError(ValueError):
    """Data from which no density can be estimated."""


def paper_bandwidth(data_s: FloatArray) -> float:
    """h* of paper Eq. 19 for 1-D data (same unit as the data: s for ψ)."""
    x = np.asarray(data_s, dtype=float).ravel()
    if x.size < 2:
        raise DensityError(f"a bandwidth needs at least 2 observations, got {x.size}")
    if not np.all(np.isfinite(x)):
        raise DensityError("the observations contain NaN or infinite values")
    sigma = float(np.std(x, ddof=1))
    if sigma == 0.0:
        raise DensityError("all observations are equal: no spread to estimate a density from")
    q1, q3 = np.percentile(x, [25.0, 75.0])
    iqr = float(q3 - q1)
    spread = min(sigma, iqr / 1.34) if iqr > 0.0 else sigma
    return float(0.9 * spread * x.size ** (-0.2))


@dataclass(frozen=True)
class NaturalisticDensity:
    """p(ψ): a Gaussian KDE of observed signed PETs (s) with kernel standard deviation h (s).

    Build it with ``fit``.  ``pdf``/``logpdf`` take ψ in s (scalar or array) and return 1/s
    densities as arrays; ``sample`` draws ψ from p.  The data array is read-only.
    """

    data_s: FloatArray
    bandwidth_s: float
    _kde: stats.gaussian_kde = field(repr=False, compare=False)

    @classmethod
    def fit(cls, data_s: FloatArray, *, bandwidth_s: float | None = None) -> NaturalisticDensity:
        """KDE of ``data_s`` with h* (Eq. 19), or with an explicit ``bandwidth_s`` > 0."""
        x = np.array(data_s, dtype=float).ravel()
        h_star = paper_bandwidth(x)
        h = h_star if bandwidth_s is None else float(bandwidth_s)
        if not (np.isfinite(h) and h > 0.0):
            raise DensityError(f"bandwidth must be a positive number of seconds, got {h}")
        kde = stats.gaussian_kde(x, bw_method=h / float(np.std(x, ddof=1)))
        x.setflags(write=False)
        return cls(data_s=x, bandwidth_s=h, _kde=kde)

    @property
    def n(self) -> int:
        return int(self.data_s.size)

    @property
    def scipy_kde(self) -> stats.gaussian_kde:
        """The underlying scipy estimator (to check its settings; do not mutate it)."""
        return self._kde

    def pdf(self, psi_s: float | FloatArray) -> FloatArray:
        return np.asarray(np.exp(self.logpdf(psi_s)))

    def logpdf(self, psi_s: float | FloatArray) -> FloatArray:
        """log p(ψ), evaluated in numpy (Eq. 18 as a log-sum-exp, in chunks of ψ).

        Same values as scipy's ``gaussian_kde.logpdf`` (the tests check it), without its
        per-call triangular solve over the whole data set.
        """
        psi = np.asarray(psi_s, dtype=float)
        flat = psi.ravel()
        out = np.empty(flat.size)
        log_norm = np.log(self.n * self.bandwidth_s * np.sqrt(2.0 * np.pi))
        for start in range(0, flat.size, _CHUNK):
            z = (flat[start : start + _CHUNK, None] - self.data_s[None, :]) / self.bandwidth_s
            e = -0.5 * z * z
            top = e.max(axis=1)
            out[start : start + _CHUNK] = (
                top + np.log(np.exp(e - top[:, None]).sum(axis=1)) - log_norm
            )
        return out.reshape(psi.shape)

    def cdf(self, psi_s: float | FloatArray) -> FloatArray:
        """P(Ψ ≤ ψ) under p, exactly: the mean of the kernels' normal CDFs."""
        psi = np.asarray(psi_s, dtype=float)
        z = (psi.ravel()[:, None] - self.data_s[None, :]) / self.bandwidth_s
        return np.asarray(stats.norm.cdf(z).mean(axis=1).reshape(psi.shape))

    def probability(self, lo_s: float, hi_s: float) -> float:
        """P(lo < Ψ < hi) under p (exact for the KDE)."""
        return float(self.cdf(hi_s) - self.cdf(lo_s))

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        """n draws of ψ from p (s): a data point plus N(0, h²) noise."""
        if n < 0:
            raise DensityError(f"cannot draw {n} samples")
        return np.asarray(self._kde.resample(n, seed=rng)[0])
