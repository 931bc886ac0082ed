"""Proposal densities q(ψ) for importance sampling of the requested signed PET ψ* (Sec. III-C).

A proposal is anything with ``pdf``, ``logpdf``, ``sample`` and ``describe`` (the ``Proposal``
protocol); its support must cover every ψ where the response times p(ψ) is non-zero, or the
weights p/q are unbounded there and the estimate is biased (a normal has full support).

``NormalProposal`` is the paper's choice (Sec. V-B: "a normal distribution as the proposal
function").  Its default, N(0 s, (1.4 s)²), is argued in docs/exposure.md: centred on the vertex
of the risk value r(ψ) (ψ = (n - m)/2 = 0 for m = n), so it does not depend on one data set, and
as wide as it can be while 90 % of its draws are severe (|ψ| < 2.32 s), the paper's 0.9.  On the
shipped data set the weights of the severe draws stay below 2.1 and the plain estimate of
P(severe) has 0.70 times the variance of plain Monte Carlo with as many runs.

``DefensiveMixture`` (Hesterberg 1995) mixes p into another proposal, q = α p + (1 - α) q₀, which
caps every weight at 1/α: the choice for estimates whose response is non-zero far from the severe
region (E[r] under p), where a narrow normal alone gives huge weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy import stats

from solver.exposure.kde import NaturalisticDensity
from solver.risk import FloatArray


class ProposalError(ValueError):
    """A proposal that is not a density."""


@runtime_checkable
class Proposal(Protocol):
    """A density q(ψ) over the signed PET (s) that can be sampled."""

    def pdf(self, psi_s: float | FloatArray) -> FloatArray: ...

    def logpdf(self, psi_s: float | FloatArray) -> FloatArray: ...

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray: ...

    def describe(self) -> dict[str, float | str]:
        """Kind and parameters, for campaign records and reports."""
        ...


@dataclass(frozen=True)
class NormalProposal:
    """q = N(mean, std²) over ψ (s)."""

    mean_s: float = 0.0
    std_s: float = 1.4

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mean_s) and math.isfinite(self.std_s) and self.std_s > 0.0):
            raise ProposalError(
                f"normal proposal needs a finite mean and a positive std, got "
                f"N({self.mean_s}, {self.std_s}²)"
            )

    def pdf(self, psi_s: float | FloatArray) -> FloatArray:
        return np.asarray(stats.norm.pdf(psi_s, loc=self.mean_s, scale=self.std_s))

    def logpdf(self, psi_s: float | FloatArray) -> FloatArray:
        return np.asarray(stats.norm.logpdf(psi_s, loc=self.mean_s, scale=self.std_s))

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        return rng.normal(self.mean_s, self.std_s, size=n)

    def describe(self) -> dict[str, float | str]:
        return {"kind": "normal", "mean_s": self.mean_s, "std_s": self.std_s}


@dataclass(frozen=True)
class DefensiveMixture:
    """q = α p + (1 - α) q₀: weights p/q are at most 1/α everywhere."""

    density: NaturalisticDensity
    component: Proposal
    alpha: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha < 1.0:
            raise ProposalError(f"defensive mixture needs 0 < alpha < 1, got {self.alpha}")

    def pdf(self, psi_s: float | FloatArray) -> FloatArray:
        return np.asarray(
            self.alpha * self.density.pdf(psi_s) + (1.0 - self.alpha) * self.component.pdf(psi_s)
        )

    def logpdf(self, psi_s: float | FloatArray) -> FloatArray:
        return np.asarray(
            np.logaddexp(
                math.log(self.alpha) + self.density.logpdf(psi_s),
                math.log1p(-self.alpha) + self.component.logpdf(psi_s),
            )
        )

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        from_p = rng.random(n) < self.alpha
        out = np.empty(n)
        out[from_p] = self.density.sample(int(from_p.sum()), rng)
        out[~from_p] = self.component.sample(int((~from_p).sum()), rng)
        return out

    def describe(self) -> dict[str, float | str]:
        inner = {f"component_{k}": v for k, v in self.component.describe().items()}
        return {"kind": "defensive-mixture", "alpha": self.alpha, **inner}
