"""The leader's lateral motion: its share of J_L (Eq. 11-12) as a separate convex QP.

The lateral state [l, l_dot] enters neither the follower's problem nor the hazard term, and J_L is
a sum of a longitudinal and a lateral part, so minimising the two parts separately is exactly the
joint optimum.  Double integrator (Eq. 3-4), |l_ddot| <= a_lat_max, |l_dot| <= v_lat_max,
|l| <= the lane's margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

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
    """Built once per config; ``solve`` is one small QP (a dual active-set solver, exact)."""

    def __init__(self, config: GameConfig) -> None:
        n, dt = config.horizon, config.dt_s
        w = config.weights
        q_l, q_ld = w.q_diag[2], w.q_diag[3]
        r_l = w.r_diag[1]
        self._n = n
        l = ca.SX.sym("l", n)
        ld = ca.SX.sym("ld", n)
        a = ca.SX.sym("a", n)
        x0 = ca.SX.sym("x0", 2)
        l_prev = ca.vertcat(x0[0], l[:-1])
        ld_prev = ca.vertcat(x0[1], ld[:-1])
        cost = (
            w.w_smooth * r_l * ca.sumsqr(a)
            + w.w_compliance * (q_l * ca.sumsqr(l) + q_ld * ca.sumsqr(ld))
        ) / n
        g = ca.vertcat(l - l_prev - dt * ld_prev - 0.5 * dt * dt * a, ld - ld_prev - dt * a)
        self._solver = ca.qpsol(
            "leader_lateral",
            "daqp",
            {"x": ca.vertcat(l, ld, a), "p": x0, "f": cost, "g": g},
            {"error_on_fail": False},
        )
        self._cost = ca.Function("cost", [ca.vertcat(l, ld, a), x0], [cost])
        lim = config.leader
        self._v_lat, self._a_lat = lim.v_lat_max_mps, lim.a_lat_max_mps2
        self._g0 = np.zeros(2 * n)

    def solve(self, *, l_m: float, l_dot_mps: float, l_max_m: float) -> LateralPlan:
        """The lateral plan from [l, l_dot] with |l| <= l_max_m (raises GameError if infeasible)."""
        n = self._n
        lbx = np.concatenate(
            [np.full(n, -l_max_m), np.full(n, -self._v_lat), np.full(n, -self._a_lat)]
        )
        ubx = -lbx
        sol = self._solver(p=[l_m, l_dot_mps], lbx=lbx, ubx=ubx, lbg=self._g0, ubg=self._g0)
        if not self._solver.stats()["success"]:
            raise GameError(
                f"lateral plan: no feasible plan from l = {l_m:.2f} m, l_dot = {l_dot_mps:.2f} m/s "
                f"inside |l| <= {l_max_m:.2f} m"
            )
        x = np.asarray(sol["x"]).ravel()
        states = np.column_stack([np.r_[l_m, x[:n]], np.r_[l_dot_mps, x[n : 2 * n]]])
        return LateralPlan(
            states=states, controls=x[2 * n :], cost=float(self._cost(x, [l_m, l_dot_mps]))
        )
