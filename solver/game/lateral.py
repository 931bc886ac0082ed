"""The leader's lateral motion: its share of J_L (Eq. 11-12) as a separate convex QP.

The lateral state [l, l_dot] enters neither the follower's problem nor the hazard term, and J_L is
a sum of a longitudinal and a lateral part, so minimising the two parts separately is exactly the
joint optimum.  Double integrator (Eq. 3-4), condensed over the lateral accelerations,
|l_ddot| <= a_lat_max, |l_dot| <= v_lat_max, |l| <= the lane's margin.  Solved in closed form when
no bound is active (the usual case: the target drives on its lane centre), by DAQP otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.game.kinematics import Condensed
from solver.game.qp import DenseQP
from solver.game.types import GameConfig, GameError
from solver.risk import FloatArray


@dataclass(frozen=True)
class LateralPlan:
    states: FloatArray
    """(N+1) x 2 [l, l_dot] (m, m/s)."""
    controls: FloatArray
    """N lateral accelerations (m/s²)."""
    cost: float
    """This part of J_L: w_s·mean(l_ddot²)·R_l + w_c·mean(Q_l l² + Q_ld l_dot²)."""


class LateralQP:
    """Built once per config; ``solve`` is one small QP."""

    def __init__(self, config: GameConfig) -> None:
        n, dt = config.horizon, config.dt_s
        w = config.weights
        self._q_l, self._q_ld, self._r_l = w.q_diag[2], w.q_diag[3], w.r_diag[1]
        self._w_s, self._w_c, self._n = w.w_smooth, w.w_compliance, n
        c = self._c = Condensed.build(n, dt)
        self._h = (
            2.0
            / n
            * (
                w.w_smooth * self._r_l * np.eye(n)
                + w.w_compliance * (self._q_l * c.G.T @ c.G + self._q_ld * c.D.T @ c.D)
            )
        )
        self._h_inv = np.linalg.inv(self._h)
        lim = config.leader
        self._v_lat, self._a_lat = lim.v_lat_max_mps, lim.a_lat_max_mps2
        self._qp = DenseQP("leader_lateral", n, 2 * n, h=self._h, a=np.vstack([c.G, c.D]))

    def solve(self, *, l_m: float, l_dot_mps: float, l_max_m: float) -> LateralPlan:
        """The lateral plan from [l, l_dot] with |l| <= l_max_m (raises GameError if infeasible)."""
        c, n = self._c, self._n
        l_drift = l_m + l_dot_mps * c.t
        grad = (
            2.0
            / n
            * self._w_c
            * (self._q_l * c.G.T @ l_drift + self._q_ld * c.D.T @ (np.full(n, l_dot_mps)))
        )
        u = -self._h_inv @ grad
        l, ld = l_drift + c.G @ u, l_dot_mps + c.D @ u
        tol = 1e-9
        inside = (
            np.all(np.abs(u) <= self._a_lat + tol)
            and np.all(np.abs(ld) <= self._v_lat + tol)
            and np.all(np.abs(l) <= l_max_m + tol)
        )
        if not inside:
            sol = self._qp.solve(
                g=grad,
                lbx=np.full(n, -self._a_lat),
                ubx=np.full(n, self._a_lat),
                lba=np.r_[np.full(n, -l_max_m) - l_drift, np.full(n, -self._v_lat - l_dot_mps)],
                uba=np.r_[np.full(n, l_max_m) - l_drift, np.full(n, self._v_lat - l_dot_mps)],
            )
            if not sol.success:
                raise GameError(
                    f"lateral plan: no feasible plan from l = {l_m:.2f} m, l_dot = "
                    f"{l_dot_mps:.2f} m/s inside |l| <= {l_max_m:.2f} m"
                )
            u = sol.x
            l, ld = l_drift + c.G @ u, l_dot_mps + c.D @ u
        cost = (
            self._w_s * self._r_l * u @ u + self._w_c * (self._q_l * l @ l + self._q_ld * ld @ ld)
        ) / n
        return LateralPlan(
            states=np.column_stack([np.r_[l_m, l], np.r_[l_dot_mps, ld]]),
            controls=u,
            cost=float(cost),
        )
