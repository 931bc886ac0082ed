"""An adaptive proposal: the campaign learns which ψ* this VUT lets become severe (issue 14).

The default proposal (``TwoSidedNormalProposal``) spends half its draws on each passing order.
Against a VUT that admits severe conflicts on one side only (one that stops whenever a target
approaches admits none where the target passes first), half the runs cannot be severe whatever
the planner does.  The campaign therefore moves its proposal, between rounds, towards the draws
that did become severe: the cross-entropy method for importance sampling (Rubinstein & Kroese,
2004), whose optimal proposal for P(severe) is g*(ψ) ∝ p(ψ) P(severe | ψ).

The family is the default's with a weight and a normal per side,

    q(ψ) = (1 - β) [π N(ψ; -c₋, σ₋²) + (1 - π) N(ψ; c₊, σ₊²)] + β N(ψ; 0, s₀²),

and one round's update is the weighted maximum-likelihood fit of (π, c, σ) to the draws of the
rounds so far, each weighted by v_i = 1{run i was severe} · p(ψ*_i)/q_{k(i)}(ψ*_i), with q_{k(i)}
the proposal run i was drawn from, smoothed towards the previous parameters (λ) and kept inside
floors: π in [π_min, 1 - π_min] and σ ≥ σ_min, so that q stays positive wherever p is (the
centre component and the floors guarantee it).  By default only the side weight π moves
(``AdaptiveSettings.adapt_shape``): with 30-run campaigns the fitted shapes are too noisy.  The
weights of severe draws then stay within 1/(2 π_min) of the fixed proposal's; far outside the
severe band a normal proposal's weights are unbounded anyway (they multiply y = 0 there).

Unbiasedness: every run's weight is p/q of the proposal it was drawn from, and that proposal
depends only on earlier rounds.  Each term w_i y_i then has expectation E_p[y] given the past,
so their mean is unbiased (a martingale-difference argument; the estimator of Eq. 20 is kept as
it is).  Its variance is estimated as for independent draws, which is approximate across rounds;
``tests/solver/exposure/test_adaptive.py`` checks the estimate and its interval against plain
Monte Carlo under p on a VUT whose severe side is known.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from solver.exposure.proposal import ProposalError, TwoSidedNormalProposal
from solver.risk import FloatArray


@dataclass(frozen=True)
class AdaptiveSettings:
    side_floor: float = 0.05
    """π_min: the least share of the side draws either passing order keeps."""
    std_floor_s: float = 0.25
    """σ_min (s)."""
    smoothing: float = 0.7
    """λ: how far one round moves the parameters towards the fit (1: all the way)."""
    min_severe: int = 2
    """A round with fewer severe runs in all moves nothing (too little to fit)."""
    adapt_shape: bool = False
    """Also move each side's centre and spread (the full cross-entropy update).  Off by default:
    measured on the toy of tests/solver/exposure/test_adaptive.py (300 campaigns of 30 runs),
    it made the estimate's spread 4.5 times the fixed proposal's (0.073 against 0.016), because
    a handful of heavily weighted severe draws per round set the shape; moving the side weights
    alone lowers it."""

    def __post_init__(self) -> None:
        if not (0.0 < self.side_floor < 0.5):
            raise ProposalError(f"adaptive proposal: side floor {self.side_floor} not in (0, ½)")
        if not (self.std_floor_s > 0.0 and 0.0 < self.smoothing <= 1.0 and self.min_severe >= 1):
            raise ProposalError(
                "adaptive proposal: need std floor > 0, 0 < smoothing <= 1, min_severe >= 1"
            )


@dataclass(frozen=True)
class SidedProposal:
    """q of the module docstring: a weight, centre and spread per passing order (s)."""

    left_weight: float = 0.5
    """π: the share of side draws where the target passes first (ψ < 0)."""
    left_centre_s: float = 1.6
    left_std_s: float = 0.4
    right_centre_s: float = 1.6
    right_std_s: float = 0.4
    centre_weight: float = 0.08
    centre_std_s: float = 1.0

    def __post_init__(self) -> None:
        values = (
            self.left_weight,
            self.left_centre_s,
            self.left_std_s,
            self.right_centre_s,
            self.right_std_s,
            self.centre_weight,
            self.centre_std_s,
        )
        if not all(math.isfinite(v) for v in values):
            raise ProposalError(f"sided proposal: non-finite parameters {values}")
        if not 0.0 < self.left_weight < 1.0:
            raise ProposalError(f"sided proposal: side weight {self.left_weight} not in (0, 1)")
        if min(self.left_std_s, self.right_std_s, self.centre_std_s) <= 0.0:
            raise ProposalError("sided proposal: spreads must be positive")
        if min(self.left_centre_s, self.right_centre_s) < 0.0:
            raise ProposalError("sided proposal: centres are magnitudes |ψ| (s)")
        if not 0.0 < self.centre_weight < 1.0:
            # Positive, not merely >= 0: the centre component keeps q > 0 where p is.
            raise ProposalError(f"sided proposal: centre weight {self.centre_weight} not in (0,1)")

    @classmethod
    def from_two_sided(cls, q: TwoSidedNormalProposal) -> SidedProposal:
        return cls(
            left_weight=0.5,
            left_centre_s=q.centre_s,
            left_std_s=q.std_s,
            right_centre_s=q.centre_s,
            right_std_s=q.std_s,
            centre_weight=q.centre_weight,
            centre_std_s=q.centre_std_s,
        )

    def _log_parts(self, psi_s: float | FloatArray) -> FloatArray:
        x = np.asarray(psi_s, dtype=float)
        b = self.centre_weight

        def lognorm(mean: float, sd: float) -> FloatArray:
            return np.asarray(
                -0.5 * ((x - mean) / sd) ** 2 - math.log(sd) - 0.5 * math.log(2.0 * math.pi)
            )

        return np.stack(
            [
                math.log((1.0 - b) * self.left_weight)
                + lognorm(-self.left_centre_s, self.left_std_s),
                math.log((1.0 - b) * (1.0 - self.left_weight))
                + lognorm(self.right_centre_s, self.right_std_s),
                math.log(b) + lognorm(0.0, self.centre_std_s),
            ]
        )

    def logpdf(self, psi_s: float | FloatArray) -> FloatArray:
        parts = self._log_parts(psi_s)
        top = np.max(parts, axis=0)
        return np.asarray(top + np.log(np.sum(np.exp(parts - top), axis=0)))

    def pdf(self, psi_s: float | FloatArray) -> FloatArray:
        return np.asarray(np.exp(self.logpdf(psi_s)))

    def sample(self, n: int, rng: np.random.Generator) -> FloatArray:
        # One row of uniforms and normals per draw, as the two-sided proposal does, so that the
        # first k of n draws are the k draws of the same seed.
        u = rng.random((n, 2))
        z = rng.standard_normal(n)
        left = u[:, 1] < self.left_weight
        sides = np.where(
            left,
            -self.left_centre_s + self.left_std_s * z,
            self.right_centre_s + self.right_std_s * z,
        )
        return np.asarray(
            np.where(u[:, 0] < self.centre_weight, self.centre_std_s * z, sides), dtype=float
        )

    def describe(self) -> dict[str, float | str]:
        return {
            "kind": "sided-normal",
            "left_weight": self.left_weight,
            "left_centre_s": self.left_centre_s,
            "left_std_s": self.left_std_s,
            "right_centre_s": self.right_centre_s,
            "right_std_s": self.right_std_s,
            "centre_weight": self.centre_weight,
            "centre_std_s": self.centre_std_s,
        }


def adapt(
    current: SidedProposal,
    psi_targets_s: Sequence[float],
    severe: Sequence[bool],
    weights: Sequence[float],
    settings: AdaptiveSettings | None = None,
) -> SidedProposal:
    """The next round's proposal from every valid run so far: its requested ψ*, whether its
    realised conflict was severe, and its weight p/q against the proposal it was drawn from."""
    settings = settings or AdaptiveSettings()
    psi = np.asarray(psi_targets_s, dtype=float)
    hit = np.asarray(severe, dtype=bool)
    w = np.asarray(weights, dtype=float)
    if not (psi.shape == hit.shape == w.shape):
        raise ProposalError(f"adapt: {psi.size} ψ*, {hit.size} outcomes, {w.size} weights")
    if not (np.all(np.isfinite(psi)) and np.all(np.isfinite(w)) and np.all(w >= 0.0)):
        raise ProposalError("adapt: ψ* and weights must be finite, weights non-negative")
    v = np.where(hit, w, 0.0)
    if int(hit.sum()) < settings.min_severe or v.sum() <= 0.0:
        return current
    lam, floor = settings.smoothing, settings.side_floor
    left = psi < 0.0
    pi_fit = float(v[left].sum() / v.sum())
    pi = float(np.clip(lam * pi_fit + (1.0 - lam) * current.left_weight, floor, 1.0 - floor))

    def side(mask: np.ndarray, centre: float, std: float) -> tuple[float, float]:
        weight = v[mask]
        if weight.sum() <= 0.0:
            return centre, std  # nothing severe on this side: its shape stays, its share goes
        x = np.abs(psi[mask])
        mean = float(np.average(x, weights=weight))
        sd = float(np.sqrt(np.average((x - mean) ** 2, weights=weight)))
        new_mean = lam * mean + (1.0 - lam) * centre
        new_sd = max(lam * sd + (1.0 - lam) * std, settings.std_floor_s)
        return new_mean, new_sd

    lc, ls = current.left_centre_s, current.left_std_s
    rc, rs = current.right_centre_s, current.right_std_s
    if settings.adapt_shape:
        lc, ls = side(left, lc, ls)
        rc, rs = side(~left, rc, rs)
    return SidedProposal(
        left_weight=pi,
        left_centre_s=lc,
        left_std_s=ls,
        right_centre_s=rc,
        right_std_s=rs,
        centre_weight=current.centre_weight,
        centre_std_s=current.centre_std_s,
    )
