"""Proposal densities q(ψ) for importance sampling of the requested signed PET ψ* (Sec. III-C).

A proposal is anything with ``pdf``, ``logpdf``, ``sample`` and ``describe`` (the ``Proposal``
protocol); its support must cover every ψ where the response times p(ψ) is non-zero, or the
weights p/q are unbounded there and the estimate is biased (a normal has full support).

``NormalProposal`` is the paper's choice (Sec. V-B: "a normal distribution as the proposal
function"), N(mean, std²).

``TwoSidedNormalProposal`` is what campaigns use: the same normal around the high-risk region,
once for each passing order, plus a small component over the centre,
q = (1 - β) · ½ [N(-c, σ²) + N(c, σ²)] + β · N(0, s₀²), by default c = 1.6 s, σ = 0.4 s,
β = 0.08, s₀ = 1 s (docs/exposure.md).  Centred on the severe band of each side rather than on
ψ = 0, where the data have almost no observations and the target's 1 s safety floor (the game's
τ, the motion planner's clearance) cannot realise the request anyway; but the paper's bandwidth
smooths the KDE's p across that gap, so p is severe and not small there, and without the centre
component the weights of the rare draws there are huge: the interval stops covering (the toy
study of docs/exposure.md).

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
    """q(ψ) = (1 - β) · ½ [N(ψ; -c, σ²) + N(ψ; c, σ²)] + β · N(ψ; 0, s₀²): a normal around the
    high-risk region of each passing order and a little over the centre (see the module
    docstring).  With β = 0 and c = 0 it is N(0, σ²) itself."""

    centre_s: float = 1.6
    std_s: float = 0.4
    centre_weight: float = 0.08
    """β, the share of draws from N(0, s₀²)."""
    centre_std_s: float = 1.0
    """s₀ (s)."""

    def __post_init__(self) -> None:
        values = (self.centre_s, self.std_s, self.centre_weight, self.centre_std_s)
        if not (all(math.isfinite(v) for v in values) and self.std_s > 0.0):
            raise ProposalError(
                f"two-sided normal proposal needs a finite centre and a positive std, got "
                f"centre {self.centre_s} s, std {self.std_s} s"
            )
        if self.centre_s < 0.0:
            raise ProposalError(
                f"two-sided normal proposal: the centre is a magnitude |ψ|, got {self.centre_s} s"
            )
        if not (0.0 <= self.centre_weight < 1.0 and self.centre_std_s > 0.0):
            raise ProposalError(
                f"two-sided normal proposal: the centre component needs 0 <= weight < 1 and a "
                f"positive std, got {self.centre_weight} and {self.centre_std_s} s"
            )

    def _log_parts(self, psi_s: float | FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        c, sd, b = self.centre_s, self.std_s, self.centre_weight
        side = math.log((1.0 - b) / 2.0)
        centre = math.log(b) if b > 0.0 else -np.inf
        return (
            side + stats.norm.logpdf(psi_s, -c, sd),
            side + stats.norm.logpdf(psi_s, c, sd),
            centre + stats.norm.logpdf(psi_s, 0.0, self.centre_std_s),
        )

    def pdf(self, psi_s: float | FloatArray) -> FloatArray:
        return np.asarray(np.exp(self.logpdf(psi_s)))

    def logpdf(self, psi_s: float | FloatArray) -> FloatArray:
        left, right, centre = self._log_parts(psi_s)
        return np.asarray(np.logaddexp(np.logaddexp(left, right), centre))

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        # One (value, side, component) triple per draw, so that the first k of n draws are the k
        # draws of the same seed (campaigns rely on that, as with a plain normal).
        draws = rng.standard_normal((n, 3))
        centre = np.where(draws[:, 1] < 0.0, -self.centre_s, self.centre_s)
        from_sides = centre + self.std_s * draws[:, 0]
        in_centre = stats.norm.cdf(draws[:, 2]) < self.centre_weight
        return np.asarray(
            np.where(in_centre, self.centre_std_s * draws[:, 0], from_sides), dtype=float
        )

    def describe(self) -> dict[str, float | str]:
        return {
            "kind": "two-sided-normal",
            "centre_s": self.centre_s,
            "std_s": self.std_s,
            "centre_weight": self.centre_weight,
            "centre_std_s": self.centre_std_s,
        }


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
