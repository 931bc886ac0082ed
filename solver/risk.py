"""Safety measures of the target's utility (paper Sec. III-B.1, Eq. 5-12, Table I).

* r(ψ): the risk value of a signed PET ψ (METHOD.md "Risk"), 1 at the vertex, 0 at ψ = -m and
  ψ = n, clipped to [0, 1].  The paper's h(ψ) of Eq. 9 equals 2 - r(ψ) inside [-m, n].
* The hazard term J_h drives the predicted ψ towards the run's requested ψ* (METHOD.md: p(ψ)
  belongs to the choice of scenarios, not to the per-run cost).
* Smoothness J_s (Eq. 11) and compliance J_c (Eq. 12), combined by Eq. 5 with Table I's weights.

Pure numpy; the game's leader QP (``solver.game.leader``, with its lateral part in
``solver.game.lateral``) uses the same terms condensed over its controls, and its tests check
that they agree with these.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

RISK_M_S = 6.0
"""Table I's risk style knob m (s): r = 0 at ψ = -m.  The one home of the value: the metrics,
the campaign file, the report and (through the API) the frontend take it from here."""
RISK_N_S = 6.0
"""Table I's risk style knob n (s): r = 0 at ψ = +n."""

SEVERE_RISK = 0.85
"""Risk above which a conflict counts as severe (paper Sec. V; r = 0.85 at |ψ| = 2.32 s)."""


class RiskError(ValueError):
    """A safety-measure parameter outside its domain."""


def _check_style(m_s: float, n_s: float) -> None:
    if not (m_s > 0.0 and n_s > 0.0):
        raise RiskError(f"risk style knobs must be positive, got m = {m_s} s, n = {n_s} s")


def paper_h(psi_s: float | FloatArray, m_s: float = RISK_M_S, n_s: float = RISK_N_S) -> FloatArray:
    """The paper's h(ψ) = (ψ² + (m - n)ψ + mn)/(mn) of Eq. 9, unclipped (dimensionless)."""
    _check_style(m_s, n_s)
    psi = np.asarray(psi_s, dtype=float)
    return np.asarray((psi**2 + (m_s - n_s) * psi + m_s * n_s) / (m_s * n_s))


def risk_value(
    psi_s: float | FloatArray, m_s: float = RISK_M_S, n_s: float = RISK_N_S
) -> FloatArray:
    """Risk value r(ψ) = 1 - (ψ² + (m - n)ψ)/(mn), clipped to [0, 1] (METHOD.md).

    ψ is the signed PET in s (> 0: the VUT passes first).  r = 0 at ψ = -m and ψ = n and outside,
    1 at ψ = (n - m)/2.  Returns a numpy array (0-d for a scalar input).
    """
    _check_style(m_s, n_s)
    psi = np.asarray(psi_s, dtype=float)
    return np.asarray(np.clip(1.0 - (psi**2 + (m_s - n_s) * psi) / (m_s * n_s), 0.0, 1.0))


def hazard_cost(psi_s: float, psi_target_s: float, psi_scale_s: float) -> float:
    """J_h = ((ψ - ψ*)/ψ_scale)²: the hazard term as built (dimensionless)."""
    if psi_scale_s <= 0.0:
        raise RiskError(f"psi_scale_s must be positive, got {psi_scale_s}")
    return float(((psi_s - psi_target_s) / psi_scale_s) ** 2)


def smoothness_cost(controls: FloatArray) -> float:
    """J_s of Eq. 11 as a mean over the horizon: mean of s_ddot² + l_ddot² ((m/s²)²).

    ``controls`` is N x 2 [s_ddot, l_ddot] in m/s².
    """
    u = np.asarray(controls, dtype=float)
    return float(np.mean(np.sum(u**2, axis=1)))


def compliance_cost(states: FloatArray, reference: FloatArray, q_diag: FloatArray) -> float:
    """J_c of Eq. 12 as a mean over the horizon: mean of (x - x_ref)ᵀ Q (x - x_ref).

    ``states`` and ``reference`` are N x 4 [s, s_dot, l, l_dot] (m, m/s); Q is diagonal.
    """
    dx = np.asarray(states, dtype=float) - np.asarray(reference, dtype=float)
    return float(np.mean(dx**2 @ np.asarray(q_diag, dtype=float)))


@dataclass(frozen=True)
class UtilityWeights:
    """The target's utility of Eq. 5 with Table I's values.

    J = w_h J_h + w_s J_s + w_c J_c; Q weighs the Frenet state error [s, s_dot, l, l_dot] in
    J_c (Eq. 12) and the follower's tracking term (Eq. 14).
    """

    w_hazard: float = 0.7
    w_smooth: float = 0.2
    w_compliance: float = 0.1
    q_diag: tuple[float, float, float, float] = (1.0, 20.0, 1.0, 5.0)
    r_diag: tuple[float, float] = (1.0, 1.0)
    """R of Eq. 14-15: not given in Table I; identity matches Eq. 11's unweighted sum."""
    m_s: float = RISK_M_S
    """Risk style knob m (s): r = 0 at ψ = -m."""
    n_s: float = RISK_N_S
    """Risk style knob n (s): r = 0 at ψ = +n."""
    psi_scale_s: float = 0.1
    """ψ error (s) at which J_h = 1; sets the hazard's scale against the other mean terms."""
    weights_sum_tol: float = field(default=1e-9, repr=False)

    def __post_init__(self) -> None:
        w = (self.w_hazard, self.w_smooth, self.w_compliance)
        if min(w) < 0.0 or abs(sum(w) - 1.0) > self.weights_sum_tol:
            raise RiskError(f"utility weights must be non-negative and sum to 1, got {w}")
        if min(self.q_diag) < 0.0 or min(self.r_diag) <= 0.0:
            raise RiskError("Q must be non-negative and R positive definite")
        _check_style(self.m_s, self.n_s)
        if self.psi_scale_s <= 0.0:
            raise RiskError(f"psi_scale_s must be positive, got {self.psi_scale_s}")


TABLE_I = UtilityWeights()
"""Table I: w_h = 0.7, w_s = 0.2, w_c = 0.1, Q = diag(1, 20, 1, 5)."""
