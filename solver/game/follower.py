"""The follower's QP (paper Eq. 14) solved directly, given the leader's plan.

This is the planner's model of the VUT as a stand-alone problem: the KKT NLP must reproduce its
solution (tested), the planner uses it to cold-start the NLP, and simulations use it as a VUT
that behaves exactly like the model.  Solved with an active-set QP solver (exact to solver
precision, no smoothing; CasADi's qrqp).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from solver.game.nlp import safety_bound
from solver.game.types import ConflictGeometry, GameConfig, GameError, Strategy
from solver.risk import FloatArray


@dataclass(frozen=True)
class FollowerResponse:
    """The follower's optimal response on its own path, with the QP's multipliers.

    Multipliers use the sign convention of ``solver.game.nlp`` (all μ >= 0; λ the costates of
    L = J + Σ λ_kᵀ(A x_k + B u_k - x_{k+1}) - Σ μ g).
    """

    states: FloatArray
    """(N+1) x 2 [s, s_dot] (m, m/s); row 0 is the initial state."""
    controls: FloatArray
    """N accelerations (m/s²)."""
    slack: FloatArray
    """N safety slacks e_1..e_N (m); zero when the safety constraint is satisfiable."""
    costates: FloatArray
    """N x 2 [λs, λv] for the dynamics k -> k+1."""
    mu_accel: FloatArray
    """N x 2 [μ lower, μ upper] of the acceleration bounds."""
    mu_safety: FloatArray
    """N: μ3 of the safety constraint at states 1..N."""
    mu_slack: FloatArray
    """N: μ4 of e >= 0."""
    success: bool


class FollowerQP:
    """The follower's QP for one strategy, built once (parametric in the leader's plan)."""

    def __init__(self, config: GameConfig, strategy: Strategy) -> None:
        n, dt = config.horizon, config.dt_s
        q_s, q_v = config.weights.q_diag[0], config.weights.q_diag[1]
        r_s = config.weights.r_diag[0]
        self._config, self._strategy = config, strategy
        sign = 1.0 if strategy == "rush" else -1.0
        s = ca.SX.sym("s", n)
        v = ca.SX.sym("v", n)
        a = ca.SX.sym("a", n)
        e = ca.SX.sym("e", n)
        x0 = ca.SX.sym("x0", 2)
        vref = ca.SX.sym("vref")
        bound = ca.SX.sym("bound", n)
        s_prev = ca.vertcat(x0[0], s[:-1])
        v_prev = ca.vertcat(x0[1], v[:-1])
        dyn = ca.vertcat(
            s - s_prev - dt * v_prev - 0.5 * dt * dt * a,
            v - v_prev - dt * a,
        )
        t = dt * np.arange(1, n + 1)
        cost = (
            ca.sumsqr(ca.sqrt(q_s) * (s - x0[0] - vref * t))
            + ca.sumsqr(ca.sqrt(q_v) * (v - vref))
            + r_s * ca.sumsqr(a)
        ) / n + ca.sum1(config.slack_linear * e + config.slack_quadratic * e * e)
        safety = sign * s - e  # <= sign·bound
        qp = {
            "x": ca.vertcat(s, v, a, e),
            "p": ca.vertcat(x0, vref, bound),
            "f": cost,
            "g": ca.vertcat(dyn, safety - sign * bound),
        }
        self._solver = ca.qpsol(
            "follower_qp",
            "daqp",
            qp,
            {"error_on_fail": False},
        )
        lbx = np.concatenate(
            [np.full(2 * n, -np.inf), np.full(n, config.follower.a_min_mps2), np.zeros(n)]
        )
        ubx = np.concatenate(
            [np.full(2 * n, np.inf), np.full(n, config.follower.a_max_mps2), np.full(n, np.inf)]
        )
        self._lbx, self._ubx = lbx, ubx
        self._lbg = np.concatenate([np.zeros(2 * n), np.full(n, -np.inf)])
        self._ubg = np.concatenate([np.zeros(2 * n), np.zeros(n)])
        s_l = ca.SX.sym("s_l")
        gp = ca.SX.sym("gp", 4)
        self._bound = ca.Function(
            "bound",
            [s_l, gp],
            [safety_bound(config, strategy, s_l, f_in=gp[0], f_out=gp[1], l_in=gp[2], l_out=gp[3])],
        )

    def respond(
        self,
        *,
        follower_s_m: float,
        follower_v_mps: float,
        leader_s_plan_m: FloatArray,
        geometry: ConflictGeometry,
        v_ref_mps: float | None = None,
    ) -> FollowerResponse:
        """Solve the follower's QP given the leader's planned arc lengths s_L,0..N (m)."""
        n = self._config.horizon
        s_l = np.asarray(leader_s_plan_m, dtype=float)
        if s_l.shape != (n + 1,):
            raise GameError(f"follower QP: leader plan has shape {s_l.shape}, expected ({n + 1},)")
        gp = [
            geometry.follower_in_m,
            geometry.follower_out_m,
            geometry.leader_in_m,
            geometry.leader_out_m,
        ]
        bound = np.array([float(self._bound(sk, gp)) for sk in s_l[1:]])
        vref = self._config.follower.v_ref_mps if v_ref_mps is None else v_ref_mps
        p = np.concatenate([[follower_s_m, follower_v_mps, vref], bound])
        sol = self._solver(p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        ok = bool(self._solver.stats()["success"])
        x = np.asarray(sol["x"]).ravel()
        lam_x = np.asarray(sol["lam_x"]).ravel()
        lam_g = np.asarray(sol["lam_g"]).ravel()
        s, v, a, e = (x[i * n : (i + 1) * n] for i in range(4))
        states = np.column_stack([np.r_[follower_s_m, s], np.r_[follower_v_mps, v]])
        lam_a = lam_x[2 * n : 3 * n]
        return FollowerResponse(
            states=states,
            controls=a,
            slack=e,
            # The QP solver's multiplier of g_dyn = x_{k+1} - A x_k - B u_k is -λ_k.
            costates=-np.column_stack([lam_g[:n], lam_g[n : 2 * n]]),
            mu_accel=np.column_stack([np.maximum(-lam_a, 0.0), np.maximum(lam_a, 0.0)]),
            mu_safety=np.maximum(lam_g[2 * n :], 0.0),
            mu_slack=np.maximum(-lam_x[3 * n :], 0.0),
            success=ok,
        )
