"""Proposal densities q(ψ) for importance sampling of the requested signed PET ψ* (Sec. III-C).

A proposal is anything with ``pdf``, ``logpdf``, ``sample`` and ``describe`` (the ``Proposal``
protocol); its support must cover every ψ where the response times p(ψ) is non-zero, or the
weights p/q are unbounded there and the estimate is biased (a normal has full support).

``NormalProposal`` is the paper's choice (Sec. V-B: "a normal distribution as the proposal
function"), N(mean, std²).

``TwoSidedNormalProposal`` is what campaigns use: the same normal around the high-risk region,
once for each passing order, q = ½ N(-c, σ²) + ½ N(c, σ²), by default c = 1.7 s, σ = 0.5 s
(docs/exposure.md).  Centred on the severe band of each side rather than on ψ = 0, where the
naturalistic p has almost no mass (PET near 0 is rare) and the weights with it, and where the
target's 1 s safety floor (the game's τ, the motion planner's clearance) cannot realise the
request anyway; wide enough that the weights stay bounded where the severe outcome still has
probability (with σ = 0.3 the interval's coverage collapsed in the toy study of
tests/solver/exposure/test_estimate.py).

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
class TwoSidedNormalProposal:
    """q(ψ) = ½ N(ψ; -c, σ²) + ½ N(ψ; c, σ²): a normal around the high-risk region of each
    passing order (see the module docstring).  With c = 0 it is N(0, σ²) itself."""

    centre_s: float = 1.7
    std_s: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.centre_s) and math.isfinite(self.std_s) and self.std_s > 0.0):
            raise ProposalError(
                f"two-sided normal proposal needs a finite centre and a positive std, got "
                f"centre {self.centre_s} s, std {self.std_s} s"
            )
        if self.centre_s < 0.0:
            raise ProposalError(
                f"two-sided normal proposal: the centre is a magnitude |ψ|, got {self.centre_s} s"
            )

    def pdf(self, psi_s: float | FloatArray) -> FloatArray:
        c, sd = self.centre_s, self.std_s
        return np.asarray(0.5 * (stats.norm.pdf(psi_s, -c, sd) + stats.norm.pdf(psi_s, c, sd)))

    def logpdf(self, psi_s: float | FloatArray) -> FloatArray:
        c, sd = self.centre_s, self.std_s
        return np.asarray(
            math.log(0.5)
            + np.logaddexp(stats.norm.logpdf(psi_s, -c, sd), stats.norm.logpdf(psi_s, c, sd))
        )

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        # One (value, side) pair per draw, so that the first k of n draws are the k draws of the
        # same seed (campaigns rely on that, as with a plain normal).
        draws = rng.standard_normal((n, 2))
        centre = np.where(draws[:, 1] < 0.0, -self.centre_s, self.centre_s)
        return np.asarray(centre + self.std_s * draws[:, 0], dtype=float)

    def describe(self) -> dict[str, float | str]:
        return {"kind": "two-sided-normal", "centre_s": self.centre_s, "std_s": self.std_s}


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
